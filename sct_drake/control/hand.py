"""The hand's control law: a torque-limited PD per finger, and when it has settled.

Any hand: revolute or prismatic fingers, any count, fingers that ``<mimic>`` a commanded one, or
none; gains per finger from ``control.hand`` or ``sct_drake.control.gains.finger_gains_for``. Grasps
are held by friction contact, not by a weld. The hand reports :data:`HAND_CLOSED` (or
:data:`HAND_OPEN`) once it has settled on the latest command for ``gains.settle_time``.
Why friction and not a weld: docs/design-notes.md.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context

from sct_drake.control.gains import finger_gains_for
from sct_drake.control.gravity import GravityForces
from sct_drake.scene.plant import SceneHandles
from sct_drake.scene.settings import HandGains

HAND_MOVING = 0
HAND_OPEN = 1
HAND_CLOSED = 2


class FingerLaw:
    """Finger torques (gravity compensation + torque-limited PD) and the settle test of one hand."""

    def __init__(self, control: SceneHandles, gains: HandGains | None = None, *, gravity: GravityForces | None = None):
        """``gravity``: gravity's forces shared with another controller of the same plant (the
        arm's; None: computed here every call)."""
        self.gains = gains or HandGains()
        self._gravity = gravity
        #: Per finger: stiffness, damping, settled speed, at-target distance (the finger's units).
        self.finger_gains = finger_gains_for(control, self.gains)
        self.plant = control.plant
        self._nq = self.plant.num_positions()
        self.hand_position_indices = control.hand_position_indices
        self.hand_velocity_indices = control.hand_velocity_indices
        robot = control.scenario.robot
        self._open = np.array(robot.hand_open, dtype=float)
        self._closed = np.array(robot.hand_closed, dtype=float)
        self._squeeze = np.array(robot.hand_squeeze, dtype=float)
        self._negative_squeeze = -self._squeeze
        #: Per finger, how far the set point moves in one control period (None: it jumps).
        self._set_point_step = np.array(robot.hand_speed, dtype=float) * self.gains.control_period if robot.hand_speed else None
        # Gravity on a mimicking finger loads the joint it follows (virtual work: times the multiplier).
        self._mimics = [(mimic.leader, mimic.joint.velocity_start(), mimic.multiplier) for mimic in control.hand_mimics]

    @property
    def num_fingers(self) -> int:
        return len(self.hand_position_indices)

    def create_context(self) -> Context:
        return self.plant.CreateDefaultContext()

    def targets(self, command: float) -> np.ndarray:
        """The finger positions the command drives toward: closed for ``command >= 0.5``."""
        return self._closed if command >= 0.5 else self._open

    @property
    def rate_limited(self) -> bool:
        """Whether the set point moves at the hand's speed (``robot.hand_speed``) or jumps."""
        return self._set_point_step is not None

    def next_set_point(self, set_point: np.ndarray, command: float, fingers: np.ndarray) -> np.ndarray:
        """The PD's set point one control period on: toward the command's targets by at most the
        hand's speed times the period (``robot.hand_speed``), or at the targets where the hand has
        no speed. A set point not yet started (NaN) starts at the fingers' positions ``fingers``."""
        targets = self.targets(command)
        if self._set_point_step is None:
            return targets
        start = np.where(np.isfinite(set_point), set_point, fingers)
        step = self._set_point_step
        return start + np.minimum(np.maximum(targets - start, -step), step)

    def torques(self, context: Context, x: np.ndarray, command: float, set_point: np.ndarray | None = None) -> np.ndarray:
        """Finger torques for robot state ``x`` and ``command``: gravity compensation plus the
        torque-limited PD toward the commanded positions (or toward ``set_point``, where the hand's
        speed moves it: :meth:`next_set_point`)."""
        q, v = x[: self._nq], x[self._nq :]
        if self._gravity is None:
            self.plant.SetPositions(context, q)
            generalized = -self.plant.CalcGravityGeneralizedForces(context)
        else:
            generalized = -self._gravity.at(context, q)
        gravity = generalized[self.hand_velocity_indices]
        for leader, follower, multiplier in self._mimics:
            gravity[leader] += multiplier * generalized[follower]
        gains = self.finger_gains
        target = self.targets(command) if set_point is None else set_point
        tau = gains.stiffness * (target - q[self.hand_position_indices]) - gains.damping * v[self.hand_velocity_indices]
        return gravity + np.minimum(np.maximum(tau, self._negative_squeeze), self._squeeze)

    def settle_step(self, latest: float, settled_for: float, command: float, x: np.ndarray) -> tuple[float, float, int]:
        """One period of the settle test: ``(command, time settled on it, reported hand state)``
        from the previous ``(latest command, time settled)`` and the robot state ``x``."""
        gains = self.gains
        command = 1.0 if command >= 0.5 else 0.0
        if self.num_fingers == 0:  # no hand: it is always where it was told to be
            return command, settled_for + gains.period, HAND_CLOSED if command else HAND_OPEN
        v = x[self._nq :][self.hand_velocity_indices]
        finger = self.finger_gains
        at_target = np.all(np.abs(x[: self._nq][self.hand_position_indices] - self.targets(command)) < finger.at_target)
        if command != latest:
            settled_for = 0.0
        elif np.all(np.abs(v) < finger.settled_speed) or at_target:
            settled_for += gains.period
        else:
            settled_for = 0.0
        reported = HAND_MOVING
        if settled_for >= gains.settle_time - 1e-9:
            reported = HAND_CLOSED if command else HAND_OPEN
        return command, settled_for, reported
