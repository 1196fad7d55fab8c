"""What a connection returns (``sct_drake.planning.connect``): the :class:`Reason` a path or a
task is infeasible for, and the :class:`ConnectResult` of one connection."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix


@dataclass
class Reason:
    """Why a path is infeasible: ``kind`` in {collision, joint_limit, unreachable, singularity}, or
    ``no_hand`` (the task grasps and the robot has no hand), ``too_few_joints`` (fewer than 6 arm
    joints)."""

    kind: str
    detail: str
    bodies: list[str] = field(default_factory=list)
    #: How far from passing the check was, for the layered verdict (``feasibility.marginal``):
    #: the penetration depth (collision, m), the EE error (joint_limit, unreachable off the path,
    #: m), the manipulability (singularity); None for a failure that is clear whatever the margin
    #: (beyond the arm's reach, a start in collision, no hand).
    measure: float | None = None

    def to_dict(self) -> dict:
        return {"kind": self.kind, "detail": self.detail, "bodies": list(self.bodies)}


@dataclass
class ConnectResult:
    success: bool
    q_path: list[np.ndarray]  # arm joint positions at every waypoint reached (start excluded)
    positions: np.ndarray  # EE waypoint positions (n, 3) ...
    rotations: np.ndarray  # ... and rotation matrices (n, 3, 3)
    reason: Reason | None = None
    failed_waypoint: int | None = None

    @property
    def ee_path(self) -> list[RigidTransform]:
        """The EE waypoints (the interpolator's path) as poses."""
        return [RigidTransform(RotationMatrix(R), p) for R, p in zip(self.rotations, self.positions)]

    @property
    def q_end(self) -> np.ndarray | None:
        return self.q_path[-1] if self.q_path else None
