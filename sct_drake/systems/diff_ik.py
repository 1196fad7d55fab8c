"""The controller of a joint-velocity arm: a thin wrapper over ``sct_drake.control.diff_ik`` (the
interpolated pose tracked by differential IK with joint limits), and the fingers' position
command of such an arm's hand."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import Context, LeafSystem

from sct_drake.control.diff_ik import DiffIkLaw
from sct_drake.control.faults import COMMAND_NONFINITE, STATE_NONFINITE, all_finite, counts_dict, pose_is_finite
from sct_drake.control.hand import FingerLaw
from sct_drake.scene.plant import SceneHandles
from sct_drake.systems.scratch import declare_scratch


class DiffIkController(LeafSystem):
    """The arm's joint velocities of :class:`~sct_drake.control.diff_ik.DiffIkLaw`, computed every
    ``law.period`` and held. A non-finite measured state gives zero velocities (the hold of a
    velocity arm); a desired pose or posture with a non-finite entry, or velocities that come out
    non-finite, give the law's braking toward zero within its acceleration limit. Each is counted
    on ``faults``.

    .. pydrake_system::

        name: DiffIkController
        input_ports:
        - robot_state
        - desired_pose
        - nullspace_posture
        output_ports:
        - arm_velocities
        - faults
    """

    FAULT_KINDS = (STATE_NONFINITE, COMMAND_NONFINITE)

    def __init__(self, control: SceneHandles, law: DiffIkLaw):
        super().__init__()
        self.law = law
        plant = control.plant
        self._nq = plant.num_positions()
        n = law.num_joints
        self._context_scratch = declare_scratch(self, "law scratch", law.create_context)
        self._state_port = self.DeclareVectorInputPort("robot_state", plant.num_positions() + plant.num_velocities())
        self._pose_port = self.DeclareAbstractInputPort("desired_pose", AbstractValue.Make(RigidTransform()))
        self._posture_port = self.DeclareVectorInputPort("nullspace_posture", n)
        self._velocity_index = self.DeclareDiscreteState(n)
        self.DeclareStateOutputPort("arm_velocities", self._velocity_index)
        self._fault_index = self.DeclareDiscreteState(len(self.FAULT_KINDS))
        self.DeclareAbstractOutputPort(
            "faults", lambda: AbstractValue.Make({}), self._calc_faults, prerequisites_of_calc={self.discrete_state_ticket(self._fault_index)}
        )
        self.DeclarePeriodicDiscreteUpdateEvent(law.period, 0.0, self._update)

    def checked_velocities(self, context: Context, x: np.ndarray, X_desired: RigidTransform, q_posture: np.ndarray, v_last: np.ndarray):
        """``(velocities, fault)``: the law's, or the guard's replacement and the fault's kind."""
        if not all_finite(x):
            return np.zeros(self.law.num_joints), STATE_NONFINITE
        q = x[: self._nq]
        if pose_is_finite(X_desired) and all_finite(q_posture):
            v = self.law.velocities(context, q, X_desired, q_posture, v_last)
            if all_finite(v):
                return v, None
        return self.law.limited(np.zeros(self.law.num_joints), q[self.law.arm_position_indices], v_last), COMMAND_NONFINITE

    def _update(self, context: Context, discrete_state) -> None:
        v_last = context.get_discrete_state(self._velocity_index).get_value()
        v, fault = self.checked_velocities(
            self._context_scratch(context), self._state_port.Eval(context), self._pose_port.Eval(context), self._posture_port.Eval(context), v_last
        )
        discrete_state.get_mutable_vector(self._velocity_index).SetFromVector(v)
        if fault is not None:
            counts = context.get_discrete_state(self._fault_index).get_value().copy()
            counts[self.FAULT_KINDS.index(fault)] += 1
            discrete_state.get_mutable_vector(self._fault_index).SetFromVector(counts)

    def _calc_faults(self, context: Context, output) -> None:
        output.set_value(counts_dict(context.get_discrete_state(self._fault_index).get_value(), self.FAULT_KINDS))


class FingerPositions(LeafSystem):
    """The fingers' commanded positions of a hand whose driver takes positions: the scenario's
    ``hand_closed`` for a ``hand_command`` of at least 0.5, ``hand_open`` below; a command that is
    not finite or not in [0, 1] keeps the last valid one. Updated every ``period`` (the fingers
    start open).

    .. pydrake_system::

        name: FingerPositions
        input_ports:
        - hand_command
        output_ports:
        - finger_positions
    """

    def __init__(self, control: SceneHandles, *, period: float):
        super().__init__()
        self._law = FingerLaw(control, control.scenario.control.hand)
        self._command = self.DeclareVectorInputPort("hand_command", 1)
        self._positions = self.DeclareDiscreteState(self._law.targets(0.0))
        self.DeclareStateOutputPort("finger_positions", self._positions)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def _update(self, context: Context, discrete_state) -> None:
        command = float(self._command.Eval(context)[0])
        if np.isfinite(command) and 0.0 <= command <= 1.0:
            discrete_state.get_mutable_vector(self._positions).SetFromVector(self._law.targets(command))
