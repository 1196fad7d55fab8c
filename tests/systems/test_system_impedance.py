"""CartesianImpedanceController alone: the numbers from ``compute(x, X_desired, q_posture)`` on the
controller's robot-only plant, then the digital update that puts them on the output port."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator

from sct_drake.control.gains import impedance_gains_for
from sct_drake.scene.plant import make_control_plant
from sct_drake.scene.scenario import load_scenario
from sct_drake.scene.settings import ImpedanceGains
from sct_drake.systems.impedance import CartesianImpedanceController

# The defaults, which mug_table and drawer_v keep: derived from the EDAN-like arm (control.gains).
GAINS = impedance_gains_for(make_control_plant(load_scenario("mug_table")), ImpedanceGains())
PERIOD = GAINS.period
ROTATIONAL_STIFFNESS = GAINS.rotational_stiffness
TRANSLATIONAL_STIFFNESS = GAINS.translational_stiffness
MAX_DISCRETE_DAMPING = GAINS.max_discrete_damping


class Setup:
    def __init__(self):
        self.control = make_control_plant(load_scenario("mug_table"))
        self.controller = CartesianImpedanceController(self.control)
        self.plant = self.control.plant
        self.context = self.plant.CreateDefaultContext()
        self.arm_q = self.control.arm_position_indices
        self.arm_v = self.control.arm_velocity_indices

    def at(self, q: np.ndarray, v: np.ndarray | None = None):
        """Sets the test's plant context; returns (x, EE pose, J_arm, M_arm, gravity torques of the arm)."""
        v = np.zeros(self.plant.num_velocities()) if v is None else v
        self.plant.SetPositions(self.context, q)
        self.plant.SetVelocities(self.context, v)
        frame = self.control.end_effector_frame
        X = frame.CalcPoseInWorld(self.context)
        world = self.plant.world_frame()
        J = self.plant.CalcJacobianSpatialVelocity(self.context, JacobianWrtVariable.kV, frame, np.zeros(3), world, world)[:, self.arm_v]
        M = self.plant.CalcMassMatrix(self.context)[np.ix_(self.arm_v, self.arm_v)]
        gravity = -self.plant.CalcGravityGeneralizedForces(self.context)[self.arm_v]
        return np.concatenate([q, v]), X, J, M, gravity


@pytest.fixture(scope="module")
def setup():
    return Setup()


def test_at_the_desired_pose_at_rest_it_outputs_gravity_compensation(setup):
    q = setup.plant.GetDefaultPositions()
    x, X, _, _, gravity = setup.at(q)
    tau = setup.controller.compute(x, X, q[setup.arm_q])
    np.testing.assert_allclose(tau, gravity, atol=1e-9)
    assert np.linalg.norm(gravity) > 10.0  # the arm is not weightless


def test_a_position_error_along_x_adds_a_cartesian_spring_force_toward_the_target(setup):
    q = setup.plant.GetDefaultPositions()
    x, X, J, M, gravity = setup.at(q)
    offset = 0.01
    X_desired = RigidTransform(X.rotation(), X.translation() + [offset, 0.0, 0.0])
    tau = setup.controller.compute(x, X_desired, q[setup.arm_q])
    # At rest on the posture, the only term besides gravity is J^T K e, e = (0, 0, 0, offset, 0, 0).
    wrench = np.array([0.0, 0.0, 0.0, TRANSLATIONAL_STIFFNESS * offset, 0.0, 0.0])
    np.testing.assert_allclose(tau - gravity, J.T @ wrench, atol=1e-9)
    # The EE accelerates toward the target: J M^-1 (tau - g) has a positive x component, the
    # largest of the linear components.
    acceleration = J @ np.linalg.solve(M, tau - gravity)
    linear = acceleration[3:]
    assert linear[0] > 0.1
    assert linear[0] > np.max(np.abs(linear[1:]))


def test_a_rotation_error_adds_a_cartesian_spring_torque_about_the_error_axis(setup):
    q = setup.plant.GetDefaultPositions()
    x, X, J, M, gravity = setup.at(q)
    angle = 0.05
    X_desired = RigidTransform(RollPitchYaw(0.0, 0.0, angle).ToRotationMatrix() @ X.rotation(), X.translation())
    tau = setup.controller.compute(x, X_desired, q[setup.arm_q])
    wrench = np.array([0.0, 0.0, ROTATIONAL_STIFFNESS * angle, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(tau - gravity, J.T @ wrench, atol=1e-7)
    assert (J @ np.linalg.solve(M, tau - gravity))[2] > 0  # angular acceleration about +z


def test_a_posture_error_changes_the_torques_without_accelerating_the_ee(setup):
    q = setup.plant.GetDefaultPositions()
    x, X, J, M, gravity = setup.at(q)
    q_posture = q[setup.arm_q].copy()
    q_posture[[0, 2, 4]] += [0.2, -0.15, 0.1]
    tau = setup.controller.compute(x, X, q_posture)
    change = tau - gravity
    assert np.linalg.norm(change) > 0.1
    # Dynamically consistent null space: J M^-1 N^T(...) = 0 at rest.
    acceleration = J @ np.linalg.solve(M, change)
    assert np.linalg.norm(acceleration) < 1e-4
    # The posture torque it replaces (unprojected) would accelerate the EE.
    raw = 8.0 * (q_posture - q[setup.arm_q])
    assert np.linalg.norm(J @ np.linalg.solve(M, raw)) > 1e-2


def test_joint_velocity_is_damped(setup):
    q = setup.plant.GetDefaultPositions()
    v = np.zeros(setup.plant.num_velocities())
    v[setup.arm_v[3]] = 0.3
    x, X, _, _, gravity = setup.at(q, v)
    tau = setup.controller.compute(x, X, q[setup.arm_q])
    # Damping removes power: (tau - g) . v < 0.
    assert float((tau - gravity) @ v[setup.arm_v]) < -0.01


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(
    fractions=st.lists(st.floats(0.0, 1.0), min_size=11, max_size=11),
    speeds=st.lists(st.floats(-1.0, 1.0), min_size=11, max_size=11),
    rpy=st.tuples(*(st.floats(-3.1, 3.1) for _ in range(3))),
    position=st.tuples(*(st.floats(-1.5, 1.5) for _ in range(3))),
    posture=st.lists(st.floats(-2.0, 2.0), min_size=8, max_size=8),
)
def test_torques_stay_within_the_effort_limits_for_any_state_and_desired_pose(setup, fractions, speeds, rpy, position, posture):
    plant = setup.plant
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    q = lower + np.array(fractions) * (upper - lower)
    v = np.array(speeds) * plant.GetVelocityUpperLimits()
    X_desired = RigidTransform(RollPitchYaw(*rpy), list(position))
    tau = setup.controller.compute(np.concatenate([q, v]), X_desired, np.array(posture))
    limits = setup.controller.effort_limits
    assert np.all(np.isfinite(tau))
    assert np.all(np.abs(tau) <= limits + 1e-12)
    np.testing.assert_array_equal(limits, setup.control.arm_effort_limits())


def test_the_periodic_update_puts_the_computed_torques_on_the_output(setup):
    controller = setup.controller
    q = setup.plant.GetDefaultPositions()
    x, X, _, _, _ = setup.at(q)
    X_desired = RigidTransform(X.rotation(), X.translation() + [0.0, 0.02, -0.01])
    q_posture = q[setup.arm_q] + 0.1
    context = controller.CreateDefaultContext()
    controller.GetInputPort("robot_state").FixValue(context, x)
    controller.GetInputPort("desired_pose").FixValue(context, X_desired)
    controller.GetInputPort("nullspace_posture").FixValue(context, q_posture)
    output = controller.GetOutputPort("arm_torques")
    np.testing.assert_array_equal(output.Eval(context), np.zeros(8))  # digital: zero until the first update
    expected = controller.compute(x, X_desired, q_posture)
    simulator = Simulator(controller, context)
    simulator.AdvanceTo(0.5 * PERIOD)  # the update at t = 0
    np.testing.assert_allclose(output.Eval(context), expected, atol=1e-12)
    # Held between updates: a new input shows up only at the next period.
    controller.GetInputPort("desired_pose").FixValue(context, X)
    simulator.AdvanceTo(0.9 * PERIOD)
    np.testing.assert_allclose(output.Eval(context), expected, atol=1e-12)
    simulator.AdvanceTo(1.5 * PERIOD)
    np.testing.assert_allclose(output.Eval(context), controller.compute(x, X, q_posture), atol=1e-12)


def test_damping_is_scaled_where_its_digital_loop_would_flip_sign_every_period_and_left_alone_elsewhere():
    control = make_control_plant(load_scenario("drawer_v"))
    controller = CartesianImpedanceController(control)
    q = control.plant.GetDefaultPositions()
    # A Drawer-V trial's arm near the wrist singularity (joint 6 at 0.12 rad): unscaled, the held
    # damping makes PERIOD * lambda_max(M^-1 B) > 2, so the torques chattered and the trial stalled.
    q[control.arm_position_indices] = [-0.87, 1.09, 0.08, -0.02, 1.88, -0.79, 0.12, 1.62]
    assert controller.damping_rate(q) > 2.0
    nv = control.plant.num_velocities()
    v = np.zeros(nv)
    v[control.arm_velocity_indices] = np.random.default_rng(0).normal(0.0, 0.05, len(control.arm_velocity_indices))
    X = control.end_effector_frame.CalcPoseInWorld(_context_at(control, q))
    posture = q[control.arm_position_indices]
    rest = controller.compute(np.concatenate([q, np.zeros(nv)]), X, posture)
    moving = controller.compute(np.concatenate([q, v]), X, posture)
    # The velocity feedback actually applied, -B_s v, has PERIOD * lambda_max(M^-1 B_s) = MAX_DISCRETE_DAMPING.
    _, _, M, _, _, B, rate = controller.law._terms(controller._scratch, q, v)
    applied = rest - moving
    expected = (MAX_DISCRETE_DAMPING / rate) * (B @ v[control.arm_velocity_indices])
    np.testing.assert_allclose(applied, expected, atol=1e-6)
    # At an ordinary configuration (the scenario's start) the damping is the designed one.
    assert controller.damping_rate(control.plant.GetDefaultPositions()) < MAX_DISCRETE_DAMPING


def _context_at(control, q):
    context = control.plant.CreateDefaultContext()
    control.plant.SetPositions(context, q)
    return context


def _reference_torques(setup, x, X_desired, q_posture, gains):
    """The law as the module docstring writes it, with the eigenvalues of M^-1 B every period."""
    nq = setup.plant.num_positions()
    q, v = x[:nq], x[nq:]
    _, X, J, M, gravity = setup.at(q, v)
    K = np.array([gains.rotational_stiffness] * 3 + [gains.translational_stiffness] * 3)
    M_inv_Jt = np.linalg.solve(M, J.T)
    task_inertia = np.linalg.inv(J @ M_inv_Jt + 1e-6 * np.eye(6))
    D = 2.0 * gains.damping_ratio * np.sqrt(K * np.maximum(np.diag(task_inertia), 1e-6))
    N = np.eye(len(setup.arm_v)) - J.T @ (M_inv_Jt @ task_inertia).T
    B = J.T @ (D[:, None] * J) + gains.null_space_damping * N + gains.joint_damping * np.eye(len(setup.arm_v))
    rate = gains.period * float(np.max(np.linalg.eigvals(np.linalg.solve(M, B)).real))
    scale = gains.max_discrete_damping / rate if rate > gains.max_discrete_damping else 1.0
    R_error = X_desired.rotation().matrix() @ X.rotation().matrix().T
    angle = np.arccos(np.clip(0.5 * (np.trace(R_error) - 1.0), -1.0, 1.0))
    skew = 0.5 * np.array([R_error[2, 1] - R_error[1, 2], R_error[0, 2] - R_error[2, 0], R_error[1, 0] - R_error[0, 1]])
    rotation_error = skew * (angle / np.sin(angle)) if angle > 1e-9 else skew
    error = np.concatenate([rotation_error, X_desired.translation() - X.translation()])
    tau = gravity + J.T @ (K * error) + N @ (gains.null_space_stiffness * (q_posture - q[setup.arm_q])) - scale * (B @ v[setup.arm_v])
    limits = setup.controller.effort_limits
    return np.clip(tau, -limits, limits), rate


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(
    fractions=st.lists(st.floats(0.0, 1.0), min_size=11, max_size=11),
    speeds=st.lists(st.floats(-0.3, 0.3), min_size=11, max_size=11),
    offset=st.tuples(*(st.floats(-0.05, 0.05) for _ in range(3))),
    rpy=st.tuples(*(st.floats(-0.5, 0.5) for _ in range(3))),
)
def test_the_rate_bounds_are_above_the_damping_rate_and_the_torques_are_those_with_the_eigenvalues_every_period(
    setup, fractions, speeds, offset, rpy
):
    plant, law = setup.plant, setup.controller.law
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    q = lower + np.array(fractions) * (upper - lower)
    v = np.array(speeds) * plant.GetVelocityUpperLimits()
    x, X, _, _, _ = setup.at(q, v)
    X_desired = RigidTransform(RollPitchYaw(*rpy).ToRotationMatrix() @ X.rotation(), X.translation() + np.array(offset))
    q_posture = setup.control.scenario.robot.start_configuration
    expected, rate = _reference_torques(setup, x, X_desired, np.array(q_posture), law.gains)
    _, _, _, _, M_inv, _, S = law._dynamics(setup.controller._scratch, x)
    assert law.rate_bound(M_inv, S) >= rate * (1.0 - 1e-9)
    assert law.rate_bound(M_inv, S, 2) >= law.rate_bound(M_inv, S) * (1.0 - 1e-12)  # the cheap bound is the looser
    np.testing.assert_allclose(setup.controller.compute(x, X_desired, np.array(q_posture)), expected, rtol=1e-9, atol=1e-8)


def test_near_the_wrist_singularity_the_bound_is_above_the_limit_and_the_eigenvalues_decide():
    control = make_control_plant(load_scenario("drawer_v"))
    law = CartesianImpedanceController(control).law
    q = control.plant.GetDefaultPositions()
    q[control.arm_position_indices] = [-0.87, 1.09, 0.08, -0.02, 1.88, -0.79, 0.12, 1.62]
    x = np.concatenate([q, np.zeros(control.plant.num_velocities())])
    _, _, _, _, M_inv, _, S = law._dynamics(law.create_context(), x)
    assert law.rate_bound(M_inv, S) > MAX_DISCRETE_DAMPING
    # At the scenario's start the bound alone decides (no eigenvalues), and it is within 1.3x.
    x[: len(q)] = control.plant.GetDefaultPositions()
    _, _, _, _, M_inv, _, S = law._dynamics(law.create_context(), x)
    bound, rate = law.rate_bound(M_inv, S), law.damping_rate(law.create_context(), x[: len(q)])
    assert rate <= bound <= min(1.3 * rate, MAX_DISCRETE_DAMPING)


def test_the_torques_do_not_depend_on_whether_the_last_call_scaled_the_damping():
    control = make_control_plant(load_scenario("drawer_v"))
    plant, nv = control.plant, control.plant.num_velocities()
    singular, ordinary = plant.GetDefaultPositions(), plant.GetDefaultPositions()
    singular[control.arm_position_indices] = [-0.87, 1.09, 0.08, -0.02, 1.88, -0.79, 0.12, 1.62]  # rate > 2: scaled
    v = np.zeros(nv)
    v[control.arm_velocity_indices] = np.random.default_rng(1).normal(0.0, 0.05, len(control.arm_velocity_indices))
    X = control.end_effector_frame.CalcPoseInWorld(_context_at(control, ordinary))
    posture = ordinary[control.arm_position_indices]
    states = {"singular": np.concatenate([singular, v]), "ordinary": np.concatenate([ordinary, v])}
    for first, then in (("singular", "singular"), ("singular", "ordinary"), ("ordinary", "singular"), ("ordinary", "ordinary")):
        used, fresh = CartesianImpedanceController(control).law, CartesianImpedanceController(control).law
        used.torques(used.create_context(), states[first], X, posture)
        assert used._scaled_last == (first == "singular")
        expected = fresh.torques(fresh.create_context(), states[then], X, posture)
        np.testing.assert_array_equal(used.torques(used.create_context(), states[then], X, posture), expected)
        assert used._scaled_last == (then == "singular")


def test_the_rate_bound_takes_only_the_powers_it_is_defined_for():
    law = CartesianImpedanceController(make_control_plant(load_scenario("mug_table"))).law
    with pytest.raises(ValueError, match="power must be 2 or 8"):
        law.rate_bound(np.eye(8), np.eye(8), 4)
