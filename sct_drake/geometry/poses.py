"""A pose as scenario files write it: ``xyz`` in metres and ``rpy_deg`` in degrees.

One dataclass for every pose that a YAML file gives (objects, obstacles and their waypoints, the
robot's mount and tool offsets): Drake's YAML loader fills it field by field.

No ``from __future__ import annotations`` here: Drake's YAML loader resolves a string annotation
of a dataclass in the module of the schema that holds it, where ``list`` of this module's
annotations would not be what it reads.
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw


@dataclass
class Pose:
    """A pose in the world frame.

    Fields:
        xyz: translation [x, y, z] in metres.
        rpy_deg: roll, pitch, yaw in degrees (Drake's RollPitchYaw: R = Rz(yaw) Ry(pitch) Rx(roll)).
    """

    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def to_rigid_transform(self) -> RigidTransform:
        return RigidTransform(RollPitchYaw(np.radians(self.rpy_deg)), np.asarray(self.xyz, dtype=float))
