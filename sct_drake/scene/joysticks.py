"""Where the joystick's input comes from, as scenario data: a tagged union in the scenario's
``joystick`` field, in the way Drake's hardware-station scenarios name their model drivers.

``joystick: !AutomatonJoystick {}`` (the default: the scripted driver), ``!RecordedJoystick
{file: run.csv}``, ``!BrowserJoystick {}`` (keys and gamepad in the Meshcat page),
``!SimulatedUserJoystick {impairment: severe, seed: 3}`` or ``!ExternalJoystick {}`` (the inputs
are exported for the caller). The diagram builder (``sct_drake.station.diagram``) turns the choice
into systems; the command line replaces the field (``simulate --joystick``) with
:func:`dataclasses.replace`. (No postponed annotations here: Drake's YAML loader reads the
fields' types from the classes.)
"""

import math
import typing
from dataclasses import dataclass, field

from sct_drake.scene.paths import ScenarioError, resolve_model_path

#: Buttons of a joystick sample: the mode switch and the abort button.
NUM_BUTTONS = 2


@dataclass
class AutomatonJoystick:
    """The Automaton (``sct_drake.systems.automaton``) drives the joystick toward ``task`` (a task
    id of the scenario; empty: its only task, or the first)."""

    task: str = ""


@dataclass
class RecordedJoystick:
    """A joystick recording replayed in simulated time: a CSV ``file`` (header
    ``t,axis0,axis1,axis2,mode,abort``; a path beside the scenario, absolute, or a package URI), or
    the samples inline (``times`` in s, ``axes`` rows of 3 in [-1, 1], ``buttons`` rows of 2; no
    ``buttons``: none pressed). ``task``: the task whose success the run reports (empty: the only
    one)."""

    file: str = ""
    times: list[float] = field(default_factory=list)
    axes: list[list[float]] = field(default_factory=list)
    buttons: list[list[float]] = field(default_factory=list)
    task: str = ""

    @staticmethod
    def of(times, axes, buttons=None, *, task: str = "") -> "RecordedJoystick":
        """The samples ``(times, axes, buttons)`` inline (arrays or lists)."""
        return RecordedJoystick(
            times=[float(t) for t in times],
            axes=[[float(v) for v in row] for row in axes],
            buttons=[] if buttons is None else [[float(v) for v in row] for row in buttons],
            task=task,
        )


@dataclass
class BrowserJoystick:
    """The keyboard and/or the gamepad of the Meshcat page (live teleop), mixed. ``key_labels``:
    ``{key code: label}`` shown on the page's controls (empty: ``joystick KeyW`` ...)."""

    keyboard: bool = True
    gamepad: bool = True
    key_labels: dict[str, str] = field(default_factory=dict)


@dataclass
class SimulatedUserJoystick:
    """A simulated person (``sct_drake.systems.users``) completing ``task``: ``impairment`` is a level
    of ``sct_drake.systems.impairment_models`` (``none``, ``moderate``, ``severe`` or a single-type
    ``<type>_moderate``), ``seed`` draws their deviations."""

    impairment: str = "none"
    seed: int = 0
    task: str = ""


@dataclass
class ExternalJoystick:
    """No source: the diagram exports ``joystick_axes``, ``joystick_buttons`` and ``joystick_guide``
    for the caller to connect or fix."""


#: The scenario's ``joystick`` field: one of these, tagged ``!ClassName`` in YAML.
JoystickSource = typing.Union[AutomatonJoystick, RecordedJoystick, BrowserJoystick, SimulatedUserJoystick, ExternalJoystick]


def joystick_task(source) -> str:
    """The task the source drives or is judged on (empty: the scenario's default task)."""
    return getattr(source, "task", "") or ""


def validate_joystick(source, *, source_name: str, packages: dict) -> None:
    """Raises :class:`ScenarioError` naming ``joystick.<field>`` for a recording file that is not
    there, inline samples of the wrong shape or not finite, times that do not increase, or a
    negative seed."""
    where = f"{source_name}: field 'joystick"
    if isinstance(source, RecordedJoystick):
        if source.file:
            if source.times or source.axes or source.buttons:
                raise ScenarioError(f"{where}': give a recording 'file' or inline 'times'/'axes', not both")
            resolve_model_path(source.file, source=source_name, field_name="joystick.file", packages=packages)
            return
        if not source.times:
            raise ScenarioError(f"{where}.times' is empty (a !RecordedJoystick needs a 'file' or samples)")
        if len(source.axes) != len(source.times):
            raise ScenarioError(f"{where}.axes' has {len(source.axes)} rows for {len(source.times)} times")
        if source.buttons and len(source.buttons) != len(source.times):
            raise ScenarioError(f"{where}.buttons' has {len(source.buttons)} rows for {len(source.times)} times")
        for name, rows, size in (("axes", source.axes, 3), ("buttons", source.buttons, NUM_BUTTONS)):
            for index, row in enumerate(rows):
                if len(row) != size:
                    raise ScenarioError(f"{where}.{name}[{index}]' has {len(row)} values, expected {size}")
        if not all(math.isfinite(t) for t in source.times):
            raise ScenarioError(f"{where}.times' holds a value that is not finite")
        for index in range(1, len(source.times)):
            if source.times[index] <= source.times[index - 1]:
                raise ScenarioError(f"{where}.times[{index}]' = {source.times[index]:g} s does not increase")
    elif isinstance(source, SimulatedUserJoystick):
        if source.seed < 0:
            raise ScenarioError(f"{where}.seed' must be >= 0, got {source.seed}")
    elif isinstance(source, BrowserJoystick):
        if not (source.keyboard or source.gamepad):
            raise ScenarioError(f"{where}': a !BrowserJoystick needs the keyboard, the gamepad or both")
