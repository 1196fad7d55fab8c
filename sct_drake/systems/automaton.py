"""The Automaton (paper sec. VI, ref. [30]): completes an SCT by issuing joystick commands.

It is the experiments' unbiased driver: it only moves the joystick, never commands poses. In
default mode it translates the EE toward the nearest entry pose of its task until the state
machine activates (or refuses) the task; in active mode it pushes the progress axis forward, so
the SCT's constraints guide the EE through its states; after completion it lets go. After a
refusal it waits for the fallback's suggestion (with the state machine's ``guidance`` on,
``sct_drake.systems.guidance``): when one is offered for its task it presses ``guide`` and then
pushes axis 0 fully forward until the guidance arrives (the task is then checked again there); with
no suggestion (or no guidance) it lets go.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from sct_drake.scene.plant import SceneHandles
from sct_drake.systems.joystick import NUM_BUTTONS
from sct_drake.systems.planner import Planner
from sct_drake.systems.scratch import declare_scratch

#: Joystick deflection per metre of position error in default mode (saturates at 1).
APPROACH_GAIN = 12.0


class Automaton(LeafSystem):
    """Joystick commands that complete the task ``task_id``.

    ``planner``: only where the task's region is (:meth:`Planner.tasks_at`: the template placed at
    the object, what a person sees), never a plan. ``handles``: the plant whose state arrives on
    ``plant_state``, for the EE pose (a scratch context of it, overwritten at every evaluation).

    .. pydrake_system::

        name: Automaton
        input_ports:
        - status
        - plant_state
        output_ports:
        - axes
        - buttons
        - guide
    """

    def __init__(self, planner: Planner, handles: SceneHandles, task_id: str):
        super().__init__()
        self._planner = planner
        self._task_id = task_id
        plant = handles.plant
        self._plant = plant
        self._plant_scratch = declare_scratch(self, "plant scratch", plant.CreateDefaultContext)  # FK of the measured state
        self._frame = handles.end_effector_frame
        self._nq = plant.num_positions()
        self._status_port = self.DeclareAbstractInputPort("status", AbstractValue.Make({}))
        self._state_port = self.DeclareVectorInputPort("plant_state", plant.num_positions() + plant.num_velocities())
        # Outputs declare what they read, so Drake caches them between changes of those inputs.
        status_ticket = self.input_port_ticket(self._status_port.get_index())
        self.DeclareVectorOutputPort(
            "axes", 3, self._calc_axes, prerequisites_of_calc={status_ticket, self.input_port_ticket(self._state_port.get_index())}
        )
        self.DeclareVectorOutputPort("buttons", NUM_BUTTONS, self._calc_buttons, prerequisites_of_calc={self.nothing_ticket()})
        self.DeclareVectorOutputPort("guide", 1, self._calc_guide, prerequisites_of_calc={status_ticket})

    def _guidance_phase(self, status: dict) -> str | None:
        """The phase of the guidance of its task in default mode (None: none)."""
        guidance = status.get("guidance") if status.get("mode") == "DEFAULT" else None
        return guidance["phase"] if guidance and guidance.get("task") == self._task_id else None

    def _calc_axes(self, context: Context, output: BasicVector) -> None:
        status = self._status_port.Eval(context)
        axes = np.zeros(3)
        if status.get("mode") == "ACTIVE" or self._guidance_phase(status) == "guiding":
            axes[0] = 1.0
        elif status.get("mode") == "DEFAULT" and not status.get("completed") and status.get("reason") is None:
            q = self._state_port.Eval(context)[: self._nq]
            plant_context = self._plant_scratch(context)
            self._plant.SetPositions(plant_context, q)
            X = self._frame.CalcPoseInWorld(plant_context)
            task = self._planner.tasks_at(q)[self._task_id]
            entry = task.tsr.poses(task.tsr.closest(X))[0]
            axes = np.clip(APPROACH_GAIN * (entry.translation() - X.translation()), -1.0, 1.0)
        output.SetFromVector(axes)

    def _calc_buttons(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(np.zeros(NUM_BUTTONS))

    def _calc_guide(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector([1.0 if self._guidance_phase(self._status_port.Eval(context)) == "offered" else 0.0])
