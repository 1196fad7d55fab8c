"""The bench's Drake baseline: our connect step built from Drake's stock parts, timed against ours.

:class:`DrakeBaselineConnector` is :meth:`sct_drake.planning.connect.Connector.connect` with
``DoDifferentialInverseKinematics`` in place of our damped-least-squares step and a
``SceneGraphCollisionChecker`` in place of our penetration query; :func:`compare_baseline` times
both over the A1 + A2 EE paths of every trial (:func:`run_ours`, :func:`run_baseline`,
:func:`parting`). What is the same, what differs and what is reported: docs/design-notes.md.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from pydrake.common import Parallelism
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsParameters,
    DifferentialInverseKinematicsStatus,
    DoDifferentialInverseKinematics,
)
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.planning import RobotDiagramBuilder, SceneGraphCollisionChecker

from sct_drake.experiments.statistics import counts, median, ratio, summarize
from sct_drake.geometry.interpolation import interpolate_path_arrays
from sct_drake.geometry.so3 import rotation_vector
from sct_drake.planning.connect import JOINT_LIMIT_MARGIN, MAX_IK_ITERATIONS, MAX_JOINT_STEP, MIN_MANIPULABILITY, Connector
from sct_drake.scene.plant import make_parser, populate_plant
from sct_drake.scene.scenario import Scenario
from sct_drake.scene.settings import Tolerances

if TYPE_CHECKING:
    from sct_drake.experiments.table2.tasks import TaskBench, Trial

_STUCK = DifferentialInverseKinematicsStatus.kStuck


def _no_log(message: str) -> None:
    pass


@dataclass
class BaselineConnectResult:
    """One connection of the baseline: ``waypoints`` processed (the failing one included), the arm
    configuration where it stopped, the failure kind and waypoint, the errors there."""

    success: bool
    q_end: np.ndarray
    waypoints: int
    kind: str | None = None
    failed_waypoint: int | None = None
    position_error: float = 0.0
    rotation_error: float = 0.0
    stuck: int = 0  # QP iterations that reported kStuck
    q_path: list[np.ndarray] = field(default_factory=list)  # at every waypoint passed (start excluded), as ours
    positions: np.ndarray | None = None  # the EE waypoints (n, 3) ...
    rotations: np.ndarray | None = None  # ... and (n, 3, 3)


@dataclass
class ChainResult:
    """A chain of connections (A1 + A2), stopped at its first failure."""

    success: bool
    waypoints: int  # waypoints processed (the failing one included)
    failed_segment: int | None = None
    kind: str | None = None
    failed_waypoint: int | None = None
    detail: str | None = None
    stuck: int = 0
    position_error: float | None = None  # at the failing waypoint (the baseline's; ours says it in ``detail``)
    rotation_error: float | None = None
    paths: list = field(default_factory=list)  # per segment: (q_path, positions, rotations)


class DrakeBaselineConnector:
    """The connect step from Drake's stock parts (see docs/design-notes.md).

    ``like``: our Connector, whose speeds, check step, posture and tolerances it copies;
    ``tolerances``: the default of :meth:`connect` (default: ``like``'s).
    """

    def __init__(self, scenario: Scenario, like: Connector, *, tolerances: Tolerances | None = None):
        builder = RobotDiagramBuilder(time_step=0.0)
        self.handles = populate_plant(builder.plant(), scenario, parser=make_parser(builder.plant(), builder.parser()))
        self.checker = SceneGraphCollisionChecker(
            model=builder.Build(),
            robot_model_instances=[self.handles.robot],
            edge_step_size=like.max_linear_speed * like.check_time_step,
            env_collision_padding=0.0,
            self_collision_padding=0.0,
            implicit_context_parallelism=Parallelism(1),  # one thread checks, one context
        )
        self.like = like
        self.tolerances = tolerances or like.tolerances
        self.plant = self.checker.plant()
        self._root_context = self.checker.model().CreateDefaultContext()
        self._context = self.plant.GetMyMutableContextFromRoot(self._root_context)
        self._frame = self.handles.end_effector_frame
        self._world = self.plant.world_frame()
        self._arm = self.handles.arm_position_indices
        self._arm_v = self.handles.arm_velocity_indices
        self._shoulder = self.handles.shoulder_joint.frame_on_child()
        self.max_linear_speed = like.max_linear_speed
        self.max_angular_speed = like.max_angular_speed
        self.dt = like.check_time_step
        self._lower, self._upper = self.handles.arm_position_limits()
        n = len(self._arm)
        params = DifferentialInverseKinematicsParameters(n, n)
        params.set_time_step(self.dt)
        params.set_joint_position_limits((self._lower, self._upper))
        speed = np.full(n, MAX_JOINT_STEP / self.dt)
        params.set_joint_velocity_limits((-speed, speed))
        # The null-space target velocity K (q_nominal - q) = g / dt with q_nominal = q + g per iteration.
        params.set_joint_centering_gain(np.eye(n) / self.dt)
        self.params = params
        self._zero_v = np.zeros(n)
        self._q_full = self.plant.GetDefaultPositions().copy()
        self._nominal_filters = self.checker.GetFilteredCollisionMatrix().copy()
        self._allowed: frozenset = frozenset()
        self._cache = None
        # The planning model was built by the same populate_plant: body indices coincide.
        if like.model.plant.num_bodies() != self.plant.num_bodies():
            raise RuntimeError("baseline plant differs from the planning model")

    def set_configuration(self, q_full: np.ndarray) -> None:
        self._q_full = np.array(q_full, dtype=float)
        self.plant.SetPositions(self._context, self._q_full)
        self._cache = None

    def _set_allowed(self, allowed: frozenset) -> None:
        if allowed == self._allowed:
            return
        for pair in self._allowed - allowed:
            a, b = sorted(pair)
            self.checker.SetCollisionFilteredBetween(a, b, bool(self._nominal_filters[int(a), int(b)]))
        for pair in allowed - self._allowed:
            a, b = sorted(pair)
            self.checker.SetCollisionFilteredBetween(a, b, True)
        self._allowed = allowed

    def _kinematics(self, q: np.ndarray):
        self._q_full[self._arm] = q
        self.plant.SetPositions(self._context, self._q_full)
        X = self.plant.CalcRelativeTransform(self._context, self._world, self._frame)
        J = self.plant.CalcJacobianSpatialVelocity(self._context, JacobianWrtVariable.kV, self._frame, np.zeros(3), self._world, self._world)[
            :, self._arm_v
        ]
        return X, J

    def solve_local_ik(self, p_target: np.ndarray, R_target: np.ndarray, q_arm: np.ndarray, tolerances: Tolerances):
        """DiffIK iterations from ``q_arm`` towards the pose; returns (q, position error, rotation
        error, the Jacobian at q, kStuck count). Stops like ours: converged or the iteration cap."""
        q = np.array(q_arm, dtype=float)
        stuck = 0
        for iteration in range(MAX_IK_ITERATIONS + 1):
            cached = self._cache
            if iteration == 0 and cached is not None and np.array_equal(cached[0], q):
                X, J = cached[1], cached[2]  # the previous waypoint ended here
            else:
                X, J = self._kinematics(q)
                self._cache = (q.copy(), X, J)
            error = np.empty(6)
            error[:3] = rotation_vector(R_target, X.rotation().matrix())
            error[3:] = p_target - X.translation()
            rotation_error = math.sqrt(error[:3] @ error[:3])
            position_error = math.sqrt(error[3:] @ error[3:])
            if tolerances.converged(position_error, rotation_error) or iteration == MAX_IK_ITERATIONS:
                break
            self.params.set_nominal_joint_position(q + self.like.null_space_gradient(q))
            result = DoDifferentialInverseKinematics(q, self._zero_v, error / self.dt, J, self.params)
            if result.joint_velocities is None:  # kNoSolution: the same QP again would fail again
                break
            stuck += result.status == _STUCK
            q = np.clip(q + result.joint_velocities * self.dt, self._lower, self._upper)
        return q, position_error, rotation_error, J, stuck

    def _beyond_reach(self, p_goal: np.ndarray) -> bool:
        p_shoulder = self.plant.CalcRelativeTransform(self._context, self._world, self._shoulder).translation()
        return float(np.linalg.norm(np.asarray(p_goal) - p_shoulder)) > self.like._reach

    def connect(
        self, X_start: RigidTransform, X_goal: RigidTransform, q_start: np.ndarray, *, allowed=frozenset(), tolerances: Tolerances | None = None
    ) -> BaselineConnectResult:
        """Follows the waypoints of our connect from ``q_start`` (arm) with the checks of ours."""
        tolerances = tolerances or self.tolerances
        self._set_allowed(frozenset(allowed))
        positions, rotations = interpolate_path_arrays(
            X_start, X_goal, max_linear_speed=self.max_linear_speed, max_angular_speed=self.max_angular_speed, time_step=self.dt
        )
        q = np.array(q_start, dtype=float)
        q_path: list[np.ndarray] = []
        stuck = 0
        for index in range(len(positions)):
            q, position_error, rotation_error, J, count = self.solve_local_ik(positions[index], rotations[index], q, tolerances)
            stuck += count
            last = index == len(positions) - 1
            kind = None
            if not (tolerances.at_goal if last else tolerances.on_path)(position_error, rotation_error):
                at_limit = (q <= self._lower + JOINT_LIMIT_MARGIN) | (q >= self._upper - JOINT_LIMIT_MARGIN)
                if at_limit.any():
                    kind = "joint_limit"
                elif self._beyond_reach(positions[-1]):
                    kind = "unreachable"
                elif self.like.manipulability(J) < MIN_MANIPULABILITY * 2:
                    kind = "singularity"
                else:
                    kind = "unreachable"
            elif self.like.manipulability(J) < MIN_MANIPULABILITY:
                kind = "unreachable" if self._beyond_reach(positions[-1]) else "singularity"
            else:
                self._q_full[self._arm] = q
                if not self.checker.CheckConfigCollisionFree(self._q_full):
                    kind = "collision"
            if kind is not None:
                return BaselineConnectResult(False, q, index + 1, kind, index, position_error, rotation_error, stuck, q_path, positions, rotations)
            q_path.append(q)
        return BaselineConnectResult(True, q, len(positions), None, None, position_error, rotation_error, stuck, q_path, positions, rotations)

    def collision_free(self, q_full: np.ndarray, allowed=frozenset()) -> bool:
        self._set_allowed(frozenset(allowed))
        return bool(self.checker.CheckConfigCollisionFree(np.asarray(q_full, dtype=float)))


# --------------------------------------------------------------------------------------------
# the chains and their comparison


def run_ours(connector: Connector, segments, q_full: np.ndarray, tolerances: Tolerances | None = None) -> ChainResult:
    """Our connect over ``segments`` from ``q_full``, set up as A1-A2 sets it up (the start's
    configuration as the null-space posture, the task's tolerances)."""
    connector.set_configuration(q_full)
    q = connector.arm()
    connector.set_posture(q)
    waypoints = 0
    paths = []
    for index, (X_a, X_b, allowed) in enumerate(segments):
        result = connector.connect(X_a, X_b, q, allowed=allowed, tolerances=tolerances)
        paths.append((result.q_path, result.positions, result.rotations))
        waypoints += len(result.q_path) + (0 if result.success else 1)
        if not result.success:
            return ChainResult(False, waypoints, index, result.reason.kind, result.failed_waypoint, result.reason.detail, paths=paths)
        q = result.q_end
    return ChainResult(True, waypoints, paths=paths)


def run_baseline(baseline: DrakeBaselineConnector, segments, q_full: np.ndarray, tolerances: Tolerances | None = None) -> ChainResult:
    """The baseline over ``segments`` from ``q_full``, with the same posture and tolerances."""
    baseline.set_configuration(q_full)
    q = np.array(q_full, dtype=float)[baseline._arm]
    baseline.like.set_posture(q)  # the posture of our null-space step, which the baseline's centring follows
    waypoints = stuck = 0
    paths = []
    for index, (X_a, X_b, allowed) in enumerate(segments):
        result = baseline.connect(X_a, X_b, q, allowed=allowed, tolerances=tolerances)
        paths.append((result.q_path, result.positions, result.rotations))
        waypoints += result.waypoints
        stuck += result.stuck
        if not result.success:
            detail = f"EE {result.position_error * 1000:.1f} mm / {result.rotation_error:.3f} rad off"
            return ChainResult(
                False, waypoints, index, result.kind, result.failed_waypoint, detail, stuck, result.position_error, result.rotation_error, paths
            )
        q = result.q_end
    return ChainResult(True, waypoints, stuck=stuck, paths=paths)


def _errors_at(baseline: DrakeBaselineConnector, result: ChainResult, segment: int, waypoint: int) -> tuple[float, float] | None:
    """The EE errors of ``result``'s joint path at a waypoint it passed (None if it did not)."""
    if segment >= len(result.paths) or waypoint >= len(result.paths[segment][0]):
        return None
    q_path, positions, rotations = result.paths[segment]
    X, _ = baseline._kinematics(q_path[waypoint])
    return (
        float(np.linalg.norm(positions[waypoint] - X.translation())),
        float(np.linalg.norm(rotation_vector(rotations[waypoint], X.rotation().matrix()))),
    )


def parting(baseline: DrakeBaselineConnector, ours: ChainResult, theirs: ChainResult) -> dict:
    """Where two chains with different verdicts part: the first failure's segment and waypoint,
    and each side's kind, detail and EE errors there (the failing side's own, or the errors at
    that waypoint of the side that passed it)."""
    failing = min((r for r in (ours, theirs) if not r.success), key=lambda r: (r.failed_segment, r.failed_waypoint))
    segment, waypoint = failing.failed_segment, failing.failed_waypoint
    sides = {}
    for name, result in (("ours", ours), ("drake", theirs)):
        failed_here = not result.success and (result.failed_segment, result.failed_waypoint) == (segment, waypoint)
        errors = (result.position_error, result.rotation_error) if failed_here else _errors_at(baseline, result, segment, waypoint)
        sides[name] = {
            "success": result.success,
            "kind": result.kind,
            "stop": None if result.success else [result.failed_segment, result.failed_waypoint],
            "detail": result.detail,
            "position_error_m": None if errors is None else errors[0],
            "rotation_error_rad": None if errors is None else errors[1],
        }
    sides["drake"]["stuck_iterations"] = theirs.stuck
    return {"segment": segment, "waypoint": waypoint, **sides}


def _side(name: str, side: dict) -> str:
    text = f"{name} passes" if side["success"] else f"{name} fails ({side['kind']})"
    if side["position_error_m"] is not None:
        text += f" {side['position_error_m'] * 1000:.1f} mm / {side['rotation_error_rad']:.3f} rad off"
    elif side["detail"]:
        text += f": {side['detail']}"
    return text


def compare_baseline(bench: TaskBench, baseline: DrakeBaselineConnector, trials: list[Trial], *, log: Callable[[str], None] = _no_log) -> dict:
    """Times our connect chain and the baseline's over the A1 + A2 EE paths of ``trials``; logs
    where they part on the trials whose verdicts differ."""
    records = []
    connector = bench.planner.connector
    tolerances = bench.task.tolerances
    if trials:  # warm up both (first-call allocations), not timed
        segments = bench.segments(trials[0])
        run_ours(connector, segments, trials[0].q_full, tolerances)
        run_baseline(baseline, segments, trials[0].q_full, tolerances)
    tag = f"[{bench.spec.key}]"
    for number, trial in enumerate(trials):
        segments = bench.segments(trial)
        start = time.perf_counter()
        ours = run_ours(connector, segments, trial.q_full, tolerances)
        ours_s = time.perf_counter() - start
        start = time.perf_counter()
        theirs = run_baseline(baseline, segments, trial.q_full, tolerances)
        theirs_s = time.perf_counter() - start
        where = None
        if ours.success != theirs.success:
            where = {"trial": number, "draw": trial.draw.index, "feasible": trial.feasible, **parting(baseline, ours, theirs)}
            log(
                f"{tag} baseline disagrees on trial {number} (draw {trial.draw.index}, {'feasible' if trial.feasible else 'infeasible'}) "
                f"from segment {where['segment']} waypoint {where['waypoint']}: {_side('ours', where['ours'])}; "
                f"{_side('Drake', where['drake'])}; Drake kStuck iterations {theirs.stuck}"
            )
        records.append((ours, ours_s, theirs, theirs_s, where))
    summary = baseline_summary(records)
    log(
        f"{tag} baseline over {len(records)} chains: ours median {(summary['ours']['median_s'] or 0) * 1e3:.1f} ms, "
        f"Drake DiffIK + SceneGraphCollisionChecker median {(summary['drake']['median_s'] or 0) * 1e3:.1f} ms, "
        f"ratio median {summary['ratio_median'] or 0:.2f}, agreement {(summary['agreement'] or 0) * 100:.0f}%"
    )
    return summary


def baseline_summary(records) -> dict:
    """The per-task summary of (ours, our time, Drake's, Drake's time, where they part or None) records."""
    ours_times, base_times = [r[1] for r in records], [r[3] for r in records]
    ours_cell, base_cell = summarize(ours_times), summarize(base_times)
    ours_per_wp = [r[1] / max(r[0].waypoints, 1) for r in records]
    base_per_wp = [r[3] / max(r[2].waypoints, 1) for r in records]
    disagreements = [r[4] for r in records if r[4] is not None]
    return {
        "ours": ours_cell,
        "drake": base_cell,
        "ratio_median": median([b / o for o, b in zip(ours_times, base_times) if o > 0]),
        "ratio_of_medians": ratio(base_cell["median_s"], ours_cell["median_s"]),
        "per_waypoint": {
            "ours_median_s": median(ours_per_wp),
            "drake_median_s": median(base_per_wp),
            "ratio_median": median([b / o for o, b in zip(ours_per_wp, base_per_wp) if o > 0]),
            "ours_waypoints_median": median([r[0].waypoints for r in records]),
            "drake_waypoints_median": median([r[2].waypoints for r in records]),
        },
        "agreement": (sum(r[0].success == r[2].success for r in records) / len(records)) if records else None,
        "same_stop": (sum((r[0].success, r[0].waypoints) == (r[2].success, r[2].waypoints) for r in records) / len(records)) if records else None,
        "ours_failures": counts(r[0].kind for r in records if not r[0].success),
        "drake_failures": counts(r[2].kind for r in records if not r[2].success),
        "drake_stuck_iterations": sum(r[2].stuck for r in records),
        "disagreements": disagreements,
        "n": len(records),
    }


def baseline_report(per_task: dict) -> dict:
    """``report['baseline']`` of ``sct-drake bench``: the per-task summaries and their medians."""
    measured = [s for s in per_task.values() if s["n"]]
    return {
        "method": "Drake DoDifferentialInverseKinematics (one QP per IK iteration) + SceneGraphCollisionChecker."
        "CheckConfigCollisionFree per waypoint, over the same interpolate_path waypoints, tolerances (the task's "
        "Tolerances: converged, at_goal, on_path), posture, manipulability floor and expected contacts as our "
        "Connector; timed over the A1 + A2 EE paths of every trial",
        "ratio": "baseline time / our time (our speed as a multiple of the baseline's)",
        "per_task": per_task,
        "ratio_median": median([s["ratio_median"] for s in measured]) if measured else None,
        "agreement_median": median([s["agreement"] for s in measured]) if measured else None,
    }


__all__ = [
    "BaselineConnectResult",
    "ChainResult",
    "DrakeBaselineConnector",
    "baseline_report",
    "baseline_summary",
    "compare_baseline",
    "parting",
    "run_baseline",
    "run_ours",
]
