"""The Cartesian impedance controller LeafSystem: a thin wrapper over ``sct_drake.control.impedance``."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import Context, LeafSystem

from sct_drake.control.faults import COMMAND_NONFINITE, STATE_NONFINITE, TORQUE_NONFINITE, all_finite, counts_dict, pose_is_finite
from sct_drake.control.gravity import GravityForces
from sct_drake.control.impedance import CartesianImpedanceLaw, HeldModel
from sct_drake.scene.plant import SceneHandles
from sct_drake.scene.settings import ImpedanceGains
from sct_drake.systems.scratch import declare_scratch


class CartesianImpedanceController(LeafSystem):
    """Arm torques of :class:`~sct_drake.control.impedance.CartesianImpedanceLaw` (a Cartesian
    spring-damper at the EE, null-space posture stiffness, gravity compensation; see its module
    docstring for the law and its damping bound), with the scenario's ``control.impedance`` gains.

    Digital: computed every ``gains.period`` in a discrete update and held in between (the first
    period holds zero torque until the first update at t = 0). The dynamics come from the
    controller's own robot-only plant (``make_control_plant``) in a scratch context of this system,
    fully overwritten at every evaluation (no state is carried in it).

    With ``gains.model_period`` set (opt-in; default None) the law is multi-rate
    (:meth:`CartesianImpedanceLaw.torques_held`): its mass-matrix terms are made every
    ``model_period``, at the first update and whenever time goes back, and held (per Context) in
    between.

    The torque stage is the last guard of the loop (``sct_drake.control.faults``): a desired pose or
    posture with a non-finite entry, or torques that come out non-finite, give the
    gravity-compensating hold (:meth:`CartesianImpedanceLaw.hold_torques`) for that period; a
    non-finite measured state gives zero torques. Each is counted on ``faults``.

    .. pydrake_system::

        name: CartesianImpedanceController
        input_ports:
        - robot_state
        - desired_pose
        - nullspace_posture
        output_ports:
        - arm_torques
        - faults
    """

    FAULT_KINDS = (STATE_NONFINITE, COMMAND_NONFINITE, TORQUE_NONFINITE)

    def __init__(self, control: SceneHandles, gains: ImpedanceGains | None = None, *, gravity: GravityForces | None = None):
        """``gravity``: gravity's forces shared with the hand's controller (the law's)."""
        super().__init__()
        self.law = CartesianImpedanceLaw(control, gains or control.scenario.control.impedance, gravity=gravity)
        self.gains = self.law.gains
        self._scratch = self.law.create_context()  # for the context-free helpers below (tests, tools)
        self._context_scratch = declare_scratch(self, "law scratch", self.law.create_context)  # a run's, per Context
        plant = control.plant
        n = len(control.arm_velocity_indices)
        self.effort_limits = self.law.effort_limits
        self._state_port = self.DeclareVectorInputPort("robot_state", plant.num_positions() + plant.num_velocities())
        self._pose_port = self.DeclareAbstractInputPort("desired_pose", AbstractValue.Make(RigidTransform()))
        self._posture_port = self.DeclareVectorInputPort("nullspace_posture", n)
        self._torque_index = self.DeclareDiscreteState(n)
        # The held torques straight from the discrete state (Drake copies them: no Python call per step).
        self.DeclareStateOutputPort("arm_torques", self._torque_index)
        self._fault_index = self.DeclareDiscreteState(len(self.FAULT_KINDS))
        self.DeclareAbstractOutputPort(
            "faults", lambda: AbstractValue.Make({}), self._calc_faults, prerequisites_of_calc={self.discrete_state_ticket(self._fault_index)}
        )
        self.DeclarePeriodicDiscreteUpdateEvent(self.gains.period, 0.0, self._update)
        self._held = declare_scratch(self, "held model terms", HeldModel) if self.gains.model_period is not None else None

    def compute(self, x: np.ndarray, X_desired: RigidTransform, q_posture: np.ndarray, *, scratch=None, held=None) -> np.ndarray:
        """The law's torques at robot state ``x`` (``held``: ``(HeldModel, refresh)`` for the
        multi-rate law; None: the full law)."""
        scratch = self._scratch if scratch is None else scratch
        if held is None:
            return self.law.torques(scratch, x, X_desired, q_posture)
        return self.law.torques_held(scratch, x, X_desired, q_posture, *held)

    def damping_rate(self, q: np.ndarray) -> float:
        """``period * lambda_max(M^-1 B)`` of the unscaled velocity feedback at ``q``."""
        return self.law.damping_rate(self._scratch, q)

    def checked_torques(
        self, x: np.ndarray, X_desired: RigidTransform, q_posture: np.ndarray, *, scratch=None, held=None
    ) -> tuple[np.ndarray, str | None]:
        """``(torques, fault)``: the law's torques, or the guard's replacement and the fault's kind
        (``scratch``: the law's context to work in; default the helpers' own; ``held``: as in
        :meth:`compute`)."""
        scratch = self._scratch if scratch is None else scratch
        if not all_finite(x):
            return np.zeros(len(self.effort_limits)), STATE_NONFINITE
        if not (pose_is_finite(X_desired) and all_finite(q_posture)):
            return self.law.hold_torques(scratch, x), COMMAND_NONFINITE
        torques = self.compute(x, X_desired, q_posture, scratch=scratch, held=held)
        if not all_finite(torques):
            return self.law.hold_torques(scratch, x), TORQUE_NONFINITE
        return torques, None

    def _update(self, context: Context, discrete_state) -> None:
        held = None
        if self._held is not None:
            model = self._held(context)
            now = context.get_time()
            held = (model, model.due(now, self.gains.model_period, self.gains.period))
        torques, fault = self.checked_torques(
            self._state_port.Eval(context),
            self._pose_port.Eval(context),
            self._posture_port.Eval(context),
            scratch=self._context_scratch(context),
            held=held,
        )
        if held is not None and held[1] and fault is None:  # made at this update (after a fault: made again at the next)
            held[0].time = context.get_time()
        discrete_state.get_mutable_vector(self._torque_index).SetFromVector(torques)
        if fault is not None:
            counts = context.get_discrete_state(self._fault_index).get_value().copy()
            counts[self.FAULT_KINDS.index(fault)] += 1
            discrete_state.get_mutable_vector(self._fault_index).SetFromVector(counts)

    def _calc_faults(self, context: Context, output) -> None:
        output.set_value(counts_dict(context.get_discrete_state(self._fault_index).get_value(), self.FAULT_KINDS))
