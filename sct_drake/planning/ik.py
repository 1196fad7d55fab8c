"""Global inverse kinematics ("conventional IK" of sec. VI-A/VI-C) for start configurations.

Used to place the arm at a sampled activation pose (experiments) and to author the start
configurations of the scenarios. It is a nonlinear program (Drake's ``InverseKinematics`` solved
with SNOPT/IPOPT), not the local damped-least-squares IK of the connect step.
"""

from __future__ import annotations

import dataclasses
import math
import weakref

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.tree import JointIndex
from pydrake.solvers import Solve

from sct_drake.planning.arm_reach import joint_box
from sct_drake.planning.model import PlanningModel
from sct_drake.planning.reachability_map import cached_map, planner_map, shell_only
from sct_drake.scene.scenario import Scenario, ScenarioError, replace
from sct_drake.scene.settings import PLANNER_CLEARANCE_M

POSITION_TOLERANCE_M = 1e-4
ORIENTATION_TOLERANCE_RAD = 1e-3
MINIMUM_CLEARANCE_M = PLANNER_CLEARANCE_M
#: Each planning model's reach map (``reachability.planner_map``: its robot's shell), made on first use.
_REACH_MAPS = weakref.WeakKeyDictionary()


def solve_ik(
    model: PlanningModel,
    X_WE: RigidTransform,
    q_seed: np.ndarray,
    *,
    collision_free: bool = True,
    orientation_tolerance: float = ORIENTATION_TOLERANCE_RAD,
    fixed: dict[int, float] | None = None,
    initial_guess: np.ndarray | None = None,
) -> np.ndarray | None:
    """Arm joint positions that put the end-effector at ``X_WE``, or None.

    Only the arm joints move; the rest of the plant (hand, objects) stays as in the planning
    context. With ``collision_free`` the solution keeps ``MINIMUM_CLEARANCE_M`` between every
    pair the planning model checks. ``q_seed`` (arm joints) is the initial guess and the
    joint-centering target of the cost. ``fixed``: arm joints (index in the scenario's
    ``arm_joints``) held at given values. ``initial_guess`` (arm joints): where the solver
    starts, if not at ``q_seed`` (a restart from elsewhere keeps the cost's target).
    """
    handles = model.handles
    if model not in _REACH_MAPS:
        _REACH_MAPS[model] = planner_map(handles)
    # No configuration puts the TCP within the position box's half-diagonal of a position beyond
    # the reach shell's proved bound: the program has no solution, and the solver would take
    # longest to say so (some 0.1 s against 0.01 s for a solution on the Drawer-V draws).
    if _REACH_MAPS[model].beyond_reach(X_WE.translation(), math.sqrt(3.0) * POSITION_TOLERANCE_M) is not None:
        return None
    plant = model.plant
    q_full = plant.GetPositions(model.plant_context).copy()
    ik = InverseKinematics(plant, model.plant_context, with_joint_limits=True)
    q = ik.q()
    arm = handles.arm_position_indices
    frozen = np.setdiff1d(np.arange(plant.num_positions()), arm)
    prog = ik.get_mutable_prog()
    prog.AddBoundingBoxConstraint(q_full[frozen], q_full[frozen], q[frozen])
    for index, value in (fixed or {}).items():
        prog.AddBoundingBoxConstraint(value, value, q[arm[index]])
    ik.AddPositionConstraint(
        handles.end_effector_frame,
        [0, 0, 0],
        plant.world_frame(),
        X_WE.translation() - POSITION_TOLERANCE_M,
        X_WE.translation() + POSITION_TOLERANCE_M,
    )
    ik.AddOrientationConstraint(plant.world_frame(), X_WE.rotation(), handles.end_effector_frame, RotationMatrix(), orientation_tolerance)
    if collision_free:
        ik.AddMinimumDistanceLowerBoundConstraint(MINIMUM_CLEARANCE_M)
    prog.AddQuadraticErrorCost(np.eye(len(arm)) * 0.01, np.asarray(q_seed), q[arm])
    guess = q_full.copy()
    guess[arm] = q_seed if initial_guess is None else initial_guess
    for index, value in (fixed or {}).items():
        guess[arm[index]] = value
    result = Solve(prog, guess)
    if not result.is_success():
        return None
    return result.GetSolution(q)[arm]


_RESOLVED: dict[str, Scenario] = {}
#: Random restarts of the IK of a start_pose after the one from the joints' centres.
START_POSE_RESTARTS = 8


def resolve_start_pose(scenario: Scenario) -> Scenario:
    """The scenario with ``robot.start_pose`` turned into a ``start_configuration`` (collision-free
    IK from the joints' centres, then from seeded random configurations, last from the
    configuration the robot's cached reachability map holds for the pose, ``planning.reachability``;
    deterministic), or the scenario itself when it names a configuration. Raises ScenarioError when no configuration reaches the pose. Remembered per
    scenario (the diagram and the planner resolve the same one)."""
    robot = scenario.robot
    if robot.start_pose is None or robot.start_configuration:
        return scenario
    key = repr(scenario)
    if key not in _RESOLVED:
        model = PlanningModel(scenario)
        _filter_fixed_near_pairs(model)
        X_WE = robot.start_pose.to_rigid_transform()
        centres = model.handles.arm_positions(model.plant_context)
        lower, upper = joint_box(model.handles)
        # From the joints' centres: the pose alone first, its solution then seeds the collision-free
        # solve; then restarts from seeded random configurations (deterministic).
        rng = np.random.default_rng(0)
        seeds = [centres] + [rng.uniform(lower, upper) for _ in range(START_POSE_RESTARTS)]
        q = reached = None
        for seed in seeds + [None]:
            if seed is None:  # last: the configuration the robot's reachability map holds for this pose, if it is built
                reach_map = cached_map(model.handles)
                seed = reach_map.seed(X_WE) if reach_map is not None else None
                if seed is None:
                    break
            reaching = solve_ik(model, X_WE, seed, collision_free=False)
            if reached is None:
                reached = reaching  # the first configuration that reaches the pose, for the error
            q = solve_ik(model, X_WE, seed if reaching is None else reaching, collision_free=True)
            if q is not None:
                break
        if q is None:
            beyond = shell_only(model.handles).beyond_reach(X_WE.translation(), 0.0)
            raise ScenarioError(
                f"{scenario.source}: field 'robot.start_pose': no collision-free configuration of the arm puts the "
                f"tool centre point at xyz {list(robot.start_pose.xyz)}, rpy_deg {list(robot.start_pose.rpy_deg)}"
                + ("" if beyond is None else f" (it lies {beyond:.2f} m beyond the arm's reach)")
                + _collision_at(model, reached)
            )
        _RESOLVED[key] = replace(scenario, robot=dataclasses.replace(robot, start_configuration=[float(v) for v in q], start_pose=None))
    return _RESOLVED[key]


def _collision_at(model: PlanningModel, q_arm: np.ndarray | None) -> str:
    """Why a configuration that reaches the pose is not collision-free: its deepest contact (the
    robot with itself: the way to filter a pair that overlaps by design); empty without one."""
    if q_arm is None:
        return ""
    q = model.plant.GetPositions(model.plant_context).copy()
    q_reached = q.copy()
    q_reached[model.handles.arm_position_indices] = q_arm
    model.set_positions(q_reached)
    contacts = model.robot_contacts()
    model.set_positions(q)
    if not contacts:
        return ""
    deepest = max(contacts, key=lambda c: c.depth)
    label = model.handles.body_label
    return (
        f"; where the arm reaches it, {label(deepest.body_a)} penetrates {label(deepest.body_b)} by "
        f"{deepest.depth * 1000:.1f} mm{model.self_collision_hint(deepest)}"
    )


def _arm_joints_above(model: PlanningModel) -> dict:
    """``{body index: the arm joints between it and the world}`` for the robot's bodies."""
    plant, handles = model.plant, model.handles
    arm = {joint.index() for joint in handles.arm_joints}
    inboard = {}  # body index: the joint that attaches it to its parent
    for index in range(plant.num_joints()):
        joint = plant.get_joint(JointIndex(index))
        inboard[joint.child_body().index()] = joint
    joints_above = {}
    for index in plant.GetBodyIndices(handles.robot):
        found, body = set(), index
        while body in inboard:
            joint = inboard[body]
            if joint.index() in arm:
                found.add(joint.index())
            body = joint.parent_body().index()
        joints_above[index] = frozenset(found)
    return joints_above


def _filter_fixed_near_pairs(model: PlanningModel) -> list:
    """Filters, in this private model only, the robot pairs closer than MINIMUM_CLEARANCE_M that no
    arm joint moves apart (a vendor hand's knuckles and finger pads, millimetres apart by design):
    the collision-free IK, which keeps that clearance between every pair, could never be solved.
    Pairs that penetrate stay (the start check names them). Returns the filtered pairs."""
    from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

    above = _arm_joints_above(model)
    pairs = []
    for pair in model.query_object().ComputeSignedDistancePairwiseClosestPoints(MINIMUM_CLEARANCE_M):
        a, b = model._body_of_geometry[pair.id_A], model._body_of_geometry[pair.id_B]
        if 0.0 <= pair.distance < MINIMUM_CLEARANCE_M and a in above and b in above and above[a] == above[b]:
            pairs.append((pair.id_A, pair.id_B))
    if pairs:
        declaration = CollisionFilterDeclaration()
        for id_a, id_b in pairs:
            declaration.ExcludeBetween(GeometrySet(id_a), GeometrySet(id_b))
        model.scene_graph.collision_filter_manager(model.scene_graph_context).Apply(declaration)
    return pairs
