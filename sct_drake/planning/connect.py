"""Connecting two end-effector poses and checking the path (paper sec. V-A, "Connecting and checking").

The EE path is the runtime interpolator's slerp path sampled at :data:`CHECK_TIME_STEP`; the joint
path follows it by damped-least-squares IK (Buss [32]) with a null-space task that models the
runtime controller (posture attraction, joint-limit repulsion). Every waypoint is checked for
``joint_limit``, ``unreachable``, ``singularity`` and ``collision``. Segments that pass near an
obstacle are verified again on the controller's own path (:meth:`Connector.verify_on_controller_path`).

Entry point: :class:`Connector` (:meth:`Connector.connect`, :meth:`Connector.passes_near`,
:meth:`Connector.beyond_map`, :attr:`Connector.times`). The checks in detail: docs/design-notes.md.
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.math import RigidTransform

from sct_drake.geometry.interpolation import interpolate_path_arrays
from sct_drake.planning.arm_reach import ShoulderReach, chain_reach
from sct_drake.planning.kinematics import (  # noqa: F401 (the IK's constants, re-exported)
    DAMPING,
    JOINT_LIMIT_MARGIN,
    LIMIT_MARGIN_FRACTION,
    LIMIT_REPULSION_GAIN,
    MAX_IK_ITERATIONS,
    MAX_JOINT_STEP,
    NULL_SPACE_GAIN,
    ArmKinematics,
)
from sct_drake.planning.model import PlanningModel
from sct_drake.planning.phases import PhaseTimes
from sct_drake.planning.results import ConnectResult, Reason  # noqa: F401 (re-exported: planning.connect.Reason)
from sct_drake.planning.rollout import Payload, controller_rollout
from sct_drake.scene.settings import SpeedLimits, Tolerances

#: Sampling of the interpolator path for checking (s of interpolator time per waypoint).
CHECK_TIME_STEP = 0.1
#: Below this the arm is at (or too near) a singularity.
MIN_MANIPULABILITY = 0.004
#: Clearance the arm links from the upper arm on (not the hand, which must come close to what it
#: grasps, nor the base column, which hardly deviates) keep from
#: everything on the planned path: the impedance-controlled arm swings a little wider than the
#: kinematic path, so a near miss in the plan is a collision of the robot (sec. VI-D). Pairs
#: already that close where planning starts are exempt (they are penetration-checked only).
ARM_CLEARANCE_M = 0.0  # off: 0.015 m turned 8 correct Drawer-V predictions into false positives for 1 caught failure
#: Where the kinematic path of the arm (shoulder to forearm: see ``Connector.__init__``) passes this close to anything, the
#: feasibility check (steps A1-A2) verifies the segment on the controller's own path
#: (:class:`~sct_drake.planning.rollout.ControllerRollout`): there the null-space drift of the
#: impedance-controlled arm, a few millimetres, decides (sec. VI-D).
VERIFY_NEAR_M = 0.02


class Connector:
    """Connects EE poses with local IK and checks the joint path on a planning model."""

    def __init__(
        self,
        model: PlanningModel,
        *,
        speeds: SpeedLimits | None = None,
        tolerances: Tolerances | None = None,
        check_time_step: float = CHECK_TIME_STEP,
        arm_clearance: float = ARM_CLEARANCE_M,
    ):
        """``speeds`` (the interpolator's) and ``tolerances`` (the default of :meth:`connect`)
        default to the scenario's ``control`` block."""
        self.model = model
        control = model.scenario.control
        self.speeds = speeds or control.speeds
        self.tolerances = tolerances or control.tolerances
        self.max_linear_speed = self.speeds.max_linear_speed
        self.max_angular_speed = self.speeds.max_angular_speed
        self.check_time_step = check_time_step
        self.arm_clearance = arm_clearance
        handles = model.handles
        self._plant = model.plant
        self._context = model.plant_context
        self._world = self._plant.world_frame()
        #: Seconds per phase (IK, collision, rollout, map) of everything this connector did (``planning.phases``).
        self.times = PhaseTimes()
        self._kinematics = ArmKinematics(model, times=self.times)  # FK, Jacobian, the local IK
        self._lower, self._upper = self._kinematics.lower, self._kinematics.upper
        self._centre = self._kinematics.centre
        self._joint_names = [joint.name() for joint in handles.arm_joints]
        # A goal farther from the shoulder than the arm reaches is ``unreachable`` (the arm would
        # stretch into a singularity on the way, which is not the reason): the reach is the sum of
        # the distances between consecutive joint origins from the shoulder to the tool centre
        # point (the stretched arm's length, an upper bound for any chain).
        self._shoulder = handles.shoulder_joint.frame_on_child()
        self._reach = chain_reach(handles)
        # No configuration puts the tool centre point farther than this from the first joint's
        # origin: a goal beyond it is refused before its path is built (a goal 1e6 m away would
        # otherwise be discretised into 1e8 waypoints first).
        self._whole_reach = chain_reach(handles, handles.arm_joints[0])
        self._p_base = handles.arm_joints[0].frame_on_parent().CalcPoseInWorld(self._plant.CreateDefaultContext()).translation()
        self._shoulder_reach = ShoulderReach(handles)
        self._hand_bodies = handles.hand_bodies
        # The clearance applies from the upper arm on (the bodies after the shoulder joint): the
        # base column hardly deviates from the plan, the hand must come close.
        after_shoulder = handles.arm_joints[handles.arm_joints.index(handles.shoulder_joint) + 1 :]
        clearance_bodies = {joint.child_body().index() for joint in after_shoulder} - self._hand_bodies
        self._no_clearance = handles.robot_bodies - clearance_bodies
        self._near_at_start = frozenset()
        self._rollout = None  # built on first use (the controller's plant)
        #: A :class:`~sct_drake.planning.reachability_map.ReachabilityMap` (the planner sets it), whose
        #: proved shell refuses via points no configuration reaches (:meth:`beyond_map`); None: no map.
        self.reachability = None
        #: The expected contacts per (object, frame), computed once (``feasibility.allowed_contacts``).
        self.expected_contacts: dict = {}
        # Watched for VERIFY_NEAR_M: the arm from the shoulder to the forearm, the bodies that
        # drift in the controller's null space. Not the hand and the wrist (robot.wrist_joints),
        # which follow the controlled EE and must come near what the hand grasps, nor a mount
        # lever (robot.mount_joints), which always sits millimetres from its post.
        unwatched = {joint.child_body().index() for joint in handles.wrist_joints + handles.mount_joints}
        self._not_verified = self._hand_bodies | unwatched
        self._hand_q = handles.hand_position_indices

    # -- the planning context -----------------------------------------------------------------
    def set_configuration(self, q_full: np.ndarray) -> None:
        """Copies a full plant configuration (arm, hand, objects) into the planning context."""
        self._kinematics.set_configuration(q_full)  # the hand or the objects may have moved: no cached kinematics
        # Pairs already within the clearance here (the arm's base by its mount, say) are exempt.
        self._near_at_start = (
            frozenset(frozenset((c.body_a, c.body_b)) for c in self.model.robot_near_misses(self.arm_clearance, exclude=self._no_clearance))
            if self.arm_clearance > 0
            else frozenset()
        )

    def set_arm(self, q_arm: np.ndarray) -> None:
        self._kinematics.set_arm(q_arm)

    def arm(self) -> np.ndarray:
        return self._kinematics.arm()

    @property
    def _q(self) -> np.ndarray:
        """The full plant configuration the planning context holds."""
        return self._kinematics.q_full

    @property
    def _kinematics_cache(self):
        return self._kinematics.cache

    @_kinematics_cache.setter
    def _kinematics_cache(self, value) -> None:
        self._kinematics.cache = value

    def end_effector_pose(self, q_arm: np.ndarray | None = None) -> RigidTransform:
        if q_arm is not None:
            self.set_arm(q_arm)
        return self._kinematics.pose()

    def _jacobian(self) -> np.ndarray:
        return self._kinematics.jacobian()

    # -- checks -------------------------------------------------------------------------------
    def collision_reason(self, allowed=frozenset(), *, clearance: float = 0.0) -> Reason | None:
        """A ``collision`` Reason for the deepest penetrating pair of the robot at the context's
        configuration (but the pairs in ``allowed``), or for a pair of the arm within
        ``clearance``; None if there is none."""
        started = time.perf_counter()
        contacts = self.model.robot_contacts(ignore=allowed)
        near = (
            self.model.robot_near_misses(clearance, exclude=self._no_clearance, exempt=self._near_at_start)
            if not contacts and clearance > 0
            else None
        )
        self.times.collision += time.perf_counter() - started
        labels = self.model.handles.body_label
        if near is not None:
            if near:
                closest = max(near, key=lambda c: c.depth)
                bodies = sorted({labels(b) for c in near for b in (c.body_a, c.body_b)})
                return Reason(
                    "collision",
                    f"{labels(closest.body_a)} within {(clearance - closest.depth) * 1000:.1f} mm of "
                    f"{labels(closest.body_b)} (arm clearance {clearance * 1000:.0f} mm)",
                    bodies,
                )
        if not contacts:
            return None
        deepest = max(contacts, key=lambda c: c.depth)
        bodies = sorted({labels(b) for c in contacts for b in (c.body_a, c.body_b)})
        return Reason(
            "collision",
            f"{labels(deepest.body_a)} penetrates {labels(deepest.body_b)} by {deepest.depth * 1000:.1f} mm",
            bodies,
            float(deepest.depth),
        )

    def set_posture(self, q_posture: np.ndarray | None) -> None:
        """The posture the null-space task attracts to (None: the joint centres)."""
        self._kinematics.posture = self._centre.copy() if q_posture is None else np.array(q_posture, dtype=float)

    @property
    def _posture(self) -> np.ndarray:
        return self._kinematics.posture

    def null_space_gradient(self, q: np.ndarray) -> np.ndarray:
        """The secondary task's joint step: toward the posture, and away from limits nearby."""
        return self._kinematics.null_space_gradient(q)

    def out_of_reach(self, p_goal: np.ndarray) -> Reason | None:
        """``unreachable`` if no posture of the arm reaches ``p_goal`` (:class:`~sct_drake.planning.arm_reach.ShoulderReach`):
        the pre-check of A1-A2 on the via points, before any path is built; else None."""
        distance = self._shoulder_reach.distance_beyond(p_goal, self._reach + self.tolerances.transition_position_m)
        if distance is None:
            return None
        return Reason("unreachable", f"the goal is {distance:.2f} m from the shoulder, beyond the arm's reach of {self._reach:.2f} m", [])

    def beyond_map(self, p_goal: np.ndarray, tolerances: Tolerances | None = None, *, what: str = "the goal") -> Reason | None:
        """``unreachable`` if the reachability map's shell proves that no configuration brings the
        TCP within the transition tolerance of ``p_goal`` (``planning.reachability``); else None
        (and None without a map). Clear: no measure, nothing to confirm."""
        if self.reachability is None:
            return None
        started = time.perf_counter()
        tolerance = (tolerances or self.tolerances).transition_position_m
        beyond = self.reachability.beyond_reach(p_goal, tolerance)
        self.times.map += time.perf_counter() - started
        if beyond is None:
            return None
        shell = self.reachability.shell
        return Reason(
            "unreachable",
            f"{what} is {beyond:.3f} m beyond the arm's reach ({shell.reach:.2f} m from the shoulder, "
            f"wherever the joints before it put it; the reachability map)",
            [],
        )

    def beyond_reach(self, p_goal: np.ndarray) -> Reason | None:
        """``unreachable`` if ``p_goal`` lies farther from the shoulder (where the arm is now) than
        the stretched arm reaches, by more than the transition tolerance (the EE gets that close to
        a goal just out of reach); else None."""
        p_shoulder = self._plant.CalcRelativeTransform(self._context, self._world, self._shoulder).translation()
        distance = float(np.linalg.norm(np.asarray(p_goal) - p_shoulder))
        if distance <= self._reach + self.tolerances.transition_position_m:
            return None
        return Reason("unreachable", f"the goal is {distance:.2f} m from the shoulder, beyond the arm's reach of {self._reach:.2f} m", [])

    def manipulability(self, J: np.ndarray) -> float:
        """sqrt(det(J J^T)) of an EE Jacobian ``J`` (arm columns)."""
        return self._kinematics.manipulability(J)

    def check_configuration(
        self,
        q_arm: np.ndarray,
        *,
        allowed=frozenset(),
        jacobian: np.ndarray | None = None,
        clearance: float = 0.0,
        context_at_q: bool = False,
        within_limits: bool = False,
    ) -> Reason | None:
        """Joint limits, manipulability and collisions of one arm configuration.

        ``jacobian``: the EE Jacobian at ``q_arm`` if the caller has it (saves recomputing it).
        ``context_at_q``: the caller has just put the planning context at ``q_arm`` (the IK's last
        step, :attr:`ArmKinematics.context_at_result`): setting it again would only make the
        collision query recompute the kinematics the IK left there. ``within_limits``: ``q_arm``
        was clipped to the limits (the IK's last step, :attr:`ArmKinematics.clipped`).
        """
        if not context_at_q:
            self.set_arm(q_arm)
        outside = self._kinematics.no_limit if within_limits else self._kinematics.outside_limits(q_arm)
        if outside.any():
            outside = np.flatnonzero(outside)
            return Reason("joint_limit", f"{self._joint_names[outside[0]]} outside its limits", [])
        manipulability = self.manipulability(self._jacobian() if jacobian is None else jacobian)
        if manipulability < MIN_MANIPULABILITY:
            return Reason("singularity", f"manipulability {manipulability:.2g} < {MIN_MANIPULABILITY:g}", [], manipulability)
        return self.collision_reason(allowed, clearance=clearance)

    def solve_local_ik(self, X_target, q_arm: np.ndarray, tolerances: Tolerances | None = None):
        """Damped-least-squares IK from ``q_arm`` towards ``X_target`` (a RigidTransform or a
        ``(position, rotation matrix)`` pair).

        One iteration: dq = J^T (J J^T + damping^2 I)^-1 (e - k J g) + k g, which is the damped
        pseudo-inverse step on the pose error e plus the joint-limit avoidance gradient g projected
        into the (damped) null space of J. Returns (q, position error, rotation error, joints held
        at a limit, the Jacobian at q); the plant context is left at q.
        """
        if isinstance(X_target, RigidTransform):
            p_target, R_target = X_target.translation(), X_target.rotation().matrix()
        else:  # (position, rotation matrix) arrays
            p_target, R_target = X_target
        tolerances = tolerances or self.tolerances
        return self._kinematics.solve(p_target, R_target, q_arm, tolerances.converged_position_m, tolerances.converged_rotation_rad)

    def connect(
        self, X_start: RigidTransform, X_goal: RigidTransform, q_start: np.ndarray, *, allowed=frozenset(), tolerances: Tolerances | None = None
    ) -> ConnectResult:
        """The EE path from ``X_start`` to ``X_goal`` and its joint path from ``q_start`` (arm).

        ``allowed``: body pairs whose contact is expected on this path (grasping the target).
        ``tolerances``: the task's (default: the Connector's).
        """
        tolerances = tolerances or self.tolerances
        distance = float(np.linalg.norm(X_goal.translation() - self._p_base))
        if not distance <= self._whole_reach:  # (NaN included)
            reason = Reason(
                "unreachable",
                f"the goal is {distance:.3g} m from the arm's first joint, beyond the whole arm's reach of {self._whole_reach:.2f} m",
                [],
            )
            return ConnectResult(False, [], np.zeros((0, 3)), np.zeros((0, 3, 3)), reason, 0)
        positions, rotations = interpolate_path_arrays(
            X_start, X_goal, max_linear_speed=self.max_linear_speed, max_angular_speed=self.max_angular_speed, time_step=self.check_time_step
        )
        q = np.array(q_start, dtype=float)
        q_path: list[np.ndarray] = []
        solve = self._kinematics.solve
        converged = (tolerances.converged_position_m, tolerances.converged_rotation_rad)
        for index in range(len(positions)):
            q, position_error, rotation_error, at_limit, J = solve(positions[index], rotations[index], q, *converged)
            last = index == len(positions) - 1
            tracked = tolerances.at_goal(position_error, rotation_error) if last else tolerances.on_path(position_error, rotation_error)
            if not tracked:
                if at_limit.any():
                    names = [self._joint_names[i] for i in np.flatnonzero(at_limit)]
                    reason = Reason(
                        "joint_limit", f"{', '.join(names)} at its limit; EE {position_error * 1000:.0f} mm off the path", [], position_error
                    )
                else:
                    manipulability = self.manipulability(J)
                    beyond = self.beyond_reach(positions[-1])
                    if beyond is not None:
                        reason = beyond
                    elif manipulability < MIN_MANIPULABILITY * 2:
                        reason = Reason(
                            "singularity", f"manipulability {manipulability:.2g}; EE {position_error * 1000:.0f} mm off the path", [], manipulability
                        )
                    else:
                        reason = Reason(
                            "unreachable", f"EE {position_error * 1000:.0f} mm / {rotation_error:.2f} rad off the path", [], position_error
                        )
                return ConnectResult(False, q_path, positions, rotations, reason, index)
            reason = self.check_configuration(
                q,
                allowed=allowed,
                jacobian=J,
                clearance=self.arm_clearance,
                context_at_q=self._kinematics.context_at_result,
                within_limits=self._kinematics.clipped,
            )
            if reason is not None and reason.kind == "singularity":
                reason = self.beyond_reach(positions[-1]) or reason  # stretched toward a goal out of reach
            if reason is not None:
                return ConnectResult(False, q_path, positions, rotations, reason, index)
            q_path.append(q)  # a fresh array from solve, never changed after
        return ConnectResult(True, q_path, positions, rotations)

    def rides_limit(self, q_path: list[np.ndarray]) -> bool:
        """Whether a joint of the joint path ``q_path`` comes within :data:`JOINT_LIMIT_MARGIN` of
        its limit: there the damped least squares slide along the limit while the impedance
        controller's arm stops at it, so the kinematic verdict is marginal (``feasibility``)."""
        if not q_path:
            return False
        path = np.asarray(q_path)
        return bool(((path <= self._lower + JOINT_LIMIT_MARGIN) | (path >= self._upper - JOINT_LIMIT_MARGIN)).any())

    def passes_near(self, q_path: list[np.ndarray], distance: float, *, allowed=frozenset()) -> bool:
        """Whether the arm from the shoulder to the forearm comes within ``distance`` of anything
        (but the pairs in ``allowed``) on the joint path ``q_path``."""
        self._kinematics_cache = None
        started = time.perf_counter()
        try:
            for q in q_path:
                self.set_arm(q)
                if self.model.robot_near_misses(distance, exclude=self._not_verified, exempt=allowed):
                    return True
            return False
        finally:
            self.times.collision += time.perf_counter() - started

    def held_payload(self, object_id: str, X_held: RigidTransform, X_lift_off: RigidTransform) -> Payload:
        """Object ``object_id`` held with the tool centre point at ``X_held``, where the planning
        context has the object: its mass, its centre of mass in the EE frame, and that point's
        height with the EE at ``X_lift_off`` (the grasp, where the object rests on its support)."""
        instances = [self.model.handles.objects[object_id]]
        p_EC = X_held.inverse() @ self._plant.CalcCenterOfMassPositionInWorld(self._context, instances)
        return Payload(float(self._plant.CalcTotalMass(self._context, instances)), p_EC, float((X_lift_off @ p_EC)[2]))

    def prepare_rollout(self) -> None:
        """Builds the rollout of the controller the scenario's driver runs (its control plant, some
        50 ms) if not built yet."""
        if self._rollout is None:
            self._rollout = controller_rollout(self.model.handles.scenario, speeds=self.speeds)

    def verify_on_controller_path(
        self,
        X_start: RigidTransform,
        X_goal: RigidTransform,
        q_start: np.ndarray,
        *,
        allowed=frozenset(),
        settle_s: float | None = None,
        tolerances: Tolerances | None = None,
        until_at_goal: bool = False,
        payload: Payload | None = None,
    ):
        """Checks the arm's path under the impedance controller (sec. VI-D): the rollout's
        configurations for collisions. Without ``tolerances`` reaching the via point stays the
        kinematic check's call (the rollout settles for a fixed time, while the Automaton goes on
        pushing until the EE is there: judging the rollout's EE error turned three successful
        Drawer-V trials into false positives) and the Reason (or None) is returned. With
        ``tolerances`` (the confirming layer of ``feasibility``, after a marginal kinematic
        failure) the EE must also end within the transition tolerance after ``settle_s``, and
        ``(reason, the rollout's last configuration)`` is returned. ``payload``: the object held
        in the hand on this segment (:class:`~sct_drake.planning.rollout.Payload`)."""
        self.prepare_rollout()
        q_before = self.arm()
        extra = {} if settle_s is None else {"settle_s": settle_s}
        if until_at_goal and tolerances is not None:
            extra["until_at_goal"] = tolerances  # end at the transition (``ControllerRollout.run``)
        self._kinematics_cache = None  # the context is about to hold the rollout's configurations
        found = []

        def collides(q):  # checked as the rollout goes: it ends at the first collision
            self.set_arm(q)
            reason = self.collision_reason(allowed)
            if reason is not None:
                found.append(Reason(reason.kind, f"{reason.detail} on the controller's path", reason.bodies))
            return reason is not None

        started, collision_before = time.perf_counter(), self.times.collision
        configurations, error = self._rollout.run(
            X_start, X_goal, q_start, self._q[self._hand_q], self._posture, stop=collides, payload=payload, **extra
        )
        self.times.rollout += time.perf_counter() - started - (self.times.collision - collision_before)  # its collision checks counted apart
        reason = found[0] if found else None
        if reason is None and tolerances is not None and not tolerances.at_goal(float(error[0]), float(error[1])):
            held = "" if payload is None else f", {payload.mass_kg:.2f} kg held in the hand"
            reason = Reason("unreachable", f"EE {error[0] * 1000:.0f} mm / {error[1]:.2f} rad from the via point on the controller's path{held}", [])
        self.set_arm(q_before)
        return reason if tolerances is None else (reason, configurations[-1])
