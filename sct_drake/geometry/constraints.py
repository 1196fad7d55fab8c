"""Active constraints of an instantiated SCT (paper sec. IV-C).

Three constraint types implement the :class:`ActiveConstraint` protocol (``project`` and ``contains``):
:class:`RegionConstraint` (the EE poses of a via point over a refined TSR; projection by a clamp in
TSR coordinates), :class:`GuidanceConstraint` (the slerp segment from the activation pose to the
entry pose, the dashed line of Fig. 3) and :class:`SweptRegionConstraint` (a via point's region
swept along the offset to the next). Pure numpy + ``pydrake.math``; no systems.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np
from pydrake.math import RigidTransform

from sct_drake.geometry.interpolation import slerp_pose
from sct_drake.geometry.so3 import axis_angle_rotations, relative_axis_angle, rotation_angles
from sct_drake.geometry.tsr import COORDINATE_TOLERANCE, ROTATION_WEIGHT_M_PER_RAD, TaskSpaceRegion, pose_distance

__all__ = [
    "ActiveConstraint",
    "RegionConstraint",
    "GuidanceConstraint",
    "SweptRegionConstraint",
    "GUIDANCE_DENSE_SAMPLES",
    "GUIDANCE_REFINE_SAMPLES",
    "GUIDANCE_PROGRESS_TOLERANCE",
]

#: Number of evenly spaced progress values at which :meth:`GuidanceConstraint.progress` first evaluates
#: the distance, before refining around the best one.
GUIDANCE_DENSE_SAMPLES = 33

#: Number of samples per refinement round of :meth:`GuidanceConstraint.progress` (each round keeps the
#: two neighbours of the best sample, shrinking the interval 8-fold).
GUIDANCE_REFINE_SAMPLES = 17

#: Width of the progress interval at which the refinement stops.
GUIDANCE_PROGRESS_TOLERANCE = 1e-12


@runtime_checkable
class ActiveConstraint(Protocol):
    """What the SCT state machine needs from an active constraint (paper sec. III, IV-C)."""

    def project(self, X_0E: RigidTransform) -> RigidTransform:
        """The allowed pose for a commanded EE pose ``X_0E``; poses already allowed come back unchanged."""
        ...

    def contains(self, X_0E: RigidTransform, *, tolerance: float = ...) -> bool:
        """Whether ``X_0E`` is allowed by the constraint."""
        ...


def _check_pose(X, what: str) -> None:
    if not isinstance(X, RigidTransform):
        raise ValueError(f"{what} must be a RigidTransform, got {type(X).__name__}")


class RegionConstraint:
    """The active constraint of SCT state ``via_index``: EE poses ``{poses(b)[via_index] : b in B^w}``.

    Args:
        tsr: the (refined) task space region (paper eqs. (7), (9)).
        via_index: which via point of the chain the EE is constrained to, 0 for ``e1`` (eq. (4)),
            ``j - 1`` for ``e_j`` (eq. (8)).

    The projection (sec. IV-C) works in TSR coordinates: the pose of ``w'`` that would put via point
    ``e_j`` at the commanded pose ``X_0E`` is ``X_0w' = X_0E * inv(X_w'ej)``, with ``X_w'ej`` the product
    of the offsets up to ``e_j``; its coordinates ``b`` (:meth:`TaskSpaceRegion.coordinates`, angles
    wrapped into the bounds where possible, not clamped) are clamped per coordinate into ``B^w`` and the
    result is ``poses(b_clamped)[via_index]``. Since the region's boundaries are linear in TSR
    coordinates (``x <= x_max``, ``yaw >= yaw_min``, ...), the per-coordinate clamp is the nearest point
    of the box ``B^w`` in those coordinates, as the paper says; it is not, in general, the nearest pose
    in SE(3) under :func:`pose_distance`. Poses inside the region are returned unchanged.
    """

    def __init__(self, tsr: TaskSpaceRegion, via_index: int = 0):
        if not isinstance(tsr, TaskSpaceRegion):
            raise ValueError(f"tsr must be a TaskSpaceRegion, got {type(tsr).__name__}")
        if isinstance(via_index, bool) or not isinstance(via_index, (int, np.integer)):
            raise ValueError(f"via_index must be an integer, got {via_index!r}")
        if not (0 <= via_index < tsr.num_via_points):
            raise ValueError(f"via_index must be in [0, {tsr.num_via_points - 1}] for a TSR with {tsr.num_via_points} via points, got {via_index}")
        self._tsr = tsr
        self._via_index = int(via_index)
        self._X_w_prime_E = tsr.cumulative_offset(self._via_index)
        self._X_E_w_prime = self._X_w_prime_E.inverse()
        bounds = tsr.bounds
        self._lower = bounds[:, 0].copy()
        self._upper = bounds[:, 1].copy()

    @property
    def tsr(self) -> TaskSpaceRegion:
        return self._tsr

    @property
    def via_index(self) -> int:
        return self._via_index

    @property
    def X_w_prime_E(self) -> RigidTransform:
        """The cumulative offset ``X_w'ej`` from ``w'`` to the constrained via point (a copy)."""
        return RigidTransform(self._X_w_prime_E)

    def __repr__(self) -> str:
        return f"RegionConstraint({self._tsr!r}, via_index={self._via_index})"

    def coordinates(self, X_0E: RigidTransform) -> np.ndarray:
        """TSR coordinates ``b`` for which via point ``via_index`` is at ``X_0E`` (wrapped, not clamped)."""
        _check_pose(X_0E, "X_0E")
        return self._tsr.coordinates(X_0E @ self._X_E_w_prime)

    def contains(self, X_0E: RigidTransform, *, tolerance: float = COORDINATE_TOLERANCE) -> bool:
        """Whether ``X_0E`` is in the region; ``tolerance`` is per coordinate (metres, radians)."""
        return self._tsr.contains(self.coordinates(X_0E), tolerance=tolerance)

    def projected_coordinates(self, X_0E: RigidTransform) -> np.ndarray:
        """The clamped coordinates ``b`` of :meth:`project` (``coordinates(X_0E)`` clamped into ``B^w``)."""
        return np.clip(self.coordinates(X_0E), self._lower, self._upper)

    def project(self, X_0E: RigidTransform) -> RigidTransform:
        """The pose of the region for a commanded pose ``X_0E``: clamp in TSR coordinates (sec. IV-C).

        Inside the region (to :data:`COORDINATE_TOLERANCE` per coordinate) ``X_0E`` is returned
        unchanged (a copy); outside, the result has at least one coordinate on a bound. Idempotent.
        """
        b = self.coordinates(X_0E)
        if self._tsr.contains(b, tolerance=COORDINATE_TOLERANCE):
            return RigidTransform(X_0E)
        b_clamped = np.clip(b, self._lower, self._upper)
        return self._tsr.frame(b_clamped) @ self._X_w_prime_E


class GuidanceConstraint:
    """The guidance of the first SCT state: the slerp segment from ``X_start`` to ``X_goal`` (Fig. 3).

    ``X_start`` is the activation pose and ``X_goal`` the entry pose ``e1_entry`` (step A1, paper sec.
    V-A). The segment is the one the interpolator follows (:func:`sct_drake.geometry.interpolation.slerp_pose`):
    ``pose_at(s)`` for progress ``s`` in ``[0, 1]``. :meth:`project` maps a commanded pose to the nearest
    pose on the segment under :func:`pose_distance` with ``rotation_weight``, so the user advances along
    the dashed line of Fig. 3 (and may move back along it) but cannot leave it.
    """

    def __init__(self, X_start: RigidTransform, X_goal: RigidTransform, *, rotation_weight: float = ROTATION_WEIGHT_M_PER_RAD):
        _check_pose(X_start, "X_start")
        _check_pose(X_goal, "X_goal")
        if not (math.isfinite(rotation_weight) and rotation_weight >= 0.0):
            raise ValueError(f"rotation_weight must be a finite number >= 0, got {rotation_weight}")
        self._X_start = RigidTransform(X_start)
        self._X_goal = RigidTransform(X_goal)
        self._rotation_weight = float(rotation_weight)
        # Numpy form of the segment for fast distance evaluation: p(s) = p_a + s (p_b - p_a),
        # R(s) = R_a AngleAxis(s theta, axis) -- the same geodesic as slerp_pose.
        self._p_start = X_start.translation().copy()
        self._p_delta = X_goal.translation() - self._p_start
        self._R_start = X_start.rotation().matrix().copy()
        self._angle, self._axis = relative_axis_angle(self._R_start, X_goal.rotation().matrix())
        self._length = pose_distance(X_start, X_goal, rotation_weight=self._rotation_weight)

    @property
    def X_start(self) -> RigidTransform:
        return RigidTransform(self._X_start)

    @property
    def X_goal(self) -> RigidTransform:
        return RigidTransform(self._X_goal)

    @property
    def rotation_weight(self) -> float:
        return self._rotation_weight

    def __repr__(self) -> str:
        return f"GuidanceConstraint(length={self._length:.4g} m, rotation_weight={self._rotation_weight})"

    def pose_at(self, s: float) -> RigidTransform:
        """The pose at progress ``s`` in ``[0, 1]``: ``slerp_pose(X_start, X_goal, s)``."""
        return slerp_pose(self._X_start, self._X_goal, s)

    def _squared_distances(self, progress: np.ndarray, X: RigidTransform) -> np.ndarray:
        """``pose_distance(pose_at(s), X)^2`` for an array of progress values (numpy, vectorized)."""
        s = np.atleast_1d(np.asarray(progress, dtype=float))
        positions = self._p_start + s[:, None] * self._p_delta
        offsets = positions - X.translation()
        # R(s) = R_a K(s), K(s) = exp(s theta [axis]x) (Rodrigues); relative rotation M = R_X^T R(s).
        angles = s * self._angle
        rotations = axis_angle_rotations(self._axis, angles)
        M = (X.rotation().matrix().T @ self._R_start) @ rotations
        angle = rotation_angles(M)
        return np.einsum("ki,ki->k", offsets, offsets) + (self._rotation_weight * angle) ** 2

    def progress(self, X: RigidTransform) -> float:
        """The progress ``s`` in ``[0, 1]`` of the segment pose nearest ``X`` (under :func:`pose_distance`).

        Dense-then-refine: the distance is evaluated at :data:`GUIDANCE_DENSE_SAMPLES` evenly spaced
        values, then the interval between the neighbours of the best one is re-sampled
        (:data:`GUIDANCE_REFINE_SAMPLES` points per round) until it is narrower than
        :data:`GUIDANCE_PROGRESS_TOLERANCE`. The first of equal minima wins. Deterministic.

        Accuracy: comparing squared distances near a minimum loses half the digits, so for a query at
        distance ``d`` from a segment of length ``L`` the progress is accurate to about
        ``1e-8 * d / L`` (exact to ~1e-12 for a pose on the segment, which makes :meth:`project`
        idempotent). A zero-length segment
        (start == goal) has progress 1 (the goal is reached).
        """
        _check_pose(X, "X")
        if self._length == 0.0:
            return 1.0
        grid = np.linspace(0.0, 1.0, GUIDANCE_DENSE_SAMPLES)
        values = self._squared_distances(grid, X)
        best = int(np.argmin(values))
        low = grid[max(best - 1, 0)]
        high = grid[min(best + 1, grid.size - 1)]
        best_s, best_value = float(grid[best]), float(values[best])

        # Refine: re-sample the bracket around the best value, shrinking it 8-fold per round.
        while high - low > GUIDANCE_PROGRESS_TOLERANCE:
            points = np.linspace(low, high, GUIDANCE_REFINE_SAMPLES)
            values = self._squared_distances(points, X)
            index = int(np.argmin(values))
            if values[index] < best_value:
                best_s, best_value = float(points[index]), float(values[index])
            low = points[max(index - 1, 0)]
            high = points[min(index + 1, points.size - 1)]
        return float(min(1.0, max(0.0, best_s)))

    def project(self, X: RigidTransform) -> RigidTransform:
        """The pose on the segment nearest ``X``: ``pose_at(progress(X))``."""
        return self.pose_at(self.progress(X))

    def distance(self, X: RigidTransform) -> float:
        """:func:`pose_distance` from ``X`` to the segment."""
        return pose_distance(X, self.project(X), rotation_weight=self._rotation_weight)

    def contains(self, X: RigidTransform, *, tolerance: float = COORDINATE_TOLERANCE) -> bool:
        """Whether ``X`` lies on the segment, to ``tolerance`` in :func:`pose_distance` (metres)."""
        return self.distance(X) <= tolerance


#: Progress values at which :class:`SweptRegionConstraint` first evaluates a projection: every
#: local minimum among them is refined, so a basin of the distance (it is not unimodal in s: the
#: clamp into the region bends it) narrower than two spacings could be missed; at 11 samples one
#: was (a pose inside at s = 0.625, hypothesis), 41 leaves 0.05.
SWEPT_DENSE_SAMPLES = 41
#: Golden-section iterations that refine the best progress (the bracket shrinks by 0.618 each,
#: to about 1e-13 after 60: a pose inside comes back within COORDINATE_TOLERANCE).
SWEPT_REFINE_ITERATIONS = 60


class SweptRegionConstraint:
    """The active constraint of an SCT state that moves from via point ``from_via`` to ``to_via``.

    The allowed EE poses are ``{poses(b)[from_via] * slerp(I, X_from_to, s) : b in B^w, s in [0, 1]}``
    with ``X_from_to`` the offset from ``e_from`` to ``e_to`` (eq. 8): the user moves freely in the
    (refined) region of ``from_via`` and along the offset to ``to_via``, as the SCT states of the
    paper do between their via points (sec. IV-C, Fig. 3). With ``to_via == from_via`` it is the
    :class:`RegionConstraint` of that via point.

    :meth:`project` searches the progress ``s``: for each ``s`` the pose is mapped back to the
    ``from_via`` point (``X * inv(slerp(I, X_from_to, s))``), projected onto its region by the
    per-coordinate clamp, and moved forward again; the ``s`` whose result is nearest ``X`` (under
    :func:`pose_distance`) wins (dense samples, then golden section around each local minimum of
    the samples). Poses inside come back unchanged.
    """

    def __init__(self, tsr: TaskSpaceRegion, from_via: int, to_via: int, *, rotation_weight: float = ROTATION_WEIGHT_M_PER_RAD):
        if to_via not in (from_via, from_via + 1):
            raise ValueError(f"to_via must be from_via or from_via + 1, got from_via={from_via}, to_via={to_via}")
        self._region = RegionConstraint(tsr, from_via)
        if not (0 <= to_via < tsr.num_via_points):
            raise ValueError(f"to_via must be in [0, {tsr.num_via_points - 1}], got {to_via}")
        self._from_via = int(from_via)
        self._to_via = int(to_via)
        self._rotation_weight = float(rotation_weight)
        self._offset = RigidTransform() if to_via == from_via else tsr.offsets[to_via]
        self._identity = RigidTransform()

    @property
    def tsr(self) -> TaskSpaceRegion:
        return self._region.tsr

    @property
    def from_via(self) -> int:
        return self._from_via

    @property
    def to_via(self) -> int:
        return self._to_via

    def __repr__(self) -> str:
        return f"SweptRegionConstraint({self.tsr!r}, from_via={self._from_via}, to_via={self._to_via})"

    def _step(self, s: float) -> RigidTransform:
        return slerp_pose(self._identity, self._offset, s)

    def pose_at(self, b, s: float) -> RigidTransform:
        """The allowed pose at TSR coordinates ``b`` (clipped into the bounds) and progress ``s``."""
        b = self.tsr.clip(b)
        return self.tsr.frame(b) @ self._region.X_w_prime_E @ self._step(min(max(float(s), 0.0), 1.0))

    @property
    def length(self) -> float:
        """Length of the offset path (metres of translation; radians weighed as in pose_distance)."""
        return pose_distance(self._identity, self._offset, rotation_weight=self._rotation_weight)

    def _candidate(self, X: RigidTransform, s: float) -> tuple[float, np.ndarray, RigidTransform]:
        step = self._step(s)
        X_from = X @ step.inverse()
        b = self._region.projected_coordinates(X_from)
        projected = self.tsr.frame(b) @ self._region.X_w_prime_E @ step
        return pose_distance(X, projected, rotation_weight=self._rotation_weight), b, projected

    def _search(self, X: RigidTransform) -> tuple[float, float, np.ndarray, RigidTransform]:
        """(distance, s, b, projected pose) of the best progress."""
        _check_pose(X, "X")
        if self._to_via == self._from_via:
            distance, b, projected = self._candidate(X, 0.0)
            return distance, 0.0, b, projected
        grid = np.linspace(0.0, 1.0, SWEPT_DENSE_SAMPLES)
        results = [self._candidate(X, float(s)) for s in grid]
        distances = [r[0] for r in results]
        best_s, best_result = None, None
        # The distance over s is not unimodal (the per-coordinate clamp): refine around every
        # local minimum of the grid, not only the lowest sample, and keep the best.
        for index in range(grid.size):
            if (index > 0 and distances[index - 1] < distances[index]) or (index + 1 < grid.size and distances[index + 1] < distances[index]):
                continue
            s_found, result = self._golden_section(
                X, float(grid[max(index - 1, 0)]), float(grid[min(index + 1, grid.size - 1)]), float(grid[index]), results[index]
            )
            if best_result is None or result[0] < best_result[0]:
                best_s, best_result = s_found, result
            if best_result[0] == 0.0:
                break
        return best_result[0], best_s, best_result[1], best_result[2]

    def _golden_section(self, X: RigidTransform, low: float, high: float, best_s: float, best_result):
        """The best progress in ``[low, high]`` by golden section from ``(best_s, best_result)``."""
        ratio = (math.sqrt(5.0) - 1.0) / 2.0
        for _ in range(SWEPT_REFINE_ITERATIONS):
            if best_result[0] == 0.0 or high - low < 1e-13:
                break
            a = high - ratio * (high - low)
            c = low + ratio * (high - low)
            result_a, result_c = self._candidate(X, a), self._candidate(X, c)
            if result_a[0] <= result_c[0]:
                high = c
                if result_a[0] < best_result[0]:
                    best_s, best_result = a, result_a
            else:
                low = a
                if result_c[0] < best_result[0]:
                    best_s, best_result = c, result_c
        return best_s, best_result

    def progress(self, X: RigidTransform) -> float:
        """The progress ``s`` in ``[0, 1]`` along the offset of the projection of ``X``."""
        return self._search(X)[1]

    def projected_coordinates(self, X: RigidTransform) -> np.ndarray:
        """The TSR coordinates ``b`` of the projection of ``X``."""
        return self._search(X)[2]

    def project(self, X: RigidTransform) -> RigidTransform:
        """The allowed pose nearest ``X`` (``X`` itself, unchanged, when it is allowed)."""
        distance, _, _, projected = self._search(X)
        if distance <= COORDINATE_TOLERANCE:
            return RigidTransform(X)
        return projected

    def contains(self, X: RigidTransform, *, tolerance: float = COORDINATE_TOLERANCE) -> bool:
        return self._search(X)[0] <= tolerance
