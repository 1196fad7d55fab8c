"""The virtual walls in every mode: a look-ahead that stops a commanded motion before any robot
body comes within a margin of the walls, the wheelchair or its user.

:class:`WallGuard` judges every new command outside a task (default mode, guided, after an abort)
before the state machine takes it: where the configuration estimated ``lookahead_s`` ahead brings a
robot body within ``margin_m`` of a protected body and nearer than now, the command is refused and
the previous one kept. How it estimates and queries: docs/design-notes.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, Role
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable

from sct_drake.geometry.so3 import rotation_vector
from sct_drake.planning.model import PlanningModel
from sct_drake.planning.rollout import REST_SPEED_RAD_S

#: The clearance every robot body keeps from the walls and the wheelchair (m).
WALL_MARGIN_M = 0.03
#: The base column (the robot's bodies inboard of its shoulder joint: the mount lever, the first
#: links), which sits beside the wheelchair's frame and cannot reach the user, keeps only this
#: clearance from it: no contact, but no stop for passing 5 mm from a wheel as it turns (m).
BASE_MARGIN_M = 0.002
#: How far ahead along the commanded motion the arm is judged (s at the commanded speed): the
#: interpolator's braking and the impedance controller's lag carry the arm on after a stop.
WALL_LOOKAHEAD_S = 0.3
#: The command leads the measured EE by at most this much (m, rad) outside a task: an arm held
#: back (by a wall, a joint limit, its torque limits) does not have a command run away from it.
LEASH_M = 0.1
LEASH_RAD = 0.5
#: A step that keeps a pair's distance within this of its distance now is "along the wall" (m).
ALONG_WALL_M = 1e-4
#: Damping of the least-squares steps (the EE Jacobian near a singularity), and their number.
DAMPING = 0.05
IK_STEPS = 3


@dataclass(frozen=True)
class WallVerdict:
    """What :meth:`WallGuard.judge` found: ``allowed``; if not, the nearest pair's labels and its
    distance (m) at the look-ahead."""

    allowed: bool
    pair: tuple[str, str] | None = None
    distance_m: float | None = None
    #: Refused because the command would lead the arm by more than the leash (not a wall).
    leash: bool = False
    #: The arm's own motion (its measured velocity) carries a body into the margin: the command
    #: goes back to the measured pose, a stop.
    stop: bool = False


ALLOWED = WallVerdict(True)
LEASHED = WallVerdict(False, leash=True)


class WallScratch:
    """A scratch context of the planning model's diagram, filtered to robot-protected pairs."""

    def __init__(self, guard: "WallGuard"):
        self.guard = guard
        self.context = guard.model.diagram.CreateDefaultContext()
        self.plant_context = guard.model.plant.GetMyMutableContextFromRoot(self.context)
        self.scene_graph_context = guard.model.scene_graph.GetMyMutableContextFromRoot(self.context)
        guard.model.scene_graph.collision_filter_manager(self.scene_graph_context).Apply(guard.filters)


class WallGuard:
    """Judges commanded EE motions against the virtual walls and the wheelchair (docs/design-notes.md)."""

    def __init__(self, model: PlanningModel, *, margin_m: float = WALL_MARGIN_M, lookahead_s: float = WALL_LOOKAHEAD_S):
        if not (margin_m > 0 and lookahead_s >= 0):
            raise ValueError(f"WallGuard: margin_m must be positive and lookahead_s non-negative, got {margin_m}, {lookahead_s}")
        self.model = model
        self.margin_m = float(margin_m)
        self.lookahead_s = float(lookahead_s)
        handles = model.handles
        plant = model.plant
        protected_instances = [i for i in (handles.virtual_walls, handles.wheelchair) if i is not None]
        inspector = model.scene_graph.model_inspector()
        robot, protected, others = [], [], []
        self._label = {}
        outboard = set(plant.GetBodiesKinematicallyAffectedBy([handles.shoulder_joint.index()])) if handles.shoulder_joint else None
        self._geometry_margin = {}  # robot geometry -> its clearance
        for geometry_id in inspector.GetAllGeometryIds(Role.kProximity):
            body = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id))
            self._label[geometry_id] = f"{handles.body_label(body.index())}"
            if body.model_instance() == handles.robot:
                robot.append(geometry_id)
                base = outboard is not None and body.index() not in outboard
                self._geometry_margin[geometry_id] = min(BASE_MARGIN_M, self.margin_m) if base else self.margin_m
            elif body.model_instance() in protected_instances:
                protected.append(geometry_id)
                self._label[geometry_id] = inspector.GetName(geometry_id)  # scoped: virtual_walls::torso_wall
            else:
                others.append(geometry_id)
        self.enabled = bool(robot and protected)
        self.filters = (
            CollisionFilterDeclaration()
            .ExcludeWithin(GeometrySet(robot))
            .ExcludeWithin(GeometrySet(protected + others))
            .ExcludeBetween(GeometrySet(robot), GeometrySet(others))
        )
        self._frame = handles.end_effector_frame
        self._world = plant.world_frame()
        self._arm_q = np.asarray(handles.arm_position_indices, dtype=int)
        self._arm_v = np.asarray(handles.arm_velocity_indices, dtype=int)
        self._query_port = model.scene_graph.get_query_output_port()
        # Pairs within the margin at the start configuration (a base link by its mount post) are
        # near by design: each keeps half its distance there instead of the margin.
        at_start = self._distances(self.new_scratch(), plant.GetDefaultPositions()) if self.enabled else {}
        self._pair_margin = {pair: min(distance / 2, self._robot_margin(pair)) for pair, distance in at_start.items()}

    def _robot_margin(self, pair) -> float:
        a, b = pair
        return self._geometry_margin.get(a, self._geometry_margin.get(b, self.margin_m))

    def _margin(self, pair) -> float:
        """The clearance a pair keeps: the margin, the base column's, or half its start distance."""
        margin = self._pair_margin.get(pair)
        return self._robot_margin(pair) if margin is None else margin

    def new_scratch(self) -> WallScratch:
        return WallScratch(self)

    def _distances(self, scratch: WallScratch, q_full: np.ndarray) -> dict:
        """{(geometry A, geometry B): signed distance} of robot-protected pairs within the margin at ``q_full``."""
        self.model.plant.SetPositions(scratch.plant_context, q_full)
        query = self._query_port.Eval(scratch.scene_graph_context)
        return {(pair.id_A, pair.id_B): float(pair.distance) for pair in query.ComputeSignedDistancePairwiseClosestPoints(self.margin_m)}

    def _toward(self, scratch: WallScratch, q_full: np.ndarray, p: np.ndarray, R: np.ndarray) -> np.ndarray:
        """The configuration from ``q_full`` with the EE at (p, R), by damped steps of the
        dynamically consistent inverse of the EE Jacobian (``M^-1 J^T (J M^-1 J^T)^-1``): the
        joint motion by which an impedance-controlled arm closes an EE error (the elbow swings as
        the arm's inertia has it, not as the shortest joint path would)."""
        plant, context = self.model.plant, scratch.plant_context
        q = np.array(q_full, dtype=float)
        for _ in range(IK_STEPS):
            plant.SetPositions(context, q)
            X = plant.CalcRelativeTransform(context, self._world, self._frame)
            error = np.concatenate([rotation_vector(R, X.rotation().matrix()), p - X.translation()])
            J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, self._frame, np.zeros(3), self._world, self._world)
            J = J[:, self._arm_v]
            M_inv_Jt = np.linalg.solve(plant.CalcMassMatrix(context)[np.ix_(self._arm_v, self._arm_v)], J.T)
            A = J @ M_inv_Jt
            q[self._arm_q] += M_inv_Jt @ np.linalg.solve(A + DAMPING**2 * np.trace(A) / 6 * np.eye(6), error)
        return q

    def near(self, scratch: WallScratch, q_full: np.ndarray) -> bool:
        """Whether any robot body is within the margin of a protected body at ``q_full`` (pairs
        near by design within theirs)."""
        return any(distance < self._margin(pair) for pair, distance in self._distances(scratch, q_full).items())

    def _nearest_refused(self, ahead: dict, now: dict):
        """The nearest pair of ``ahead`` that is refused against ``now`` ((pair, distance) or None):
        nearer than now within its margin, or deep in it (half of it) and not moving away."""
        worst = None
        for pair, distance in ahead.items():
            margin = self._margin(pair)
            if distance >= margin:
                continue
            before = now.get(pair, np.inf)
            nearer = distance < before - ALONG_WALL_M
            away = distance > before + ALONG_WALL_M
            if not (nearer or (distance < margin / 2 and not away)):
                continue
            if worst is None or distance < worst[1]:
                worst = (pair, distance)
        return worst

    def _verdict(self, worst, **flags) -> WallVerdict:
        (a, b), distance = worst
        return WallVerdict(False, (self._label[a], self._label[b]), distance, **flags)

    def judge(
        self,
        scratch: WallScratch,
        q_full: np.ndarray,
        v_full: np.ndarray | None,
        X_measured: RigidTransform,
        X_from: RigidTransform,
        X_to: RigidTransform,
        dt: float,
    ) -> WallVerdict:
        """Whether the command may move from ``X_from`` to ``X_to`` (one period ``dt`` of the state
        machine) with the arm measured at ``q_full``, moving at ``v_full`` (its EE at ``X_measured``).

        First the arm's own motion: carried on at its measured velocity for the look-ahead, does a
        body come into the margin? Then stop (``stop``). Then the new command: would it lead the
        arm by more than the leash (``leash``), or would the arm, driven to it and on along its
        motion for the look-ahead, bring a body into the margin? Then the previous command holds."""
        if not self.enabled:
            return ALLOWED
        now = None
        if v_full is not None:
            v_arm = np.asarray(v_full, dtype=float)[self._arm_v]
            if np.max(np.abs(v_arm), initial=0.0) > REST_SPEED_RAD_S:
                q_coast = np.array(q_full, dtype=float)
                q_coast[self._arm_q] += v_arm * self.lookahead_s
                coast = self._distances(scratch, q_coast)
                if coast:
                    now = self._distances(scratch, q_full)
                    worst = self._nearest_refused(coast, now)
                    if worst is not None:
                        return self._verdict(worst, stop=True)
        p_from, p_to = X_from.translation(), X_to.translation()
        R_from, R_to = X_from.rotation().matrix(), X_to.rotation().matrix()
        linear = p_to - p_from
        angular = rotation_vector(R_to, R_from)
        if not (np.any(linear) or np.any(angular)):
            return ALLOWED  # no new motion
        p_measured, R_measured = X_measured.translation(), X_measured.rotation().matrix()
        lead = np.linalg.norm(p_to - p_measured), np.linalg.norm(rotation_vector(R_to, R_measured))
        if (lead[0] > LEASH_M and lead[0] > np.linalg.norm(p_from - p_measured)) or (
            lead[1] > LEASH_RAD and lead[1] > np.linalg.norm(rotation_vector(R_from, R_measured))
        ):
            return LEASHED  # farther ahead of the arm than the leash, and getting farther
        scale = self.lookahead_s / dt if dt > 0 else 0.0
        # Where the arm heads: the new command, carried on along its motion for the look-ahead.
        p_ahead = p_to + linear * scale
        angle = float(np.linalg.norm(angular)) * scale
        R_ahead = (RotationMatrix(AngleAxis(angle, angular / np.linalg.norm(angular))).matrix() @ R_to) if angle > 0 else R_to
        q_ahead = self._toward(scratch, q_full, p_ahead, R_ahead)
        ahead = self._distances(scratch, q_ahead)
        if not ahead:
            return ALLOWED
        now = self._distances(scratch, q_full) if now is None else now
        worst = self._nearest_refused(ahead, now)
        return ALLOWED if worst is None else self._verdict(worst)
