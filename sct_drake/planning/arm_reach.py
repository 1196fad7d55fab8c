"""How far the arm reaches (the reasons ``unreachable`` of :mod:`sct_drake.planning.connect`).

:func:`chain_reach` is the length of the stretched chain from a joint on; :class:`ShoulderReach`
the places its shoulder can take, so that a goal no posture reaches is refused before any path is
built toward it.
"""

from __future__ import annotations

import numpy as np

#: Values per joint before the shoulder (the mount joints) on the grid of :class:`ShoulderReach`.
SHOULDER_GRID = 64


def joint_box(handles) -> tuple[np.ndarray, np.ndarray]:
    """The arm's joint limits, a continuous joint's (infinite) as one turn, [-pi, pi]: the box
    that grids and random draws of configurations cover."""
    lower, upper = handles.arm_position_limits()
    return np.where(np.isfinite(lower), lower, -np.pi), np.where(np.isfinite(upper), upper, np.pi)


def chain_reach(handles, from_joint=None) -> float:
    """The sum of the distances between consecutive joint origins from ``from_joint`` (default the
    shoulder joint, ``robot.shoulder_joint``) to the tool centre point: how far the arm reaches
    from there (the length of the stretched chain; link lengths do not depend on the
    configuration)."""
    plant = handles.plant
    context = plant.CreateDefaultContext()
    joints = handles.arm_joints[handles.arm_joints.index(from_joint or handles.shoulder_joint) :]
    points = [joint.frame_on_child().CalcPoseInWorld(context).translation() for joint in joints]
    points.append(handles.end_effector_frame.CalcPoseInWorld(context).translation())
    return float(np.sum(np.linalg.norm(np.diff(np.array(points), axis=0), axis=1)))


class ShoulderReach:
    """Where the shoulder can be: its origin over a grid of the joints before it (the mount
    joints, :data:`SHOULDER_GRID` values each across their limits, the rest of the plant at its
    defaults), with half the largest step between grid points as slack (the shoulder between two
    grid points is nearer to one of them than that). With more than two joints before the
    shoulder the grid would be large: :meth:`distance_beyond` then never refuses."""

    def __init__(self, handles):
        plant = handles.plant
        before = handles.arm_joints[: handles.arm_joints.index(handles.shoulder_joint)]
        self.positions = None
        self.slack = 0.0
        if len(before) > 2:
            return
        lower, upper = joint_box(handles)  # a continuous joint: one turn on the grid
        context = plant.CreateDefaultContext()
        shoulder = handles.shoulder_joint.frame_on_child()
        grids = [np.linspace(lower[k], upper[k], SHOULDER_GRID) for k in range(len(before))]
        indices = handles.arm_position_indices[: len(before)]
        defaults = plant.GetDefaultPositions()[indices]

        def at(row):  # the context with the mount joints at row, the rest of the plant at its defaults
            q = plant.GetDefaultPositions()
            q[indices] = row
            plant.SetPositions(context, q)
            return context

        parent = before[1].parent_body() if len(before) == 2 else None
        if parent is not None and parent.index() in plant.GetBodiesKinematicallyAffectedBy([before[0].index()]):
            # The chain factors at the second joint's parent body P, which the first joint moves:
            # X_WS(q0, q1) = X_WP(q0) X_PS(q1), so 2 x 64 placements give the 64 x 64 grid (in
            # np.meshgrid's order: q0 varies fastest).
            parent = parent.body_frame()
            X_WP = [plant.CalcRelativeTransform(at([value, defaults[1]]), plant.world_frame(), parent) for value in grids[0]]
            R_WP = np.array([X.rotation().matrix() for X in X_WP])
            p_WP = np.array([X.translation() for X in X_WP])
            p_PS = np.array([plant.CalcRelativeTransform(at([defaults[0], value]), parent, shoulder).translation() for value in grids[1]])
            self.positions = (np.einsum("jab,ib->ija", R_WP, p_PS) + p_WP[None, :, :]).reshape(-1, 3)
        else:  # one joint, none, or two that do not factor (not root to tip): every grid point placed
            values = np.array(np.meshgrid(*grids)).reshape(len(before), -1).T if before else np.zeros((1, 0))
            self.positions = np.array([plant.CalcRelativeTransform(at(row), plant.world_frame(), shoulder).translation() for row in values])
        if len(self.positions) > 1:
            self.slack = float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).max()) / 2.0

    def distance_beyond(self, p_goal: np.ndarray, reach: float) -> float | None:
        """The goal's least distance from the shoulder (less the slack) if it exceeds ``reach``
        from every place of the shoulder, else None."""
        if self.positions is None:
            return None
        distance = float(np.min(np.linalg.norm(self.positions - np.asarray(p_goal), axis=1))) - self.slack
        return distance if distance > reach else None
