"""The scenario's ``mismatch`` block (``sct_drake.scene.mismatch``) made into the simulated world.

:func:`add_world_mismatch` draws the trial's parameters and puts them into the world only:
contact friction into its SceneGraph's proximity properties (before the diagram is built), the
delayed, noisy, frictional actuators (:class:`~sct_drake.systems.mismatch.MismatchedActuation`)
between the controller's torques and the plant, encoder noise
(:class:`~sct_drake.systems.mismatch.EncoderNoise`) between the plant and the controllers; the
link inertias and joint damping are the world plant's *context* parameters
(:meth:`WorldMismatch.apply`, called when the run's context is initialised). The controller's
dynamics model, the planner's model and its context are not touched (the objects' pose errors
are the world scenario's, ``scene.mismatch.world_scenario``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import ProximityProperties, Role, RoleAssign
from pydrake.multibody.plant import CoulombFriction
from pydrake.multibody.tree import RotationalInertia, SpatialInertia

from sct_drake.scene.mismatch import object_errors, parameters, stream
from sct_drake.scene.plant import SceneHandles
from sct_drake.systems.mismatch import EncoderNoise, MismatchedActuation, stiction_speeds


@dataclass
class WorldMismatch:
    """What :func:`add_world_mismatch` drew and built: ``drawn`` (the values, for the trial's
    record), the inertias and damping to set in the world's context, and the ports the caller
    wires in place of the nominal ones (``robot_state`` the controllers measure, ``arm_torques`` the
    actuation applies)."""

    drawn: dict
    inertias: list = field(default_factory=list)  # [(body, SpatialInertia about its origin)]
    damping: list = field(default_factory=list)  # [(joint, damping vector)]
    robot_state: object = None
    arm_torques: object = None

    def apply(self, plant, plant_context) -> None:
        """Sets the drawn link inertias and joint damping in the world plant's context."""
        for body, inertia in self.inertias:
            body.SetSpatialInertiaInBodyFrame(plant_context, inertia)
        for joint, damping in self.damping:
            joint.SetDampingVector(plant_context, damping)


def mismatched_links(handles: SceneHandles) -> list:
    """The bodies whose inertia the mismatch draws: the arm's links and the hand's base (the
    fingers keep theirs: their digital PD is tuned to their inertia)."""
    bodies = [joint.child_body() for joint in handles.arm_joints]
    if handles.hand_joints and handles.hand_joints[0].parent_body() not in bodies:
        bodies.append(handles.hand_joints[0].parent_body())
    return [body for body in bodies if body.default_mass() > 0.0]


def _scaled_inertia(M: SpatialInertia, scale: float, shift: np.ndarray) -> SpatialInertia:
    """``M`` (about the body origin) with mass and central inertia scaled and the CoM moved."""
    mass, p_com = M.get_mass(), M.get_com()
    central = M.Shift(p_com).CalcRotationalInertia().CopyToFullMatrix3() * scale
    central_inertia = RotationalInertia(central[0, 0], central[1, 1], central[2, 2], central[0, 1], central[0, 2], central[1, 2])
    return SpatialInertia.MakeFromCentralInertia(mass * scale, p_com + shift, central_inertia)


def _scale_contact_friction(scene_graph, plant, scale_stream, half_range: float) -> tuple[float, float]:
    """Scales every proximity geometry's friction coefficients of the world's SceneGraph by a
    factor drawn in ``[1 - h, 1 + h]``; returns the smallest and largest factor."""
    inspector = scene_graph.model_inspector()
    factors = []
    for geometry in sorted(inspector.GetAllGeometryIds(Role.kProximity), key=lambda g: g.get_value()):
        factor = 1.0 + half_range * scale_stream.uniform(-1.0, 1.0)
        properties = ProximityProperties(inspector.GetProximityProperties(geometry))
        if not properties.HasProperty("material", "coulomb_friction"):
            continue
        friction = properties.GetProperty("material", "coulomb_friction")
        scaled = CoulombFriction(friction.static_friction() * factor, friction.dynamic_friction() * factor)
        properties.UpdateProperty("material", "coulomb_friction", scaled)
        scene_graph.AssignRole(plant.get_source_id(), geometry, properties, RoleAssign.kReplace)
        factors.append(factor)
    return (min(factors), max(factors)) if factors else (1.0, 1.0)


def add_world_mismatch(builder, scenario, handles: SceneHandles, scene_graph, *, period: float, arm_torques, robot_state) -> WorldMismatch:
    """The mismatch of ``scenario`` in the world of ``handles`` (``builder``'s, not yet built):
    ``arm_torques`` is the controller's torque port, ``robot_state`` the plant's robot state port;
    the returned :class:`WorldMismatch` holds the ports to use instead."""
    mismatch = scenario.mismatch
    values = parameters(mismatch)
    plant = handles.plant
    n = len(handles.arm_joints)
    links = mismatched_links(handles)
    scales = 1.0 + values["mass_scale"] * stream(mismatch, "mass_scale").uniform(-1.0, 1.0, len(links))
    shifts = values["com_shift_m"] * stream(mismatch, "com_shift_m").uniform(-1.0, 1.0, (len(links), 3))
    inertias = [(body, _scaled_inertia(body.default_spatial_inertia(), s, d)) for body, s, d in zip(links, scales, shifts)]
    viscous = values["viscous_friction_nms"] * stream(mismatch, "viscous_friction_nms").uniform(0.0, 1.0, n)
    damping = [(joint, joint.default_damping_vector() + extra) for joint, extra in zip(handles.arm_joints, viscous)]
    coulomb = values["coulomb_friction_nm"] * stream(mismatch, "coulomb_friction_nm").uniform(0.0, 1.0, n)
    friction_range = (1.0, 1.0)
    if values["contact_friction_scale"] > 0.0:
        friction_range = _scale_contact_friction(scene_graph, plant, stream(mismatch, "contact_friction_scale"), values["contact_friction_scale"])
    world = WorldMismatch(
        drawn={
            "level": mismatch.level,
            "seed": int(mismatch.seed),
            "mass_scale": np.round(scales, 4).tolist(),
            "com_shift_mm": np.round(shifts * 1000.0, 2).tolist(),
            "viscous_friction_nms": np.round(viscous, 4).tolist(),
            "coulomb_friction_nm": np.round(coulomb, 4).tolist(),
            "delay_periods": values["delay_periods"],
            "torque_noise_nm": values["torque_noise_nm"],
            "encoder_noise_rad": values["encoder_noise_rad"],
            "objects": {
                name: {"dxyz_mm": np.round(dxyz * 1000.0, 2).tolist(), "drpy_deg": np.round(drpy, 3).tolist()}
                for name, (dxyz, drpy) in object_errors(scenario).items()
            },
            "contact_friction_factor": [round(friction_range[0], 4), round(friction_range[1], 4)],
        },
        inertias=inertias,
        damping=damping,
        robot_state=robot_state,
        arm_torques=arm_torques,
    )
    if values["delay_periods"] or values["torque_noise_nm"] or values["coulomb_friction_nm"]:
        context = plant.CreateDefaultContext()
        inertia = np.diag(plant.CalcMassMatrix(context))[handles.arm_velocity_indices] * (1.0 - values["mass_scale"])
        actuators = builder.AddNamedSystem(
            "mismatched_actuation",
            MismatchedActuation(
                n,
                plant.num_multibody_states(),
                handles.arm_velocity_indices,
                period=period,
                delay_periods=values["delay_periods"],
                noise_std=values["torque_noise_nm"],
                coulomb=coulomb,
                stiction_speed=stiction_speeds(coulomb, inertia, plant.time_step()),
                seed=mismatch.seed,
            ),
        )
        builder.Connect(arm_torques, actuators.GetInputPort("arm_torques"))
        builder.Connect(plant.get_state_output_port(), actuators.GetInputPort("plant_state"))
        world.arm_torques = actuators.GetOutputPort("arm_torques")
    if values["encoder_noise_rad"]:
        # The arm joints' places in the robot instance's state: map the full plant's indices through it.
        nq = plant.num_positions()
        in_robot = plant.GetPositionsFromArray(handles.robot, np.arange(nq, dtype=float)).round().astype(int)
        where = [int(np.flatnonzero(in_robot == index)[0]) for index in handles.arm_position_indices]
        size = plant.num_positions(handles.robot) + plant.num_velocities(handles.robot)
        encoders = builder.AddNamedSystem(
            "encoder_noise", EncoderNoise(size, where, period=period, std=values["encoder_noise_rad"], seed=mismatch.seed)
        )
        builder.Connect(robot_state, encoders.GetInputPort("robot_state"))
        world.robot_state = encoders.GetOutputPort("robot_state")
    return world
