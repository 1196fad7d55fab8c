"""Moving obstacles of a scenario: bodies that move on their own, played back in simulated time.

A scenario's ``obstacles:`` list gives each an ``id``, a one-body ``model``, a ``pose`` at t = 0 and
``waypoints`` (``t``, ``xyz``, ``rpy_deg``); the pose is piecewise linear in time between them
(rotation by slerp) and holds the last one (:class:`ObstacleTrajectory`). The simulation drives each
as a free body (``sct_drake.systems.obstacle_driver``). The YAML form and how the drive works:
docs/design-notes.md.
"""

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from sct_drake.geometry.poses import Pose
from sct_drake.scene.paths import ScenarioError, check_angles_deg, package_dirs, resolve_model_path

#: The obstacles' PD: natural frequency (Hz) and damping ratio (the gains of ObstacleDriver).
DRIVE_FREQUENCY_HZ = 10.0
DRIVE_DAMPING_RATIO = 1.0
#: Positions within this distance of the world origin (m), as for the scenario's other poses.
MAX_POSITION_M = 100.0


@dataclass
class Waypoint(Pose):
    """One knot of an obstacle's trajectory: time ``t`` (s) and the pose there (``xyz`` m, ``rpy_deg`` deg)."""

    t: float = 0.0


#: An obstacle's pose at t = 0 (the name scenario files and callers use).
ObstaclePose = Pose


@dataclass
class ObstacleSpec:
    """A moving obstacle (docs/design-notes.md): ``id``, ``model`` (a one-body URDF/SDF), ``pose`` at
    t = 0 and ``waypoints`` played back in simulated time (may be empty: the obstacle stands)."""

    id: str = ""
    model: str = ""
    pose: Pose = field(default_factory=Pose)
    waypoints: list[Waypoint] = field(default_factory=list)


class ObstacleTrajectory:
    """The pose and spatial velocity of an obstacle at a time (piecewise linear, slerp)."""

    def __init__(self, spec: ObstacleSpec):
        self.times = np.array([0.0] + [float(w.t) for w in spec.waypoints])
        poses = [spec.pose.to_rigid_transform()] + [w.to_rigid_transform() for w in spec.waypoints]
        self.positions = np.array([X.translation() for X in poses])
        self.rotations = [X.rotation() for X in poses]

    def _segment(self, t: float) -> tuple[int, float]:
        """(knot index k, fraction s in [0, 1]) of the segment k -> k+1 holding t; k = last knot after it."""
        if t <= 0.0 or len(self.times) == 1:
            return 0, 0.0
        if t >= self.times[-1]:
            return len(self.times) - 1, 0.0
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        return k, (t - self.times[k]) / (self.times[k + 1] - self.times[k])

    def pose(self, t: float) -> RigidTransform:
        k, s = self._segment(t)
        if k == len(self.times) - 1 or s == 0.0:
            return RigidTransform(self.rotations[k], self.positions[k])
        R = self.rotations[k].ToQuaternion().slerp(s, self.rotations[k + 1].ToQuaternion())
        return RigidTransform(RotationMatrix(R), (1.0 - s) * self.positions[k] + s * self.positions[k + 1])

    def velocity(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(angular velocity w_W, linear velocity v_W) at ``t`` (zero before 0 and after the last knot)."""
        k, _ = self._segment(t)
        if k == len(self.times) - 1 or t < 0.0:
            return np.zeros(3), np.zeros(3)
        dt = self.times[k + 1] - self.times[k]
        R_delta = self.rotations[k + 1] @ self.rotations[k].inverse()
        angle_axis = R_delta.ToAngleAxis()
        w = angle_axis.axis() * angle_axis.angle() / dt
        return w, (self.positions[k + 1] - self.positions[k]) / dt

    def max_speed(self) -> float:
        """The fastest linear speed of any segment (m/s)."""
        if len(self.times) == 1:
            return 0.0
        return float(np.max(np.linalg.norm(np.diff(self.positions, axis=0), axis=1) / np.diff(self.times)))


def _check_numbers(values, size: int, where: str, source: str, error) -> None:
    if not isinstance(values, (list, tuple)) or len(values) != size or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
        raise error(f"{source}: field '{where}' must be {size} finite numbers")


def validate_obstacles(scenario) -> None:
    """Raises ScenarioError naming ``obstacles[i].<field>`` for a malformed obstacle: an empty or
    duplicate id (objects' ids included), a model that cannot be found, a pose or waypoint whose
    ``xyz`` or ``rpy_deg`` is not 3 finite numbers, a position beyond MAX_POSITION_M or an angle
    beyond the scenario's MAX_ANGLE_DEG, waypoint times
    not finite, not positive or not strictly increasing."""

    source = scenario.source
    seen = {item.id for item in scenario.objects}
    packages = package_dirs(scenario)
    for index, obstacle in enumerate(scenario.obstacles):
        where = f"obstacles[{index}]"
        if not obstacle.id:
            raise ScenarioError(f"{source}: field '{where}.id' is empty")
        if obstacle.id in seen:
            raise ScenarioError(f"{source}: field '{where}.id': duplicate id '{obstacle.id}' (ids are shared with objects)")
        seen.add(obstacle.id)
        resolve_model_path(obstacle.model, source=source, field_name=f"{where}.model", packages=packages)
        knots = [(f"{where}.pose", obstacle.pose)] + [(f"{where}.waypoints[{k}]", w) for k, w in enumerate(obstacle.waypoints)]
        for name, knot in knots:
            _check_numbers(knot.xyz, 3, f"{name}.xyz", source, ScenarioError)
            _check_numbers(knot.rpy_deg, 3, f"{name}.rpy_deg", source, ScenarioError)
            check_angles_deg(knot.rpy_deg, source=source, where=f"{name}.rpy_deg")
            if math.hypot(*knot.xyz) > MAX_POSITION_M:
                raise ScenarioError(f"{source}: field '{name}.xyz' lies {math.hypot(*knot.xyz):.3g} m from the origin (at most {MAX_POSITION_M:g} m)")
        previous = 0.0
        for k, waypoint in enumerate(obstacle.waypoints):
            t = waypoint.t
            if not isinstance(t, (int, float)) or not math.isfinite(t):
                raise ScenarioError(f"{source}: field '{where}.waypoints[{k}].t' must be a finite number of seconds, got {t}")
            if k == 0 and t <= 0.0:
                raise ScenarioError(f"{source}: field '{where}.waypoints[0].t' must be positive (after the start pose at 0 s), got {t:g}")
            if t <= previous:
                raise ScenarioError(
                    f"{source}: field '{where}.waypoints[{k}].t': waypoint times must increase, "
                    f"{t:g} s is not after the previous waypoint's {previous:g} s"
                )
            previous = t


def add_obstacles(plant, scenario, add_model) -> dict:
    """Adds every obstacle of ``scenario`` to ``plant`` (before Finalize) as a free body at its
    start pose, gravity off for its model instance; ``add_model(uri, field_name, name)`` adds one
    model and returns its instance. Returns ``{id: ModelInstanceIndex}``."""

    instances = {}
    for index, obstacle in enumerate(scenario.obstacles):
        instance = add_model(obstacle.model, f"obstacles[{index}].model", obstacle.id)
        bodies = plant.GetBodyIndices(instance)
        if len(bodies) != 1:
            raise ScenarioError(
                f"{scenario.source}: field 'obstacles[{index}].model': an obstacle must have one body, '{obstacle.id}' has {len(bodies)}"
            )
        plant.SetDefaultFloatingBaseBodyPose(plant.get_body(bodies[0]), obstacle.pose.to_rigid_transform())
        plant.set_gravity_enabled(instance, False)
        instances[obstacle.id] = instance
    return instances
