"""The grasp self-test of ``sct-drake setup --check``: the robot of a scenario on its mount at its
start, nothing else near, the task's object placed in its open hand where the task template
grasps it, the hand closed, the object let go and shaken; whether the hand holds it, and a
readiness table.

The object floats (a force carries its weight) while the hand closes, then hangs on the grasp
alone for a second and is shaken (half its weight, sideways and up and down, at 2 Hz) for another.
A wrongly oriented tool centre point shows here: the object is not between the fingers.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, MatrixGain

from sct_drake.apps.outcome import grasp_closure, grasp_is_real, hand_normal_force
from sct_drake.geometry.poses import Pose
from sct_drake.planning.ik import resolve_start_pose
from sct_drake.scene.plant import add_scene, make_control_plant
from sct_drake.scene.scenario import SceneObject, replace
from sct_drake.scene.tasks import template_for_class
from sct_drake.station.diagram import add_start_posture_hold
from sct_drake.systems.actuation import RobotActuation
from sct_drake.systems.hand import HandController

#: The object of each graspable task class the self-test tries.
PROBES = {"mug": "package://sct_drake_models/objects/mug.sdf", "container": "package://sct_drake_models/objects/container.sdf"}
#: The phases (s): the hand closes with the object carried, then it hangs on the grasp, then it is shaken.
CLOSE_S, HANG_S, SHAKE_S = 1.5, 1.0, 1.0
SHAKE_HZ, SHAKE_SHARE = 2.0, 0.5
#: The grasp holds when the object moved less than this in the hand's frame (m).
MAX_SLIP_M = 0.01


class _Carrier(LeafSystem):
    """The force on the object: its weight carried while the hand closes, nothing while it hangs,
    then a shake of ``SHAKE_SHARE`` of its weight."""

    def __init__(self, body_index, weight: float, p_BoBcm_B: np.ndarray):
        super().__init__()
        self._body, self._weight, self._com = body_index, weight, np.asarray(p_BoBcm_B, dtype=float)
        self.DeclareAbstractOutputPort("forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self._calc)

    def _calc(self, context, output) -> None:
        t = context.get_time()
        force = np.zeros(3)
        if t < CLOSE_S:
            force[2] = self._weight
        elif t >= CLOSE_S + HANG_S:
            phase = math.sin(2 * math.pi * SHAKE_HZ * (t - CLOSE_S - HANG_S))
            force[:] = SHAKE_SHARE * self._weight * phase * np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0)
        applied = ExternallyAppliedSpatialForce()
        applied.body_index = self._body
        applied.p_BoBq_B = self._com  # at the centre of mass: carried, not turned
        applied.F_Bq_W = SpatialForce(np.zeros(3), force)
        output.set_value([applied])


def _probe_scenario(scenario, object_class: str):
    """The robot on its mount at the scenario's start configuration, the scene's objects, obstacles
    and walls removed, and the probe object placed where the template grasps it; None when the
    class has no grasp."""
    template = template_for_class(object_class)
    if template is None or template.success.get("kind") != "lift":
        return None, None
    grasp = template.via_index("grasp")
    # The robot where the scenario mounts it, at its start (solved in the scene), nothing else near.
    bare = replace(resolve_start_pose(scenario), virtual_walls=False, objects=[], obstacles=[])
    control = make_control_plant(bare)
    X_W_tcp = control.end_effector_frame.CalcPoseInWorld(control.plant.CreateDefaultContext())
    bounds = template.bounds
    b = np.array([(lo + hi) / 2 if abs(hi - lo) < 2 * math.pi else 0.0 for lo, hi in bounds])
    X_task_ee = template.tsr(RigidTransform()).poses(b)[grasp]
    bare, X_W_tcp = _upright(bare, X_W_tcp, X_task_ee)
    probe = SceneObject(id="probe", object_class=object_class, model=PROBES[object_class], pose=Pose(), fixed=False)
    placed = replace(bare, objects=[probe])
    # The task frame in the model frame: the object built at the origin.
    from pydrake.multibody.plant import MultibodyPlant

    from sct_drake.scene.plant import populate_plant

    handles = populate_plant(MultibodyPlant(time_step=0.0), placed)
    X_model_task = handles.frame_pose(handles.plant.CreateDefaultContext(), "probe", template.object_frame)
    X_W_model = X_W_tcp @ X_task_ee.inverse() @ X_model_task.inverse()
    rpy = RollPitchYaw(X_W_model.rotation()).vector()
    pose = Pose(xyz=[float(v) for v in X_W_model.translation()], rpy_deg=[float(math.degrees(v)) for v in rpy])
    return replace(placed, objects=[dataclasses.replace(probe, pose=pose)]), template


def _upright(bare, X_W_tcp: RigidTransform, X_task_ee: RigidTransform):
    """``(scenario, TCP pose)`` with the arm turned (IK from its start, the TCP kept where it is)
    so that the object stands in the hand as it stands in its task (upright, the grasp's
    approach turned toward where the hand points at the start): the object's weight then loads
    the grasp as it will in the task. Where no IK reaches that pose, the start itself."""
    from sct_drake.planning.ik import solve_ik
    from sct_drake.planning.model import PlanningModel

    approach = X_W_tcp.rotation().col(2)
    ahead = X_task_ee.rotation().col(2)  # the approach in the task frame
    heading = np.array([approach[0], approach[1], 0.0])
    if np.linalg.norm(heading) < 0.3 or np.linalg.norm(ahead[:2]) < 0.3:
        return bare, X_W_tcp  # a hand that points up or down, or a grasp from above: as it is
    yaw = math.atan2(heading[1], heading[0]) - math.atan2(ahead[1], ahead[0])
    R_W_task = RollPitchYaw(0.0, 0.0, yaw).ToRotationMatrix()
    X_W_goal = RigidTransform(R_W_task @ X_task_ee.rotation(), X_W_tcp.translation())
    model = PlanningModel(bare)
    q_start = model.handles.arm_positions(model.plant_context)
    q = solve_ik(model, X_W_goal, q_start, collision_free=True)
    if q is None:
        return bare, X_W_tcp
    turned = replace(bare, robot=dataclasses.replace(bare.robot, start_pose=None, start_configuration=[float(v) for v in q]))
    control = make_control_plant(turned)
    return turned, control.end_effector_frame.CalcPoseInWorld(control.plant.CreateDefaultContext())


def _aperture(probe):
    """The ``hand_aperture`` reason of the probe's task (the object wider than the open hand), or None."""
    from sct_drake.planning.grasp import aperture_reason
    from sct_drake.planning.model import PlanningModel

    model = PlanningModel(probe)
    task = model.tasks()["probe"]
    return aperture_reason(model, task, task.tsr.poses(task.tsr.closest(model.handles.end_effector_frame.CalcPoseInWorld(model.plant_context))))


#: Deeper than this (m), the object placed at the TCP overlaps the open hand: the TCP is too near it.
OVERLAP_M = 0.001


def _overlap(handles, plant_context, body) -> dict | None:
    """``{link, depth_mm}`` of the deepest robot link the object placed at the TCP lies inside at
    the start (the hand open), or None."""
    plant = handles.plant
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    inspector = query.inspector()
    robot = set(plant.GetBodyIndices(handles.robot))
    deepest = None
    for pair in query.ComputePointPairPenetration():
        a, b = (plant.GetBodyFromFrameId(inspector.GetFrameId(g)) for g in (pair.id_A, pair.id_B))
        other = b if a.index() == body.index() else a if b.index() == body.index() else None
        if other is not None and other.index() in robot and pair.depth > OVERLAP_M and (deepest is None or pair.depth > deepest[1]):
            deepest = (other.name(), pair.depth)
    return None if deepest is None else {"link": deepest[0], "depth_mm": round(deepest[1] * 1000, 1)}


def _overlap_text(overlap: dict | None) -> str:
    return (
        ""
        if overlap is None
        else f"; placed at the TCP, the object lies {overlap['depth_mm']:.1f} mm inside {overlap['link']}: the TCP is too near the hand for it"
    )


def grasp_self_test(scenario, object_class: str) -> dict | None:
    """``{class, held, closure, normal_force_N, object_weight_N, slip_m, dropped}`` of the self-test
    with ``object_class`` in the hand of ``scenario``'s robot, or None when the class has no grasp."""
    probe, template = _probe_scenario(scenario, object_class)
    if probe is None:
        return None
    too_wide = _aperture(probe)
    if too_wide is not None:  # no grasp to test: the planner refuses such tasks before activation
        return {"class": object_class, "held": False, "fits": False, "reason": too_wide.detail}
    builder = DiagramBuilder()
    handles, _ = add_scene(builder, probe)
    plant = handles.plant
    control = make_control_plant(probe)
    posture = add_start_posture_hold(builder, handles, control)
    hand = builder.AddNamedSystem("hand", HandController(control))
    builder.Connect(builder.AddNamedSystem("close", ConstantVectorSource([1.0])).get_output_port(), hand.GetInputPort("hand_command"))
    builder.Connect(plant.get_state_output_port(handles.robot), hand.GetInputPort("robot_state"))
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(handles.robot)]
    arm_of = {j.index(): k for k, j in enumerate(handles.arm_joints)}
    select = np.zeros((len(handles.arm_joints), len(actuators)))
    for column, actuator in enumerate(actuators):
        if actuator.joint().index() in arm_of:
            select[arm_of[actuator.joint().index()], column] = 1.0
    arm = builder.AddNamedSystem("arm_torques", MatrixGain(select))
    builder.Connect(posture.GetOutputPort("actuation"), arm.get_input_port())
    actuation = builder.AddNamedSystem("actuation", RobotActuation(handles))
    builder.Connect(arm.get_output_port(), actuation.GetInputPort("arm_torques"))
    builder.Connect(hand.GetOutputPort("finger_torques"), actuation.GetInputPort("finger_torques"))
    builder.Connect(actuation.GetOutputPort("actuation"), plant.get_actuation_input_port(handles.robot))
    instance = handles.objects["probe"]
    body = plant.get_body(plant.GetBodyIndices(instance)[0])
    context = plant.CreateDefaultContext()
    weight = float(plant.CalcTotalMass(context, [instance]) * np.linalg.norm(plant.gravity_field().gravity_vector()))
    carrier = builder.AddNamedSystem("carrier", _Carrier(body.index(), weight, body.CalcCenterOfMassInBodyFrame(context)))
    builder.Connect(carrier.get_output_port(), plant.get_applied_spatial_force_input_port())
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(root)

    def in_hand() -> np.ndarray:
        return (handles.end_effector_frame.CalcPoseInWorld(plant_context).inverse() @ body.EvalPoseInWorld(plant_context)).translation()

    overlap = _overlap(handles, plant_context, body)
    try:
        simulator.AdvanceTo(CLOSE_S)
    except RuntimeError as error:  # SceneGraph's non-finite pose: the hand or the object was thrown
        if "non-finite" not in str(error):
            raise
        raise RuntimeError(f"the simulation diverged (a non-finite pose within {CLOSE_S:.1f} s of closing){_overlap_text(overlap)}") from None
    closed_at = in_hand()
    forces = []
    t = CLOSE_S
    while t < CLOSE_S + HANG_S + SHAKE_S - 1e-9:
        t += 0.05
        simulator.AdvanceTo(t)
        forces.append(hand_normal_force(handles, diagram.GetOutputPort("contact_results").Eval(root), "probe"))
    slip = float(np.linalg.norm(in_hand() - closed_at))
    closure = grasp_closure(handles, plant_context)
    force = float(np.mean(forces)) if forces else 0.0
    real = grasp_is_real(closure, force, weight)
    return {
        "class": object_class,
        "held": bool(real and slip < MAX_SLIP_M),
        "fits": True,
        "closure": closure,
        "normal_force_N": round(force, 2),
        "object_weight_N": round(weight, 3),
        "slip_m": round(slip, 4),
        "dropped": slip > 0.05,
        "overlap": overlap,
    }


def holds_itself(scenario) -> tuple[str, bool, str]:
    """The ``statics`` row: whether each arm joint's effort limit holds the arm's own weight at
    its start (a counterbalanced arm, the PR2's, has springs its model lacks: at the limits its
    URDF gives, it sags under its own weight, and no grasp or task can be held)."""
    control = make_control_plant(resolve_start_pose(scenario))
    plant = control.plant
    gravity = -plant.CalcGravityGeneralizedForces(plant.CreateDefaultContext())
    short = []
    for joint, limit in zip(control.arm_joints, control.arm_effort_limits()):
        need = abs(float(gravity[joint.velocity_start()]))
        if need > limit:
            unit = "N" if joint.type_name() == "prismatic" else "Nm"
            short.append(f"{need:.1f} {unit} at {joint.name()} (limit {limit:g} {unit})")
    if not short:
        return ("statics", True, "the effort limits hold the arm's weight at its start")
    return (
        "statics",
        False,
        f"the arm's own weight at its start needs {', '.join(short)}: it sags under its weight. A counterbalanced arm's springs "
        "are not in its model: model them, or give the joints the limits the arm holds with",
    )


def readiness(scenario) -> list[tuple[str, bool, str]]:
    """The readiness table: ``(check, ok, what it found)`` for the model, kinematics, the hand,
    the start and each graspable task class's self-test."""
    from sct_drake.planning.model import PlanningModel

    robot = scenario.robot
    rows = [("loads", True, f"{len(robot.arm_joints)} arm joints, {len(robot.hand_joints)} hand joints")]
    rows.append(
        ("kinematics", len(robot.arm_joints) >= 6, f"{len(robot.arm_joints)} arm joints" + ("" if len(robot.arm_joints) >= 6 else ": fewer than 6"))
    )
    rows.append(("hand", bool(robot.hand_joints), "a hand" if robot.hand_joints else "no hand joints: grasping tasks are refused"))
    try:
        PlanningModel(resolve_start_pose(scenario)).check_start()
        rows.append(("start", True, "solved and free of collisions (the collision filters included)"))
    except Exception as error:  # the user's scenario: the message says what
        rows.append(("start", False, " ".join(str(error).split())))
    else:
        rows.append(holds_itself(scenario))
    if robot.hand_joints:
        for object_class in PROBES:
            try:
                result = grasp_self_test(scenario, object_class)
            except Exception as error:  # the scenario's robot cannot be set up for it: say why
                rows.append((f"grasp: {object_class}", False, " ".join(str(error).split())))
                continue
            if result is not None and not result["fits"]:
                rows.append(
                    (
                        f"grasp: {object_class}",
                        False,
                        f"does not fit: {result['reason'].replace('the probe ', f'the {object_class} ')}: {object_class} tasks are refused (hand_aperture)",
                    )
                )
            elif result is not None:
                closure = ", ".join(f"{c:.0%}" for c in result["closure"] if c is not None)
                rows.append(
                    (
                        f"grasp: {object_class}",
                        result["held"],
                        f"closure {closure}; {result['normal_force_N']:.1f} N on {result['object_weight_N']:.2f} N; slip {result['slip_m'] * 1000:.1f} mm"
                        + _overlap_text(result["overlap"]),
                    )
                )
    return rows
