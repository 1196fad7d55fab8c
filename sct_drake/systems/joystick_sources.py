"""Where joystick input comes from: a script, keyboard keys or a gamepad in the browser page.

Each source outputs ``axes`` (3) and ``buttons`` (2: mode switch, abort) for the
:class:`~sct_drake.systems.joystick.Joystick`; the keyboard, the gamepad and their mixer also output
``guide`` (1). A source that has not heard from the user for
:data:`~sct_drake.control.faults.NO_INPUT_TIMEOUT_S` gives a zero command: silence is no command.
The page is read through a Meshcat-like input object (a :class:`~sct_drake.station.live.LiveGate`
live, a Drake ``Meshcat`` in tests); details in docs/design-notes.md.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from sct_drake.control.faults import NO_INPUT_TIMEOUT_S, checked_axes, checked_buttons
from sct_drake.systems.joystick import NUM_BUTTONS


class ScriptedJoystickSource(LeafSystem):
    """A time series of axes and buttons, each sample held until the next one or for
    ``hold_time``, whichever comes first (a zero-order hold that does not outlast the user's
    silence); zero before the first sample and after ``times[-1] + hold_time``. Samples are passed
    on as they are (a NaN in a recording reaches the Joystick, which counts it as a fault).

    .. pydrake_system::

        name: ScriptedJoystickSource
        output_ports:
        - axes
        - buttons
    """

    def __init__(self, times, axes, buttons=None, *, hold_time: float = NO_INPUT_TIMEOUT_S):
        super().__init__()
        self._times = np.asarray(times, dtype=float)
        self._axes = np.asarray(axes, dtype=float).reshape(len(self._times), 3)
        self._buttons = (
            np.zeros((len(self._times), NUM_BUTTONS)) if buttons is None else np.asarray(buttons, dtype=float).reshape(len(self._times), NUM_BUTTONS)
        )
        if len(self._times) and (np.any(np.diff(self._times) <= 0) or not np.all(np.isfinite(self._times))):
            raise ValueError("ScriptedJoystickSource: times must be finite and increase")
        if not hold_time > 0:
            raise ValueError(f"ScriptedJoystickSource: hold_time must be positive, got {hold_time}")
        self._hold = hold_time
        self.DeclareVectorOutputPort("axes", 3, self._calc_axes)
        self.DeclareVectorOutputPort("buttons", NUM_BUTTONS, self._calc_buttons)

    def _sample(self, t: float) -> int | None:
        if not len(self._times) or t < self._times[0]:
            return None
        index = int(np.searchsorted(self._times, t, side="right") - 1)
        return None if t > self._times[index] + self._hold else index

    def _calc_axes(self, context: Context, output: BasicVector) -> None:
        index = self._sample(context.get_time())
        output.SetFromVector(np.zeros(3) if index is None else self._axes[index])

    def _calc_buttons(self, context: Context, output: BasicVector) -> None:
        index = self._sample(context.get_time())
        output.SetFromVector(np.zeros(NUM_BUTTONS) if index is None else self._buttons[index])


#: Default keys: (axis, direction) for each, plus the mode switch and the abort button.
DEFAULT_KEYS = {"KeyW": (0, +1.0), "KeyS": (0, -1.0), "KeyA": (1, +1.0), "KeyD": (1, -1.0), "KeyE": (2, +1.0), "KeyQ": (2, -1.0)}
MODE_SWITCH_KEY = "KeyM"
ABORT_KEY = "KeyX"
GUIDE_KEY = "KeyG"
#: The gamepad's guide button (button 2: X on the usual layout).
GUIDE_GAMEPAD_BUTTON = 2


class MeshcatKeyboardJoystickSource(LeafSystem):
    """Keyboard keys in the browser page as a joystick.

    The page's input (``page``: a :class:`~sct_drake.station.live.LiveGate` or a Meshcat) counts key
    presses (``page.AddButton(name, keycode)``); each press of an axis key
    deflects its axis fully for ``hold_time``, and the mode switch, abort and guide keys are pressed
    for ``hold_time``. The press counts and the time of the last press per key are discrete state,
    polled every ``period``.

    .. pydrake_system::

        name: MeshcatKeyboardJoystickSource
        output_ports:
        - axes
        - buttons
        - guide
    """

    def __init__(
        self, page, *, keys: dict | None = None, hold_time: float = NO_INPUT_TIMEOUT_S, period: float = 0.02, labels: dict[str, str] | None = None
    ):
        """``labels``: ``{key code: text}``, the names of the keys' buttons in the page's controls
        panel (default ``joystick <key code>``)."""
        super().__init__()
        self._page = page
        self._keys = dict(keys or DEFAULT_KEYS)
        self._names = list(self._keys) + [MODE_SWITCH_KEY, ABORT_KEY, GUIDE_KEY]
        self._buttons = {key: (labels or {}).get(key, f"joystick {key}") for key in self._names}
        for key in self._names:
            page.AddButton(self._buttons[key], key)
        self._hold = hold_time
        n = len(self._names)
        # [click counts (n), time of the last new click per key (n)]
        self._index = self.DeclareDiscreteState(np.concatenate([np.zeros(n), np.full(n, -np.inf)]))
        # The outputs depend on the time since the last press, so time is a prerequisite too.
        tickets = {self.discrete_state_ticket(self._index), self.time_ticket()}
        self.DeclareVectorOutputPort("axes", 3, self._calc_axes, prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("buttons", NUM_BUTTONS, self._calc_buttons, prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("guide", 1, lambda c, o: o.SetFromVector([float(self._active(c)[-1])]), prerequisites_of_calc=tickets)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._poll)

    def _active(self, context: Context) -> np.ndarray:
        n = len(self._names)
        last = context.get_discrete_state(self._index).get_value()[n:]
        return context.get_time() - last <= self._hold

    def _calc_axes(self, context: Context, output: BasicVector) -> None:
        active = self._active(context)
        axes = np.zeros(3)
        for key, on in zip(self._names, active):
            if on and key in self._keys:
                axis, direction = self._keys[key]
                axes[axis] += direction
        output.SetFromVector(np.clip(axes, -1.0, 1.0))

    def _calc_buttons(self, context: Context, output: BasicVector) -> None:
        active = self._active(context)
        output.SetFromVector([float(active[-3]), float(active[-2])])

    def _poll(self, context: Context, discrete_state) -> None:
        n = len(self._names)
        values = context.get_discrete_state(self._index).get_value().copy()
        for i, key in enumerate(self._names):
            clicks = self._page.GetButtonClicks(self._buttons[key])
            if clicks > values[i]:
                values[i] = clicks
                values[n + i] = context.get_time()
        discrete_state.get_mutable_vector(self._index).SetFromVector(values)


class MeshcatGamepadJoystickSource(LeafSystem):
    """A gamepad, through the browser's Gamepad API (``page.GetGamepad()``; ``page``: a
    :class:`~sct_drake.station.live.LiveGate` or a Meshcat).

    Axes 0, 1 and 3 (left stick x/y, right stick y: the usual layout) drive the three joystick axes;
    button 0 is the mode switch, button 1 abort, button 2 (:data:`GUIDE_GAMEPAD_BUTTON`) guide. Zeros when the gamepad is disconnected, when no
    browser page is connected (``page.GetNumActiveConnections() == 0``: the tab was closed, after
    which a Meshcat keeps the last axes it had; a gate whose thread stopped reports none), and when
    a value is not finite. The page
    check is polled every ``period`` and a page that has been gone for ``timeout`` is silence.
    (The page sends no time stamp per gamepad sample, so a page that stays open while its gamepad
    stops updating cannot be told from a hand holding the stick still.)

    .. pydrake_system::

        name: MeshcatGamepadJoystickSource
        output_ports:
        - axes
        - buttons
        - guide
    """

    AXES = (0, 1, 3)
    SIGNS = (1.0, -1.0, -1.0)

    def __init__(self, page, *, timeout: float = NO_INPUT_TIMEOUT_S, period: float = 0.02):
        super().__init__()
        self._page = page
        self._timeout = timeout
        # [time the page was last seen connected]
        self._seen_index = self.DeclareDiscreteState(np.array([0.0]))
        tickets = {self.discrete_state_ticket(self._seen_index), self.time_ticket()}
        self.DeclareVectorOutputPort("axes", 3, self._calc_axes, prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("buttons", NUM_BUTTONS, self._calc_buttons, prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("guide", 1, self._calc_guide, prerequisites_of_calc=tickets)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._poll)

    def _listening(self, context: Context):
        """The gamepad if a page is connected (now, and within ``timeout``) and it is connected."""
        seen = context.get_discrete_state(self._seen_index).get_value()[0]
        if self._page.GetNumActiveConnections() == 0 or context.get_time() - seen > self._timeout:
            return None
        gamepad = self._page.GetGamepad()
        return gamepad if gamepad.index is not None else None

    def _poll(self, context: Context, discrete_state) -> None:
        if self._page.GetNumActiveConnections() > 0:
            discrete_state.get_mutable_vector(self._seen_index).SetFromVector([context.get_time()])

    def _calc_axes(self, context: Context, output: BasicVector) -> None:
        gamepad = self._listening(context)
        axes = np.zeros(3)
        if gamepad is not None and len(gamepad.axes) > max(self.AXES):
            axes, _ = checked_axes([sign * gamepad.axes[i] for i, sign in zip(self.AXES, self.SIGNS)])
        output.SetFromVector(axes)

    def _calc_buttons(self, context: Context, output: BasicVector) -> None:
        gamepad = self._listening(context)
        buttons = np.zeros(NUM_BUTTONS)
        if gamepad is not None:
            pressed = list(gamepad.button_values)[:NUM_BUTTONS]
            buttons[: len(pressed)] = checked_buttons(pressed)[0]
        output.SetFromVector(buttons)

    def _calc_guide(self, context: Context, output: BasicVector) -> None:
        gamepad = self._listening(context)
        values = list(gamepad.button_values) if gamepad is not None else []
        output.SetFromVector(checked_buttons(values[GUIDE_GAMEPAD_BUTTON : GUIDE_GAMEPAD_BUTTON + 1] or [0.0])[0])


class JoystickMixer(LeafSystem):
    """Two joystick sources as one: axes summed (clipped to [-1, 1]), buttons pressed if pressed
    on either (keyboard and gamepad together in teleoperation). A source's bad sample (a
    non-finite or out-of-range axis) counts as no command from that source, a bad button as not
    pressed, so one faulty source never masks the other; an abort on either wins.

    .. pydrake_system::

        name: JoystickMixer
        input_ports:
        - axes_a
        - buttons_a
        - axes_b
        - buttons_b
        - guide_a
        - guide_b
        output_ports:
        - axes
        - buttons
        - guide
    """

    def __init__(self):
        super().__init__()
        self._axes = [self.DeclareVectorInputPort("axes_a", 3), None]
        self._buttons = [self.DeclareVectorInputPort("buttons_a", NUM_BUTTONS), None]
        self._axes[1] = self.DeclareVectorInputPort("axes_b", 3)
        self._buttons[1] = self.DeclareVectorInputPort("buttons_b", NUM_BUTTONS)
        self.DeclareVectorOutputPort("axes", 3, self._calc_axes)
        self.DeclareVectorOutputPort("buttons", NUM_BUTTONS, self._calc_buttons)
        self._guides = [self.DeclareVectorInputPort(f"guide_{suffix}", 1) for suffix in "ab"]
        self.DeclareVectorOutputPort(
            "guide",
            1,
            lambda c, o: o.SetFromVector(
                np.maximum(*(checked_buttons(port.Eval(c))[0] if port.HasValue(c) else np.zeros(1) for port in self._guides))
            ),
        )

    def _calc_axes(self, context: Context, output: BasicVector) -> None:
        axes = [checked_axes(port.Eval(context))[0] for port in self._axes]
        output.SetFromVector(np.clip(axes[0] + axes[1], -1.0, 1.0))

    def _calc_buttons(self, context: Context, output: BasicVector) -> None:
        buttons = np.maximum(*(checked_buttons(port.Eval(context))[0] for port in self._buttons))
        output.SetFromVector(buttons)
