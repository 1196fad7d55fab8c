"""GravityForces: one computation of gravity's generalized forces per configuration, shared by the
arm's impedance law and the hand's finger PD with the same results as each computing its own."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform

from sct_drake.control.gravity import GravityForces
from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import load_scenario
from sct_drake.systems.hand import HandController
from sct_drake.systems.impedance import CartesianImpedanceController

CONTROL = make_control_plant(load_scenario("mug_table"))
PLANT = CONTROL.plant


def _configuration(offsets) -> np.ndarray:
    q = PLANT.GetDefaultPositions()
    q[: len(offsets)] += offsets
    return q


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=8))
def test_the_forces_are_the_plants_at_every_configuration_and_kept_for_the_same_one(offsets):
    gravity = GravityForces(PLANT)
    q = _configuration(np.array(offsets))
    reference = PLANT.CreateDefaultContext()
    PLANT.SetPositions(reference, q)
    forces = gravity.at(PLANT.CreateDefaultContext(), q)
    np.testing.assert_array_equal(forces, PLANT.CalcGravityGeneralizedForces(reference))
    assert gravity.at(PLANT.CreateDefaultContext(), q.copy()) is forces  # the same positions: not computed again
    assert not forces.flags.writeable  # a shared result cannot be changed by one of its users
    moved = q.copy()
    moved[1] += 1e-3
    PLANT.SetPositions(reference, moved)
    np.testing.assert_array_equal(gravity.at(PLANT.CreateDefaultContext(), moved), PLANT.CalcGravityGeneralizedForces(reference))


def test_the_arm_and_the_hand_sharing_it_compute_what_each_computes_alone():
    shared = GravityForces(PLANT)
    arm, hand = CartesianImpedanceController(CONTROL, gravity=shared), HandController(CONTROL, gravity=shared)
    arm_alone, hand_alone = CartesianImpedanceController(CONTROL), HandController(CONTROL)
    q = _configuration(np.array([0.2, -0.3, 0.1, 0.4]))
    q[CONTROL.hand_position_indices] += 0.3
    x = np.concatenate([q, np.linspace(-0.2, 0.2, PLANT.num_velocities())])
    X_desired, q_posture = RigidTransform([0.4, 0.1, 0.9]), q[CONTROL.arm_position_indices] + 0.1
    for command in (1.0, 0.0):  # the arm first (it computes), the hand second (it reuses), then the other way round
        np.testing.assert_array_equal(arm.compute(x, X_desired, q_posture), arm_alone.compute(x, X_desired, q_posture))
        np.testing.assert_array_equal(hand.compute_torques(x, command), hand_alone.compute_torques(x, command))
        x = x.copy()
        x[0] += 0.01
        np.testing.assert_array_equal(hand.compute_torques(x, command), hand_alone.compute_torques(x, command))
        np.testing.assert_array_equal(arm.compute(x, X_desired, q_posture), arm_alone.compute(x, X_desired, q_posture))
