"""A SharedControlStateMachine alone in a Simulator, its inputs fixed: the harness of the state
machine's unit tests (tests/systems, tests/planning, tests/control)."""

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from sct_drake.planning import PlanningSubsystem
from sct_drake.systems.hand import HAND_MOVING
from sct_drake.systems.shared_control import SharedControlStateMachine


class Machine:
    """A SharedControlStateMachine alone in a Simulator, its inputs fixed and changeable."""

    def __init__(self, planner: PlanningSubsystem, fsm: SharedControlStateMachine | None = None, q=None):
        self.planner = planner
        self.plant = planner.model.plant
        self.handles = planner.model.handles
        self.q_start = self.plant.GetDefaultPositions()
        self.X_start = self.ee_pose(self.q_start)
        self.fsm = fsm or SharedControlStateMachine(planner, planner.model.handles, initial_pose=self.X_start)
        self.context = self.fsm.CreateDefaultContext()
        self.set_inputs(q=self.q_start if q is None else q, axes=np.zeros(3), twist=np.zeros(6), abort=0.0, hand_state=HAND_MOVING)
        self.simulator = Simulator(self.fsm, self.context)
        self.updates = 0

    def ee_pose(self, q) -> RigidTransform:
        context = self.plant.CreateDefaultContext()
        self.plant.SetPositions(context, q)
        return self.handles.end_effector_frame.CalcPoseInWorld(context)

    def set_inputs(self, *, q=None, axes=None, twist=None, abort=None, hand_state=None) -> None:
        fsm, context = self.fsm, self.context
        if q is not None:
            fsm.GetInputPort("plant_state").FixValue(context, np.concatenate([q, np.zeros(self.plant.num_velocities())]))
        if axes is not None:
            fsm.GetInputPort("joystick_axes").FixValue(context, np.asarray(axes, dtype=float))
        if twist is not None:
            fsm.GetInputPort("joystick_twist").FixValue(context, np.asarray(twist, dtype=float))
        if abort is not None:
            fsm.GetInputPort("abort").FixValue(context, [float(abort)])
        if hand_state is not None:
            fsm.GetInputPort("hand_state").FixValue(context, [float(hand_state)])

    def step(self, n: int = 1):
        for _ in range(n):
            self.updates += 1
            # Updates at 0, T, 2T, ...: advancing to (k - 1/2) T has run exactly k of them.
            self.simulator.AdvanceTo((self.updates - 0.5) * self.fsm.period)
        return self.state()

    def state(self):
        return self.fsm.machine_state(self.context)

    def plans(self):
        return self.fsm.plans(self.context)

    def output(self, name):
        return self.fsm.GetOutputPort(name).Eval(self.context)
