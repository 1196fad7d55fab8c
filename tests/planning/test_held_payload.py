"""A held object's weight on the planner's controller rollout: the arm sags under it as the
simulated arm does (the impedance law does not compensate it), and the confirming layer judges the
lift's via point with it in the hand."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydrake.math import RigidTransform
from rollout_parts import at_default_start, rolled_pose

from sct_drake.planning.feasibility import check_feasibility, held_payload
from sct_drake.planning.rollout import LIFT_OFF_RAMP_M, ControllerRollout, Payload, controller_rollout
from sct_drake.scene.tasks import tasks_for_scenario


@pytest.fixture(scope="module")
def mug_table():
    scenario, model, connector, q_full = at_default_start("mug_table")
    return scenario, model, connector, ControllerRollout(scenario), q_full


def _settled_drop(rollout, connector, q_full, model, payload):
    """How far (m, world z) the EE settles below the pose it holds, the payload in the hand."""
    q_arm, q_hand = connector.arm(), q_full[model.handles.hand_position_indices]
    X = connector.end_effector_pose()
    configurations, _ = rollout.run(X, X, q_arm, q_hand, q_arm, settle_s=6.0, payload=payload)
    return X.translation() - rolled_pose(rollout, configurations[-1], q_hand).translation()


@pytest.mark.parametrize("mass_kg", [1.0, 2.5])
def test_a_payload_at_the_tool_centre_point_sags_the_ee_by_its_weight_over_the_stiffness(mug_table, mass_kg):
    _, model, connector, rollout, q_full = mug_table
    drop = _settled_drop(rollout, connector, q_full, model, Payload(mass_kg, np.zeros(3)))
    expected = mass_kg * 9.81 / rollout.law.gains.translational_stiffness  # K e = f at equilibrium
    assert drop[2] == pytest.approx(expected, rel=0.1)
    assert np.linalg.norm(drop[:2]) < 0.2 * expected  # straight down


def test_an_object_still_on_its_support_does_not_pull_the_hand_down(mug_table):
    _, model, connector, rollout, q_full = mug_table
    p_EC = np.array([0.0, 0.0, 0.02])
    z_C = float((connector.end_effector_pose() @ p_EC)[2])
    drop = _settled_drop(rollout, connector, q_full, model, Payload(2.5, p_EC, lift_off_z=z_C))
    assert abs(drop[2]) <= LIFT_OFF_RAMP_M  # the support carries it: the hand stays within the ramp
    hanging = _settled_drop(rollout, connector, q_full, model, Payload(2.5, p_EC, lift_off_z=z_C - 0.1))
    assert hanging[2] > 0.02  # lifted well clear, the whole weight hangs on the hand


@given(st.floats(0.0, 5.0), st.floats(-1.0, 2.0), st.floats(-1.1, 2.1), st.floats(-1.1, 2.1))
def test_the_carried_share_rises_from_none_at_the_lift_off_to_all_of_it_one_ramp_above(mass, lift_off, z, z2):
    payload = Payload(mass, np.zeros(3), lift_off_z=lift_off)
    share, share2 = payload.carried_share(z), payload.carried_share(z2)
    assert 0.0 <= share <= 1.0
    assert (share == 0.0) == (z <= lift_off)
    if z - lift_off >= LIFT_OFF_RAMP_M:
        assert share == 1.0
    elif z - lift_off < LIFT_OFF_RAMP_M * (1.0 - 1e-9):  # (the division's rounding aside)
        assert share < 1.0
    assert (share - share2) * (z - z2) >= 0.0  # never less weight higher up
    assert Payload(mass, np.zeros(3)).carried_share(z) == 1.0  # no support: it hangs


def test_no_payload_and_a_massless_one_roll_out_the_same(mug_table):
    _, model, connector, rollout, q_full = mug_table
    q_arm, q_hand = connector.arm(), q_full[model.handles.hand_position_indices]
    X = connector.end_effector_pose()
    X_goal = RigidTransform(X.rotation(), X.translation() + [0.05, 0.0, 0.05])
    bare, _ = rollout.run(X, X_goal, q_arm, q_hand, q_arm)
    massless, _ = rollout.run(X, X_goal, q_arm, q_hand, q_arm, payload=Payload(0.0, np.array([0.0, 0.0, 0.1])))
    assert np.allclose(bare, massless, atol=1e-12)


def test_a_velocity_arm_holds_a_payload_without_sagging():
    scenario, model, connector, q_full = at_default_start("container_shelf_jaco2_velocity")
    rollout = controller_rollout(scenario)
    drop = _settled_drop(rollout, connector, q_full, model, Payload(2.0, np.zeros(3)))
    assert np.abs(drop).max() < 1e-3


def test_the_held_payload_is_the_mugs_mass_at_its_centre_only_on_the_lift(mug_table):
    _, model, connector, _, _ = mug_table
    task = _tasks(model)["mug"]
    poses = task.tsr.poses(task.tsr.closest(connector.end_effector_pose()))
    template = task.template
    assert held_payload(connector, task, poses, template.via_index("grasp")) is None  # not yet closed on it
    payload = held_payload(connector, task, poses, template.via_index("post_grasp"))
    instance = model.handles.objects["mug"]
    assert payload.mass_kg == pytest.approx(model.plant.CalcTotalMass(model.plant_context, [instance]))
    assert payload.mass_kg > 0
    assert np.linalg.norm(payload.p_EC) < 0.1  # the mug's centre of mass lies in the hand
    X_grasp = poses[template.via_index("grasp")]
    com = model.plant.CalcCenterOfMassPositionInWorld(model.plant_context, [instance])
    assert payload.lift_off_z == pytest.approx(float((X_grasp @ payload.p_EC)[2])) == pytest.approx(com[2])  # where the mug stands


def _tasks(model):
    return tasks_for_scenario(model.handles.scenario, lambda object_id, frame: model.handles.frame_pose(model.plant_context, object_id, frame))


def test_a_lift_the_weight_pulls_out_of_the_tolerance_is_refused_on_the_controllers_path(mug_table):
    _, model, connector, _, q_full = mug_table
    task = _tasks(model)["mug"]
    result = check_feasibility(connector, task, q_full)
    assert result.feasible
    grasp, post = task.template.via_index("grasp"), task.template.via_index("post_grasp")
    poses = task.tsr.poses(result.b_entry)
    q_grasp = result.via_q[grasp]
    tolerances = task.tolerances
    connector.prepare_rollout()
    stiffness = connector._rollout.law.gains.translational_stiffness
    # a weight that sags the EE 1.5 transition tolerances below the lift's via point
    heavy = Payload(1.5 * tolerances.transition_position_m * stiffness / 9.81, np.zeros(3))
    light, _ = connector.verify_on_controller_path(poses[grasp], poses[post], q_grasp, allowed=frozenset(), settle_s=4.0, tolerances=tolerances)
    reason, _ = connector.verify_on_controller_path(
        poses[grasp], poses[post], q_grasp, allowed=frozenset(), settle_s=4.0, tolerances=tolerances, payload=heavy
    )
    assert light is None
    assert reason is not None and reason.kind == "unreachable" and "kg held in the hand" in reason.detail
