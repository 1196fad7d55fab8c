"""The simulation's collision watch (``unexpected_contacts``) and the trial IK's restarts."""

from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.math import RigidTransform

from sct_drake.apps.outcome import unexpected_contacts
from sct_drake.planning.ik import solve_ik
from sct_drake.planning.model import PlanningModel
from sct_drake.scene.scenario import load_scenario


class _Contacts:
    """Point-pair contact results of given (body A, body B) pairs."""

    def __init__(self, pairs):
        self._pairs = pairs

    def num_point_pair_contacts(self):
        return len(self._pairs)

    def point_pair_contact_info(self, i):
        a, b = self._pairs[i]
        return SimpleNamespace(bodyA_index=lambda: a, bodyB_index=lambda: b)


# bodies 1-3 are the robot (3 the hand), 7 the mug, 8 the virtual walls, 9 the table
HANDLES = SimpleNamespace(
    robot_bodies={1, 2, 3},
    body_label=lambda i: {1: "edan::link_3", 2: "edan::link_5", 3: "edan::palm", 7: "mug::mug", 8: "walls::walls", 9: "table::top"}[i],
)
ALLOWED = frozenset({frozenset((3, 7))})


def test_watch_reports_self_collision_walls_and_scene_but_not_the_hand_on_the_mug():
    found = unexpected_contacts(HANDLES, _Contacts([(1, 2), (2, 8), (3, 7), (9, 3), (7, 9)]), ALLOWED)
    assert found == ["edan::link_3 / edan::link_5", "edan::link_5 / walls::walls", "table::top / edan::palm"]


def test_watch_ignoring_self_collision_still_reports_the_walls():
    found = unexpected_contacts(HANDLES, _Contacts([(1, 2), (2, 8), (3, 7)]), ALLOWED, ignore_self_collision=True)
    assert found == ["edan::link_5 / walls::walls"]
    assert unexpected_contacts(HANDLES, _Contacts([(1, 2), (2, 1)]), ALLOWED, ignore_self_collision=True) == []


@pytest.fixture(scope="module")
def mug_model():
    model = PlanningModel(load_scenario("mug_table"))
    return model, model.plant.GetDefaultPositions()


def test_ik_from_another_initial_guess_reaches_the_pose_and_stays_near_the_seed(mug_model):
    model, q_default = mug_model
    arm = model.handles.arm_position_indices
    q_start = q_default[arm]
    X = model.handles.end_effector_frame.CalcPoseInWorld(model.plant.CreateDefaultContext())
    X_goal = RigidTransform(X.rotation(), X.translation() + [0.05, 0.0, 0.0])
    model.set_positions(q_default)
    guess = q_start + np.random.default_rng(3).normal(0.0, 0.3, len(q_start))
    q = solve_ik(model, X_goal, q_start, initial_guess=guess)
    assert q is not None
    q_full = q_default.copy()
    q_full[arm] = q
    model.set_positions(q_full)
    X_q = model.handles.end_effector_frame.CalcPoseInWorld(model.plant_context)
    assert np.linalg.norm(X_q.translation() - X_goal.translation()) < 1e-3
    assert np.abs(q - q_start).max() < 1.0  # drawn to the seed (the cost's target), not to the guess's branch
