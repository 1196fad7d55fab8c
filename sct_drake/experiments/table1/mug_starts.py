"""The search for the mug experiment's near-limit starts (sec. VI-B; :data:`trial.MUG_NEAR_LIMIT_SEED`).

The paper's mug trials start from one fixed seed configuration chosen so that kinematic limitations
make about half of them fail. Ours start from one that this search found at the scenario's nominal
activation pose (the scenario's own start, "good", is the control of ``mug_specs(starts=("good",
"near_limit"))``): IK from seeds drawn
uniformly in the arm's joint box, kept if collision-free with an arm link (mount to wrist) within
``wall_m`` of the virtual walls and a joint within ``limit_rad`` of one of its limits. The
candidates come back nearest the walls first. ``sct-drake`` does not run this search by itself:
its results are the constants of ``trial.py``, and a test checks that they still satisfy its rule.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sct_drake.planning.ik import solve_ik
from sct_drake.planning.model import PlanningModel
from sct_drake.scene.scenario import load_scenario

#: The rule of the search (module docstring).
WALL_M = 0.04
LIMIT_RAD = 0.3


@dataclass(frozen=True)
class NearLimitStart:
    q: tuple
    wall_distance_m: float
    limit_distance_rad: float
    joint_at_limit: str


def describe_start(model: PlanningModel, q_arm: np.ndarray) -> NearLimitStart | None:
    """The start's distances to the walls and the joint limits, or None if it collides."""
    handles = model.handles
    q = model.plant.GetDefaultPositions()
    q[handles.arm_position_indices] = q_arm
    model.set_positions(q)
    if model.robot_contacts():
        return None
    walls = set(model.plant.GetBodyIndices(handles.virtual_walls)) if handles.virtual_walls is not None else set()
    near = [c for c in model.robot_near_misses(1.0) if c.body_a in walls or c.body_b in walls]
    wall = min((1.0 - c.depth for c in near), default=np.inf)
    lower, upper = handles.arm_position_limits()
    margins = np.minimum(np.asarray(q_arm) - lower, upper - np.asarray(q_arm))
    joint = int(np.argmin(margins))
    return NearLimitStart(tuple(round(float(v), 3) for v in q_arm), float(wall), float(margins[joint]), handles.arm_joints[joint].name())


def near_limit_starts(
    scenario: str = "mug_table", *, candidates: int = 200, seed: int = 0, wall_m: float = WALL_M, limit_rad: float = LIMIT_RAD
) -> list[NearLimitStart]:
    """Starts at the scenario's nominal activation pose (its start's EE pose) that satisfy the
    rule of the module docstring, from ``candidates`` random IK seeds; nearest the walls first."""
    model = PlanningModel(load_scenario(scenario))
    handles = model.handles
    q_default = model.plant.GetDefaultPositions()
    X = handles.end_effector_frame.CalcPoseInWorld(model.plant.CreateDefaultContext())
    lower, upper = handles.arm_position_limits()
    rng = np.random.default_rng(seed)
    found = []
    for _ in range(int(candidates)):
        guess = rng.uniform(lower, upper)
        model.set_positions(q_default)
        q = solve_ik(model, X, guess, collision_free=True, initial_guess=guess)
        if q is None:
            continue
        start = describe_start(model, q)
        if start is not None and start.wall_distance_m <= wall_m and start.limit_distance_rad <= limit_rad:
            found.append(start)
    return sorted(found, key=lambda s: s.wall_distance_m)
