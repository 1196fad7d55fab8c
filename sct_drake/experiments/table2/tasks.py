"""The tasks of the computation-time benchmark (Table II): the measured steps, the task
specifications and the paper's figures, and :class:`TaskBench`, which draws a task's start
configurations and runs the planner from them (``sct_drake.experiments.table2.bench`` says how)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform

from sct_drake.experiments.table1.trial import activation_pose
from sct_drake.planning import PlanningSubsystem, RefinementSettings
from sct_drake.planning.feasibility import allowed_contacts, check_feasibility
from sct_drake.planning.ik import solve_ik
from sct_drake.scene.scenario import Scenario, ScenarioError, load_scenario

STEP_INFEASIBLE = "A1-A2 (infeasible)"
STEP_FEASIBLE = "A1-B4 (feasible)"
STEP_INSTANTIATION = "B5 (feasible)"
STEPS = (STEP_INFEASIBLE, STEP_FEASIBLE, STEP_INSTANTIATION)

#: The EE is pulled back before the entry by a uniform distance in this range (m).
PULL_BACK_M = (0.02, 0.12)
#: At most this many draws per requested trial (per task).
MAX_DRAWS_PER_TRIAL = 40
DEFAULT_TRIALS = 20


@dataclass(frozen=True)
class BenchTaskSpec:
    key: str  # the task template's name, the key in the results
    label: str  # the column of Table II
    scenario: str
    rpy_range: tuple[float, float, float]  # +- roll, pitch, yaw (rad), EE frame


#: The tasks of Table II, in the paper's column order (the order fixes the random streams).
TASKS: dict[str, BenchTaskSpec] = {
    "mug": BenchTaskSpec("mug", "Mug", "mug_table", (0.8, 0.2, 0.3)),
    "container": BenchTaskSpec("container", "Container", "container_shelf", (0.8, 0.2, 0.3)),
    "drawer_h": BenchTaskSpec("drawer_h", "Drawer-H", "drawer_h_side", (0.3, 1.58, 0.3)),
}

#: Table II of the paper: (mean, std) in seconds over 20 trials.
PAPER_TABLE_II = {
    "mug": {STEP_INFEASIBLE: (0.43, 0.16), STEP_FEASIBLE: (1.55, 0.40), STEP_INSTANTIATION: (0.07, 0.03)},
    "container": {STEP_INFEASIBLE: (0.63, 0.45), STEP_FEASIBLE: (2.86, 1.04), STEP_INSTANTIATION: (0.07, 0.04)},
    "drawer_h": {STEP_INFEASIBLE: (0.48, 0.31), STEP_FEASIBLE: (2.17, 0.55), STEP_INSTANTIATION: (0.08, 0.03)},
}


def _no_log(message: str) -> None:
    pass


# --------------------------------------------------------------------------------------------
# draws and trials


@dataclass
class Draw:
    """One sampled start: TSR coordinates, perturbation, EE pose, arm configuration (None: IK failed)."""

    index: int
    b: np.ndarray
    pull_back_m: float
    rpy: np.ndarray
    X_WE: RigidTransform
    q_arm: np.ndarray | None


@dataclass
class Trial:
    draw: Draw
    q_full: np.ndarray
    feasible: bool
    failed_step: str | None
    reason_kind: str | None
    start_valid: bool
    timing_s: dict
    b_entry: np.ndarray
    X_activation: RigidTransform
    roadmap_samples: int | None = None
    #: Seconds per phase of each step: ``{"feasibility": {...}, "refinement": {...} or None}``.
    phases_s: dict = field(default_factory=dict)


class TaskBench:
    """One task's planner, its placed task and the draws of sec. VI-C."""

    def __init__(self, spec: BenchTaskSpec, *, scenario: Scenario | None = None, settings: RefinementSettings | None = None):
        self.spec = spec
        self.scenario = scenario or load_scenario(spec.scenario)
        self.settings = settings or RefinementSettings()
        self.planner = PlanningSubsystem(self.scenario, settings=self.settings)
        self.model = self.planner.model
        self.task_id = self._find_task()
        self.q_default = self.model.plant.GetDefaultPositions().copy()
        self.arm_indices = self.model.handles.arm_position_indices
        self.q_seed = self.q_default[self.arm_indices].copy()
        self.model.set_positions(self.q_default)
        self.task = self.planner.tasks()[self.task_id]  # placed at the objects' default poses
        self.task_number = list(TASKS).index(spec.key) if spec.key in TASKS else 0

    def _find_task(self) -> str:
        for task_id, task in self.planner.tasks().items():
            if task.template.name == self.spec.key:
                return task_id
        raise ScenarioError(f"{self.scenario.source}: no object with a '{self.spec.key}' task")

    def rng(self, seed: int) -> np.random.Generator:
        return np.random.default_rng([int(seed), self.task_number])

    def start_pose(self, b: np.ndarray, pull_back_m: float, rpy: np.ndarray) -> RigidTransform:
        """The activation pose of a draw (see the module docstring)."""
        poses = self.task.tsr.poses(b)
        X_entry = poses[0]
        approach = poses[1].translation() - X_entry.translation()
        norm = float(np.linalg.norm(approach))
        approach = approach / norm if norm > 1e-9 else None  # None: along the EE's z
        return activation_pose(X_entry, rpy, pull_back_m=pull_back_m, approach=approach)

    def draw(self, rng: np.random.Generator, index: int) -> Draw:
        b = self.task.tsr.sample(rng)
        pull_back = float(rng.uniform(*PULL_BACK_M))
        limits = np.asarray(self.spec.rpy_range)
        rpy = rng.uniform(-limits, limits)
        X_WE = self.start_pose(b, pull_back, rpy)
        self.model.set_positions(self.q_default)  # the frozen joints (hand, objects) at their defaults
        q_arm = solve_ik(self.model, X_WE, self.q_seed, collision_free=False)
        return Draw(index, b, pull_back, rpy, X_WE, None if q_arm is None else np.asarray(q_arm, dtype=float))

    def draws(self, seed: int):
        """The draws of ``seed``, in order, without end."""
        rng = self.rng(seed)
        index = 0
        while True:
            yield self.draw(rng, index)
            index += 1

    def full_configuration(self, q_arm: np.ndarray) -> np.ndarray:
        q = self.q_default.copy()
        q[self.arm_indices] = q_arm
        return q

    def run_trial(self, draw: Draw, *, classify_only: bool = False) -> Trial:
        """Plans from a draw. ``classify_only``: A1-A2 only (the feasible cell is already full)."""
        q_full = self.full_configuration(draw.q_arm)
        connector = self.planner.connector
        connector.set_configuration(q_full)
        start_valid = connector.check_configuration(draw.q_arm) is None  # not timed
        if classify_only:
            feasibility = check_feasibility(connector, self.task, q_full)
            timing = {"feasibility": feasibility.time_s, "refinement": None, "instantiation": None}
            samples, phases = None, {"feasibility": feasibility.phases_s, "refinement": None}
        else:
            result = self.planner.plan(self.task_id, q_full, settings=self.settings)
            feasibility, timing = result.feasibility, result.timing_s
            samples = len(result.refinement.samples) if result.refinement else None
            phases = result.phases_s
        return Trial(
            draw,
            q_full,
            feasibility.feasible,
            feasibility.failed_step,
            feasibility.reason.kind if feasibility.reason else None,
            start_valid,
            dict(timing),
            feasibility.b_entry.copy(),
            feasibility.X_activation,
            samples,
            phases,
        )

    def segments(self, trial: Trial) -> list[tuple[RigidTransform, RigidTransform, frozenset]]:
        """The EE paths of the trial's A1 + A2: activation -> entry -> ... -> last via point."""
        poses = self.task.tsr.poses(trial.b_entry)
        connector = self.planner.connector
        segments = [(trial.X_activation, poses[0], allowed_contacts(connector, self.task, 0))]
        for index in range(1, len(poses)):
            segments.append((poses[index - 1], poses[index], allowed_contacts(connector, self.task, index)))
        return segments
