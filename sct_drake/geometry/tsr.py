"""Task Space Regions with a chain of end-effector offsets (paper sec. IV, eqs. (1)-(9)).

A TSR ``{X_0w, B^w, X_w'e}`` (eq. (1)) with the paper's chain of offsets (eq. (7)), one per via
point, so that one coordinate vector ``b = [x y z roll pitch yaw]`` gives all via-point poses:
eq. (4) ``X_0e1 = X_0w * f(b) * X_w'e1``; eq. (8) ``X_0ej = X_0e1 * prod_{k=2..j} X_e(k-1)ek``.
Monogram notation, SI units, radians, Drake's roll-pitch-yaw (conventions: docs/design-notes.md).
Pure numpy + ``pydrake.math``; no systems, no plants.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from sct_drake.geometry.bounded_newton import minimize_bounded
from sct_drake.geometry.so3 import TWO_PI as _TWO_PI
from sct_drake.geometry.so3 import rotation_angle, rotation_angles, rpy_matrices, wrap_angles_into_bounds

__all__ = ["ROW_NAMES", "ANGLE_ROWS", "ROTATION_WEIGHT_M_PER_RAD", "COORDINATE_TOLERANCE", "pose_distance", "TaskSpaceRegion"]

#: Names of the rows of a bounds matrix and of the entries of a coordinate vector ``b`` (eq. (3)).
ROW_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")

#: Rows of ``b`` that are angles (roll, pitch, yaw), which are equivalent modulo ``2 pi``.
ANGLE_ROWS = (3, 4, 5)

#: How many metres one radian of orientation error counts as in :func:`pose_distance`. With 0.1 m/rad
#: a 10 cm position error weighs as much as a 1 rad (57 deg) orientation error, which is about the ratio
#: of an SCT's position and orientation tolerances (0.02 m and 0.15 rad in paper sec. VI-A).
ROTATION_WEIGHT_M_PER_RAD = 0.1

#: Slack with which an angle counts as inside its bounds when choosing among equivalent
#: roll-pitch-yaw representations (absorbs round-off of the RPY extraction at the bounds).
COORDINATE_TOLERANCE = 1e-9

_WIDE_ANGLE_RANGE = 0.5 * math.pi  # angle rows wider than this get extra starts in `closest`
_START_SPACING = math.pi / 3.0  # spacing of those extra starts


def pose_distance(X_a: RigidTransform, X_b: RigidTransform, *, rotation_weight: float = ROTATION_WEIGHT_M_PER_RAD) -> float:
    """Distance between two poses, in metres: ``sqrt(|p_a - p_b|^2 + (w * angle(R_a^T R_b))^2)``.

    Position counts in metres; orientation counts through the geodesic angle (in ``[0, pi]``) of the
    relative rotation, converted to metres by ``rotation_weight`` ``w`` (metres per radian, default
    :data:`ROTATION_WEIGHT_M_PER_RAD`). ``w = 0`` ignores orientation. This is the metric that
    :meth:`TaskSpaceRegion.closest` minimizes and that the guidance constraint projects with.
    """
    if not (isinstance(X_a, RigidTransform) and isinstance(X_b, RigidTransform)):
        raise ValueError("pose_distance expects two RigidTransform arguments")
    if not (math.isfinite(rotation_weight) and rotation_weight >= 0.0):
        raise ValueError(f"rotation_weight must be a finite number >= 0, got {rotation_weight}")
    linear = float(np.linalg.norm(X_a.translation() - X_b.translation()))
    angular = rotation_weight * rotation_angle(X_a.rotation(), X_b.rotation())
    return math.hypot(linear, angular)


# --------------------------------------------------------------------------------------------------
# Validation helpers


def _validated_bounds(bounds, what: str = "bounds") -> np.ndarray:
    try:
        array = np.array(bounds, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{what} must be a (6, 2) array of numbers: {error}") from None
    if array.shape != (6, 2):
        raise ValueError(f"{what} must have shape (6, 2) (rows x y z roll pitch yaw, columns min max), got shape {array.shape}")
    for row, name in enumerate(ROW_NAMES):
        for column, column_name in enumerate(("min", "max")):
            value = array[row, column]
            if math.isnan(value):
                raise ValueError(f"{what} row {row} ({name}): {column_name} is NaN")
            if math.isinf(value):
                raise ValueError(f"{what} row {row} ({name}): {column_name} is infinite ({value})")
        if array[row, 0] > array[row, 1]:
            raise ValueError(f"{what} row {row} ({name}): min {array[row, 0]:g} > max {array[row, 1]:g}")
    return array


def _validated_coordinates(b, what: str = "b") -> np.ndarray:
    try:
        array = np.array(b, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{what} must be 6 numbers (x y z roll pitch yaw): {error}") from None
    if array.shape != (6,):
        raise ValueError(f"{what} must have shape (6,) (x y z roll pitch yaw), got {np.shape(b)}")
    for row, name in enumerate(ROW_NAMES):
        if not math.isfinite(array[row]):
            raise ValueError(f"{what}[{row}] ({name}) is not finite: {array[row]}")
    return array


def _check_pose(X, what: str) -> None:
    if not isinstance(X, RigidTransform):
        raise ValueError(f"{what} must be a RigidTransform, got {type(X).__name__}")


class TaskSpaceRegion:
    """A TSR with a chain of end-effector offsets, ``S* = {X_0w, B^w, [X_w'e1, X_e1e2, ...]}`` (eq. (7)).

    Args:
        X_0w: pose of the TSR frame ``w`` in the world (usually attached to the object).
        bounds: (6, 2) array-like ``B^w`` (eq. (2)); rows x y z roll pitch yaw (see :data:`ROW_NAMES`),
            columns min max; metres and radians. Angle ranges wider than ``2 pi`` are allowed.
        offsets: non-empty list ``[X_w'e1, X_e1e2, ..., X_e(n-1)en]`` of RigidTransform; ``X_w'e1`` is
            the end-effector offset of eq. (4), the others the via-point offsets of eq. (8).
        name: optional label (e.g. the task name), used in ``repr``.

    Raises:
        ValueError: naming the problem for a wrong shape, NaN or infinite bounds, a row with
            ``min > max``, empty offsets or an offset that is not a RigidTransform.
    """

    def __init__(self, X_0w: RigidTransform, bounds, offsets: Sequence[RigidTransform], *, name: str = ""):
        _check_pose(X_0w, "X_0w")
        self._bounds = _validated_bounds(bounds)
        self._bounds.setflags(write=False)
        if isinstance(offsets, RigidTransform) or not isinstance(offsets, Sequence):
            raise ValueError(f"offsets must be a non-empty list of RigidTransform [X_w'e1, X_e1e2, ...], got {type(offsets).__name__}")
        if len(offsets) == 0:
            raise ValueError("offsets must not be empty: at least the end-effector offset X_w'e1 is needed")
        for index, offset in enumerate(offsets):
            if not isinstance(offset, RigidTransform):
                raise ValueError(f"offsets[{index}] must be a RigidTransform, got {type(offset).__name__}")
        self._X_0w = RigidTransform(X_0w)
        self._offsets = [RigidTransform(offset) for offset in offsets]
        self._name = str(name)
        # X_w'ej for each via point j (cumulative product of the offsets, eq. (8)).
        cumulative = [self._offsets[0]]
        for offset in self._offsets[1:]:
            cumulative.append(cumulative[-1] @ offset)
        self._cumulative_offsets = cumulative
        self._lower = self._bounds[:, 0].copy()
        self._upper = self._bounds[:, 1].copy()
        self._free_rows = np.flatnonzero(self._upper > self._lower)

    # ------------------------------------------------------------------------------------ properties

    @property
    def X_0w(self) -> RigidTransform:
        """Pose of the TSR frame ``w`` in the world (a copy)."""
        return RigidTransform(self._X_0w)

    @property
    def bounds(self) -> np.ndarray:
        """The (6, 2) bounds ``B^w`` (a read-only copy)."""
        copy = self._bounds.copy()
        copy.setflags(write=False)
        return copy

    @property
    def offsets(self) -> list[RigidTransform]:
        """The chain ``[X_w'e1, X_e1e2, ...]`` (copies)."""
        return [RigidTransform(offset) for offset in self._offsets]

    @property
    def num_via_points(self) -> int:
        """Number of via points ``n`` (= number of offsets)."""
        return len(self._offsets)

    @property
    def name(self) -> str:
        return self._name

    def cumulative_offset(self, via_index: int) -> RigidTransform:
        """``X_w'ej`` for via point ``j = via_index + 1``: ``X_w'e1 * X_e1e2 * ... * X_e(j-1)ej``."""
        if not (0 <= int(via_index) < self.num_via_points):
            raise ValueError(f"via_index must be in [0, {self.num_via_points - 1}], got {via_index}")
        return RigidTransform(self._cumulative_offsets[int(via_index)])

    def __repr__(self) -> str:
        rows = ", ".join(f"{name}=[{low:.4g}, {high:.4g}]" for name, (low, high) in zip(ROW_NAMES, self._bounds))
        label = f"{self._name!r}, " if self._name else ""
        return f"TaskSpaceRegion({label}{rows}, num_via_points={self.num_via_points})"

    # ------------------------------------------------------------------------------ sampling, eq. (4)

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """A coordinate vector ``b`` (eq. (3)) drawn uniformly from the bounds; same seed, same samples."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator (np.random.default_rng(seed)), got {type(rng).__name__}")
        return rng.uniform(self._lower, self._upper)

    def frame(self, b) -> RigidTransform:
        """``X_0w' = X_0w * f(b)`` with ``f(b) = RigidTransform(RollPitchYaw(roll, pitch, yaw), [x, y, z])``."""
        b = _validated_coordinates(b)
        return self._X_0w @ RigidTransform(RollPitchYaw(b[3], b[4], b[5]), b[:3])

    def poses(self, b) -> list[RigidTransform]:
        """Via-point poses ``[X_0e1, ..., X_0en]`` of ``b``.

        The first is eq. (4), ``X_0e1 = X_0w * f(b) * X_w'e1``; the rest follow eq. (8),
        ``X_0ej = X_0e1 * prod_{k=2..j} X_e(k-1)ek``.
        """
        X_0w_prime = self.frame(b)
        poses = [X_0w_prime @ self._offsets[0]]
        for offset in self._offsets[1:]:
            poses.append(poses[-1] @ offset)
        return poses

    # ------------------------------------------------------------------------ coordinates and bounds

    def coordinates(self, X_0w_prime: RigidTransform) -> np.ndarray:
        """The coordinates ``b`` of a pose of ``w'``: the inverse of :meth:`frame`.

        Position: ``p_ww'``. Angles: roll-pitch-yaw is not unique, ``(r, p, y) ~ (r + pi, pi - p, y + pi)``
        and every angle may be shifted by ``2 pi``. Among both representations and all shifts, this
        returns the one inside the bounds if any is (preferring Drake's principal triple and the
        smallest shifts), otherwise the one nearest the bounds (smallest summed distance of roll, pitch
        and yaw to their intervals). The result is not clamped; ``frame(coordinates(X)) == X`` always
        holds (to round-off). Gimbal lock (pitch = +-pi/2) is not treated specially.
        """
        _check_pose(X_0w_prime, "X_0w_prime")
        X_ww_prime = self._X_0w.inverse() @ X_0w_prime
        angles = RollPitchYaw(X_ww_prime.rotation()).vector()
        wrapped = wrap_angles_into_bounds(angles, self._lower[3:], self._upper[3:], slack=COORDINATE_TOLERANCE)
        return np.concatenate([X_ww_prime.translation(), wrapped])

    def contains(self, b, *, tolerance: float = 1e-9) -> bool:
        """Whether every entry of ``b`` lies within its bounds (widened by ``tolerance``).

        The angles are compared as given (no ``2 pi`` wrapping); use :meth:`coordinates` or
        :meth:`clip` to bring angles into the bounds' representation first.
        """
        b = _validated_coordinates(b)
        return bool(np.all((b >= self._lower - tolerance) & (b <= self._upper + tolerance)))

    def clip(self, b) -> np.ndarray:
        """``b`` clamped into the bounds, after wrapping its angles as in :meth:`coordinates`.

        The wrapping keeps the rotation (it picks an equivalent roll-pitch-yaw triple inside the bounds
        if there is one, otherwise the one nearest); the clamp then acts per coordinate. A ``b`` that is
        already inside is returned unchanged.
        """
        b = _validated_coordinates(b)
        wrapped = b.copy()
        wrapped[3:] = wrap_angles_into_bounds(b[3:], self._lower[3:], self._upper[3:], slack=COORDINATE_TOLERANCE)
        return np.clip(wrapped, self._lower, self._upper)

    def refined(self, bounds, *, name: str | None = None) -> "TaskSpaceRegion":
        """The refined TSR ``S*_ref = {X_0w, B_ref^w, offsets}`` with ``B_ref^w`` inside ``B^w`` (eq. (9)).

        Raises:
            ValueError: if ``bounds`` is malformed or a row reaches outside the current bounds (by more
                than 1e-12), naming the row.
        """
        new_bounds = _validated_bounds(bounds, what="refined bounds")
        tolerance = 1e-12
        for row, row_name in enumerate(ROW_NAMES):
            (new_low, new_high), (old_low, old_high) = new_bounds[row], self._bounds[row]
            if new_low < old_low - tolerance or new_high > old_high + tolerance:
                raise ValueError(
                    f"refined bounds row {row} ({row_name}): [{new_low:g}, {new_high:g}] is not inside the original [{old_low:g}, {old_high:g}]"
                )
        return TaskSpaceRegion(self._X_0w, new_bounds, self._offsets, name=self._name if name is None else name)

    # ------------------------------------------------------------------------ closest first EE pose

    def closest(self, X_0e1: RigidTransform, *, rotation_weight: float = ROTATION_WEIGHT_M_PER_RAD) -> np.ndarray:
        """The in-bounds ``b`` whose first via-point pose ``poses(b)[0]`` is nearest to ``X_0e1``.

        This is the entry pose ``e^1_entry`` of step A1 (paper sec. V-A): "the closest pose respecting the
        constraints in the TSR". Nearest is under :func:`pose_distance` with ``rotation_weight``.

        Method: a bounded local optimization over the coordinates that have a free range (projected,
        damped Newton / Levenberg-Marquardt on the squared pose distance with finite-difference
        derivatives, pure numpy, see :meth:`_minimize_first_pose_distance`), run from several starts
        in one batch: (a) the clipped coordinates of ``X_0e1 * inv(X_w'e1)``, the ``w'`` that would put
        ``e1`` exactly at ``X_0e1``, and (b) for each angle row whose range is wider than pi/2, that
        start with the row set to evenly spaced values (at most pi/3 apart) across its range (one turn
        at most). The extra starts matter for offsets that move the EE away from ``w'``: for a
        container with yaw free and an entry pose 0.15 m in front of it, the best yaw is the one that
        puts the entry between the object and the EE, not the EE's own yaw. The best result wins (the
        first start on ties), so the answer is deterministic; if a start reaches ``X_0e1`` exactly the
        search stops there. The returned ``b`` is canonicalized as in :meth:`coordinates` and lies
        inside the bounds. Typical cost: well under a millisecond when ``X_0e1`` is in the region, a
        few milliseconds otherwise.
        """
        _check_pose(X_0e1, "X_0e1")
        if not (math.isfinite(rotation_weight) and rotation_weight >= 0.0):
            raise ValueError(f"rotation_weight must be a finite number >= 0, got {rotation_weight}")
        X_0w_prime_exact = X_0e1 @ self._offsets[0].inverse()
        first_start = self.clip(self.coordinates(X_0w_prime_exact))
        if self._free_rows.size == 0:
            return first_start

        target = (X_0e1.translation().copy(), X_0e1.rotation().matrix().copy(), float(rotation_weight))
        starts = [first_start]
        for row in ANGLE_ROWS:
            width = self._upper[row] - self._lower[row]
            if width > _WIDE_ANGLE_RANGE:
                span = min(width, _TWO_PI)
                count = max(2, math.ceil(span / _START_SPACING))
                for index in range(count):
                    start = first_start.copy()
                    start[row] = self._lower[row] + (index + 0.5) * span / count
                    starts.append(start)

        solutions, costs = self._minimize_first_pose_distance(np.array(starts), target)
        best = int(np.argmin(costs))  # first of the minima on ties
        return self.clip(self.coordinates(self.frame(solutions[best])))

    def distance(self, X_0e1: RigidTransform, *, rotation_weight: float = ROTATION_WEIGHT_M_PER_RAD) -> float:
        """:func:`pose_distance` from ``X_0e1`` to the nearest first via-point pose of the region."""
        b = self.closest(X_0e1, rotation_weight=rotation_weight)
        return pose_distance(X_0e1, self.poses(b)[0], rotation_weight=rotation_weight)

    # ------------------------------------------------------------------------------------ internals

    def _first_pose_squared_distances(self, coordinates: np.ndarray, target) -> np.ndarray:
        """``pose_distance(poses(b)[0], X_target)^2`` for each row ``b`` of a (k, 6) array (batched eq. (4))."""
        p_target, R_target, weight = target
        R_0w = self._X_0w.rotation().matrix()
        p_0w = self._X_0w.translation()
        R_we = self._offsets[0].rotation().matrix()
        p_we = self._offsets[0].translation()
        R_ww_prime = rpy_matrices(coordinates[:, 3:])
        # X_0e1 = X_0w * X_ww' * X_w'e1 (eq. (4)).
        p_0e = p_0w + (coordinates[:, :3] + R_ww_prime @ p_we) @ R_0w.T
        # Relative rotation R_target^T R_0e1 = (R_target^T R_0w) R_ww' R_w'e1; its angle by atan2, which
        # is accurate near 0 and near pi.
        M = (R_target.T @ R_0w) @ R_ww_prime @ R_we
        angle = rotation_angles(M)
        offset = p_0e - p_target
        return np.einsum("ki,ki->k", offset, offset) + (weight * angle) ** 2

    def _minimize_first_pose_distance(self, starts: np.ndarray, target) -> tuple[np.ndarray, np.ndarray]:
        """:func:`~sct_drake.geometry.bounded_newton.minimize_bounded` of the squared first-pose distance
        over the free rows from each row of ``starts`` (k, 6); angle rows spanning a full turn wrap
        around. Returns ``(b, c(b))`` per start."""
        free = self._free_rows
        periodic = np.isin(free, ANGLE_ROWS) & (self._upper[free] - self._lower[free] >= _TWO_PI - COORDINATE_TOLERANCE)
        return minimize_bounded(lambda b: self._first_pose_squared_distances(b, target), starts, self._lower, self._upper, free, periodic)
