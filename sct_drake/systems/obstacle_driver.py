"""The moving obstacles' driver LeafSystem: plays the scenario's obstacle waypoints back in
simulated time (``sct_drake.scene.obstacles``) through the plant's externally applied spatial forces,
a thin wrapper over ``sct_drake.control.obstacle.PoseDriveLaw``."""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import Context, LeafSystem

from sct_drake.control.obstacle import PoseDriveLaw
from sct_drake.scene.obstacles import DRIVE_DAMPING_RATIO, DRIVE_FREQUENCY_HZ, ObstacleTrajectory
from sct_drake.scene.plant import SceneHandles


class ObstacleDriver(LeafSystem):
    """Drives every obstacle of the scenario onto its trajectory.

    ``body_poses`` and ``body_spatial_velocities``: the plant's outputs of those names (all
    bodies, by BodyIndex). ``spatial_forces``: one ExternallyAppliedSpatialForce per obstacle
    (at its centre of mass), for the plant's ``applied_spatial_force`` input. ``desired_poses``:
    ``{obstacle id: RigidTransform}`` at the context's time. No state: the output depends on the
    time and the inputs only.

    .. pydrake_system::

        name: ObstacleDriver
        input_ports:
        - body_poses
        - body_spatial_velocities
        output_ports:
        - spatial_forces
        - desired_poses
    """

    def __init__(self, handles: SceneHandles, *, frequency_hz: float = DRIVE_FREQUENCY_HZ, damping_ratio: float = DRIVE_DAMPING_RATIO):
        super().__init__()
        plant = handles.plant
        specs = {spec.id: spec for spec in handles.scenario.obstacles}
        context = plant.CreateDefaultContext()
        self._obstacles = []  # (id, body index, trajectory, law)
        for obstacle_id, instance in handles.obstacles.items():
            body = plant.get_body(plant.GetBodyIndices(instance)[0])
            inertia = body.CalcSpatialInertiaInBodyFrame(context)
            mass, p_cm = inertia.get_mass(), inertia.get_com()
            I_cm = inertia.Shift(p_cm).CalcRotationalInertia().CopyToFullMatrix3()
            law = PoseDriveLaw(mass, I_cm, p_cm, frequency_hz=frequency_hz, damping_ratio=damping_ratio)
            self._obstacles.append((obstacle_id, body.index(), ObstacleTrajectory(specs[obstacle_id]), law))
        self._poses = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._velocities = self.DeclareAbstractInputPort("body_spatial_velocities", AbstractValue.Make([SpatialVelocity()]))
        self.DeclareAbstractOutputPort("spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self._calc_forces)
        self.DeclareAbstractOutputPort("desired_poses", lambda: AbstractValue.Make({}), self._calc_desired)

    def trajectory(self, obstacle_id: str) -> ObstacleTrajectory:
        return next(trajectory for name, _, trajectory, _ in self._obstacles if name == obstacle_id)

    def _calc_forces(self, context: Context, output) -> None:
        t = context.get_time()
        poses, velocities = self._poses.Eval(context), self._velocities.Eval(context)
        forces = []
        for _, body, trajectory, law in self._obstacles:
            V = velocities[int(body)]
            torque, force = law.wrench(poses[int(body)], (V.rotational(), V.translational()), trajectory.pose(t), trajectory.velocity(t))
            applied = ExternallyAppliedSpatialForce()
            applied.body_index = body
            applied.p_BoBq_B = law.p_BoBcm_B
            applied.F_Bq_W = SpatialForce(tau=torque, f=force)
            forces.append(applied)
        output.set_value(forces)

    def _calc_desired(self, context: Context, output) -> None:
        output.set_value({name: trajectory.pose(context.get_time()) for name, _, trajectory, _ in self._obstacles})
