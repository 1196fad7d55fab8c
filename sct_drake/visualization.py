"""Meshcat drawings of the planning subsystem's results (paper Figs. 5 and 6).

* :func:`draw_tsr_samples`: entry poses sampled from a task's TSR, as small spheres;
* :func:`draw_refined_constraints`: the refined region drawn as in Fig. 6, lines from the object at
  the refined limits (for a yaw range: rays from the object's axis at yaw_min and yaw_max, at the
  lowest and highest refined height; for a position range: the segment it spans);
* :func:`draw_path`: the planned EE path (the connect waypoints of A1-A2) as a line strip;
* :func:`highlight_bodies`: the bodies of an infeasible reason, recoloured;
* :func:`show_status`: the SCT state and the feasibility status as a Meshcat control (a labelled
  button; Drake's Meshcat has no text geometry).
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix

from sct_drake.tsr import TaskSpaceRegion

TSR_COLOR = Rgba(0.2, 0.5, 1.0, 0.6)
REFINED_COLOR = Rgba(0.8, 0.1, 0.1, 1.0)
PATH_COLOR = Rgba(1.0, 0.8, 0.0, 1.0)
HIGHLIGHT_COLOR = Rgba(1.0, 0.0, 0.0, 1.0)


def draw_tsr_samples(meshcat: Meshcat, tsr: TaskSpaceRegion, *, count: int = 60, seed: int = 0, path: str = "planning/tsr_samples") -> None:
    rng = np.random.default_rng(seed)
    meshcat.Delete(path)
    for index in range(count):
        X = tsr.poses(tsr.sample(rng))[0]
        meshcat.SetObject(f"{path}/{index}", Sphere(0.006), TSR_COLOR)
        meshcat.SetTransform(f"{path}/{index}", RigidTransform(X.translation()))


def _polyline(meshcat: Meshcat, path: str, points: np.ndarray, color: Rgba, width: float = 3.0) -> None:
    meshcat.SetLine(path, np.asarray(points, dtype=float).T, line_width=width, rgba=color)


def draw_refined_constraints(meshcat: Meshcat, refined: TaskSpaceRegion, *, length: float = 0.25, path: str = "planning/refined_constraints") -> None:
    """Lines from the object at the refined limits (Fig. 6)."""
    meshcat.Delete(path)
    bounds = refined.bounds
    X_0w = refined.X_0w
    heights = bounds[2]
    count = 0
    if bounds[5, 1] > bounds[5, 0]:  # yaw range: rays at yaw_min and yaw_max, at both heights
        for yaw in bounds[5]:
            for z in heights:
                start = X_0w @ np.array([0.0, 0.0, z])
                direction = X_0w.rotation() @ RotationMatrix.MakeZRotation(yaw) @ np.array([-1.0, 0.0, 0.0])
                _polyline(meshcat, f"{path}/{count}", np.stack([start, start + length * direction]), REFINED_COLOR)
                count += 1
    for row in range(3):  # position ranges: the span of the refined first via point
        if bounds[row, 1] > bounds[row, 0]:
            ends = []
            for value in bounds[row]:
                b = bounds.mean(axis=1)
                b[row] = value
                ends.append(refined.poses(b)[0].translation())
            _polyline(meshcat, f"{path}/{count}", np.stack(ends), REFINED_COLOR, width=6.0)
            count += 1


def draw_path(meshcat: Meshcat, positions: np.ndarray, *, path: str = "planning/path") -> None:
    meshcat.Delete(path)
    if len(positions) >= 2:
        _polyline(meshcat, path, np.asarray(positions), PATH_COLOR, width=4.0)


def highlight_bodies(meshcat: Meshcat, labels: list[str], *, prefix: str = "illustration") -> None:
    """Recolours the illustration geometry of bodies named ``model::body``."""
    for label in labels:
        model, _, body = label.partition("::")
        meshcat.SetProperty(f"/drake/{prefix}/{model}/{body}", "color", [HIGHLIGHT_COLOR.r(), HIGHLIGHT_COLOR.g(), HIGHLIGHT_COLOR.b(), 1.0])


def frame_scene(meshcat: Meshcat, target=(0.75, -0.45, 0.75), camera=(-0.35, -2.1, 1.55)) -> None:
    """Points the Meshcat camera at the workspace in front of the wheelchair."""
    meshcat.SetCameraPose(np.asarray(camera, dtype=float), np.asarray(target, dtype=float))


def show_status(meshcat: Meshcat, text: str, *, previous: list | None = None) -> None:
    """Shows ``text`` as a control in the Meshcat page (removing the previous one, if given)."""
    if previous:
        try:
            meshcat.DeleteButton(previous[0])
        except RuntimeError:
            pass
        previous.clear()
    meshcat.AddButton(text)
    if previous is not None:
        previous.append(text)
