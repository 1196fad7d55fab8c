"""The hand controller LeafSystem: a thin wrapper over ``sct_drake.control.hand`` (the finger PD,
grasps held by friction, and the settle test)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from sct_drake.control.faults import HAND_COMMAND_INVALID, STATE_NONFINITE, all_finite, counts_dict
from sct_drake.control.gravity import GravityForces
from sct_drake.control.hand import HAND_CLOSED, HAND_MOVING, HAND_OPEN, FingerLaw
from sct_drake.scene.plant import SceneHandles
from sct_drake.scene.settings import HandGains
from sct_drake.systems.scratch import declare_scratch

__all__ = ["HAND_CLOSED", "HAND_MOVING", "HAND_OPEN", "HandController"]


class HandController(LeafSystem):
    """Opens and closes the fingers on command; reports when the hand has settled.

    ``hand_command``: 0 open, 1 closed. ``finger_torques``: one per hand joint, in the order of
    the scenario's ``hand_joints`` (Nm, or N for a prismatic finger; none for a joint that
    ``<mimic>``s one: the plant's coupler constraint moves it), with gravity compensation of the
    fingers, computed every ``gains.control_period`` and held. ``hand_state``:
    :data:`HAND_MOVING`, :data:`HAND_OPEN` or :data:`HAND_CLOSED` (settled on the latest command
    for ``gains.settle_time``: every finger still, or at its target), updated every
    ``gains.period``. Where the robot declares a hand speed (``robot.hand_speed``) the PD's set
    point moves toward open or closed at that speed (a discrete state, started at the fingers'
    measured positions), as a real hand closes; otherwise it is the target itself. Gains: the scenario's ``control.hand``, per finger where it leaves them out
    (``sct_drake.control.gains``). A hand command that is not finite or not in [0, 1] is no
    command (the latest valid command stands); a non-finite robot state gives zero finger torques
    and holds the settle test; both are counted on ``faults``.

    .. pydrake_system::

        name: HandController
        input_ports:
        - hand_command
        - robot_state
        output_ports:
        - finger_torques
        - hand_state
        - faults
    """

    FAULT_KINDS = (HAND_COMMAND_INVALID, STATE_NONFINITE)

    def __init__(self, control: SceneHandles, gains: HandGains | None = None, *, gravity: GravityForces | None = None):
        """``gravity``: gravity's forces shared with the arm's controller (the law's)."""
        super().__init__()
        self.law = FingerLaw(control, gains or control.scenario.control.hand, gravity=gravity)
        self.gains = self.law.gains
        self._scratch = self.law.create_context()  # for the context-free helper below (tests, tools)
        self._context_scratch = declare_scratch(self, "law scratch", self.law.create_context)  # a run's, per Context
        plant = control.plant
        n = self.law.num_fingers
        self._command_port = self.DeclareVectorInputPort("hand_command", 1)
        self._state_port = self.DeclareVectorInputPort("robot_state", plant.num_positions() + plant.num_velocities())
        # discrete state: [latest command, time settled on it, reported hand state]
        self._settle_index = self.DeclareDiscreteState(np.array([0.0, 0.0, HAND_MOVING]))
        self._torque_index = self.DeclareDiscreteState(n)
        self._set_point_index = self.DeclareDiscreteState(np.full(n, np.nan))  # NaN: not started
        # The held torques straight from the discrete state (Drake copies them: no Python call per step).
        self.DeclareStateOutputPort("finger_torques", self._torque_index)
        self.DeclarePeriodicDiscreteUpdateEvent(self.gains.control_period, 0.0, self._update_torques)
        self.DeclareVectorOutputPort("hand_state", 1, self._calc_hand_state, prerequisites_of_calc={self.discrete_state_ticket(self._settle_index)})
        self.DeclarePeriodicDiscreteUpdateEvent(self.gains.period, 0.0, self._update)
        self._fault_index = self.DeclareDiscreteState(len(self.FAULT_KINDS))
        self.DeclareAbstractOutputPort(
            "faults", lambda: AbstractValue.Make({}), self._calc_faults, prerequisites_of_calc={self.discrete_state_ticket(self._fault_index)}
        )

    def targets(self, command: float) -> np.ndarray:
        return self.law.targets(command)

    def compute_torques(self, x: np.ndarray, command: float, *, scratch=None, set_point: np.ndarray | None = None) -> np.ndarray:
        """Finger torques for robot state ``x`` and ``command`` (the law's; ``scratch``: its
        context; ``set_point``: the rate-limited set point, default the command's targets)."""
        return self.law.torques(self._scratch if scratch is None else scratch, x, command, set_point)

    def _command(self, context: Context) -> tuple[float, bool]:
        """(the command in force, whether the input's sample was valid)."""
        command = float(self._command_port.Eval(context)[0])
        if np.isfinite(command) and 0.0 <= command <= 1.0:
            return command, True
        return float(context.get_discrete_state(self._settle_index).get_value()[0]), False

    def _update_torques(self, context: Context, discrete_state) -> None:
        x = self._state_port.Eval(context)
        command = self._command(context)[0]
        set_point = None
        if self.law.rate_limited and all_finite(x):
            fingers = x[self.law.hand_position_indices]  # positions lead the state vector
            set_point = self.law.next_set_point(context.get_discrete_state(self._set_point_index).get_value(), command, fingers)
            discrete_state.get_mutable_vector(self._set_point_index).SetFromVector(set_point)
        torques = (
            self.compute_torques(x, command, scratch=self._context_scratch(context), set_point=set_point)
            if all_finite(x)
            else np.zeros(self.law.num_fingers)
        )
        if not all_finite(torques):
            torques = np.zeros(self.law.num_fingers)
        discrete_state.get_mutable_vector(self._torque_index).SetFromVector(torques)

    def _calc_faults(self, context: Context, output) -> None:
        output.set_value(counts_dict(context.get_discrete_state(self._fault_index).get_value(), self.FAULT_KINDS))

    def _calc_hand_state(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector([context.get_discrete_state(self._settle_index).get_value()[2]])

    def _update(self, context: Context, discrete_state) -> None:
        latest, settled_for, _ = context.get_discrete_state(self._settle_index).get_value()
        command, valid = self._command(context)
        x = self._state_port.Eval(context)
        state_ok = all_finite(x)
        if state_ok:
            settled = self.law.settle_step(latest, settled_for, command, x)
            discrete_state.get_mutable_vector(self._settle_index).SetFromVector(settled)
        if not (valid and state_ok):
            counts = context.get_discrete_state(self._fault_index).get_value().copy()
            counts += [not valid, not state_ok]
            discrete_state.get_mutable_vector(self._fault_index).SetFromVector(counts)
