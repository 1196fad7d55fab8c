"""A reachability map of the arm (paper sec. VI-D: "we intend to decrease these
times by exploiting reachability maps").

Two parts: :class:`ReachShell`, a proved position-only outer bound of where the tool centre point
can be (the only part that may make the planner refuse anything), and a sampled capability map
(Zacharias et al.) of positions and approach directions reached, which proves nothing by a missing
bin (:class:`ReachabilityMap`). Both are in the robot's base frame; :func:`load_or_build` caches maps.
The shell's proof and the map's bins: docs/design-notes.md.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sct_drake.planning.arm_reach import chain_reach, joint_box
from sct_drake.scene.meshes import cache_dir
from sct_drake.scene.scenario import package_dirs, resolve_model_path

#: Bumped when the file layout or the construction changes (part of the cache key).
MAP_VERSION = 1
#: Most grid points of the shell (the slack grows instead where more joints move the shoulder).
MAX_SHELL_POINTS = 1 << 16
#: Points of the shell's coarse level (its first test, decisive for most queries).
COARSE_SHELL_POINTS = 64


@dataclass(frozen=True)
class ReachabilitySettings:
    """How a map is built (all part of its cache key)."""

    samples: int = 1_000_000
    voxel_m: float = 0.05
    direction_bins: int = 32
    seed: int = 0
    shell_slack_m: float = 5e-4

    def __post_init__(self):
        if self.samples < 1 or self.direction_bins < 1 or self.direction_bins > 64:
            raise ValueError("samples must be >= 1 and direction_bins in 1..64")
        if not (self.voxel_m > 0 and self.shell_slack_m > 0):
            raise ValueError("voxel_m and shell_slack_m must be positive")


def _base_pose(handles, context):
    plant = handles.plant
    return plant.GetFrameByName(handles.scenario.robot.base_frame, handles.robot).CalcPoseInWorld(context)


class ReachShell:
    """The proved outer bound of the TCP's positions (docs/design-notes.md), in the base frame."""

    def __init__(self, centres: np.ndarray, slack: float, reach: float, *, enabled: bool = True):
        self.centres = np.asarray(centres, dtype=float).reshape(-1, 3)
        self.slack = float(slack)
        self.reach = float(reach)
        self.enabled = bool(enabled) and len(self.centres) > 0
        step = max(1, len(self.centres) // COARSE_SHELL_POINTS)
        self._coarse = self.centres[::step]
        # Every centre lies within this of a coarse one: min over the coarse ones less it is at most
        # the min over all (the triangle inequality), the coarse level's proof of "beyond".
        self._coarse_slack = 0.0
        for chunk in range(0, len(self.centres), 4096):
            gaps = np.linalg.norm(self.centres[chunk : chunk + 4096, None, :] - self._coarse[None, :, :], axis=2).min(axis=1)
            self._coarse_slack = max(self._coarse_slack, float(gaps.max()))
        # And all lie within ``spread`` of their mean: the first test, a single distance.
        self.middle = self.centres.mean(axis=0) if len(self.centres) else np.zeros(3)
        self._witness = self.centres[0] if len(self.centres) else np.zeros(3)
        self.spread = float(np.linalg.norm(self.centres - self.middle, axis=1).max()) if len(self.centres) else 0.0

    @classmethod
    def from_model(cls, handles, slack_target: float) -> "ReachShell":
        """The shell of a robot (a fresh context: the plant's default positions elsewhere)."""
        plant = handles.plant
        context = plant.CreateDefaultContext()
        joints = handles.arm_joints
        if any(joint.type_name() != "revolute" for joint in joints):
            return cls(np.zeros((0, 3)), 0.0, chain_reach(handles), enabled=False)
        shoulder = joints.index(handles.shoulder_joint)
        X_BW = _base_pose(handles, context).inverse()
        origin = lambda joint: joint.frame_on_child().CalcPoseInWorld(context).translation()  # noqa: E731
        points = [origin(joint) for joint in joints[: shoulder + 1]]
        # r_i: the axis of joint i from the next joint's origin, then the chain on to the shoulder.
        rates = []
        for i, joint in enumerate(joints[:shoulder]):
            axis = joint.frame_on_child().CalcPoseInWorld(context).rotation() @ joint.revolute_axis()
            offset = points[i + 1] - points[i]
            chain = sum(float(np.linalg.norm(points[k + 1] - points[k])) for k in range(i + 1, shoulder))
            rates.append(float(np.linalg.norm(np.cross(offset, axis))) + chain)
        lower, upper = joint_box(handles)
        moving = [i for i, rate in enumerate(rates) if rate > 1e-12]
        counts = {i: max(1, math.ceil(len(moving) * rates[i] * (upper[i] - lower[i]) / (2.0 * slack_target))) for i in moving}
        while np.prod([counts[i] for i in moving] or [1]) > MAX_SHELL_POINTS:
            counts = {i: max(1, n // 2) for i, n in counts.items()}
        slack = sum(rates[i] * (upper[i] - lower[i]) / counts[i] / 2.0 for i in moving)
        grids = [lower[i] + (np.arange(counts[i]) + 0.5) * (upper[i] - lower[i]) / counts[i] for i in moving]
        values = np.array(np.meshgrid(*grids, indexing="ij")).reshape(len(moving), -1).T if moving else np.zeros((1, 0))
        arm = handles.arm_position_indices
        centres = []
        q = plant.GetDefaultPositions()
        for row in values:
            q[arm[moving]] = row
            plant.SetPositions(context, q)
            centres.append(X_BW @ origin(handles.shoulder_joint))
        return cls(np.array(centres), slack, chain_reach(handles))

    def beyond(self, p_B: np.ndarray, tolerance: float) -> float | None:
        """How far (m) the base-frame position ``p_B`` lies beyond the TCP's reach, if farther than
        ``tolerance``; None where a configuration may bring the TCP within ``tolerance`` of it."""
        if not self.enabled:
            return None
        threshold = self.reach + self.slack + tolerance
        x, y, z = (p_B - self._witness).tolist()  # the centre that answered the last query: nearby queries follow
        if x * x + y * y + z * z <= threshold * threshold:
            return None
        squared = ((self._coarse - p_B) ** 2).sum(axis=1)
        nearest = int(squared.argmin())
        coarse = float(np.sqrt(squared[nearest]))
        if coarse - self._coarse_slack > threshold:  # beyond even from the coarse level: beyond every centre
            return coarse - self._coarse_slack - self.reach - self.slack
        if coarse <= threshold:  # within from a centre itself: not beyond
            self._witness = self._coarse[nearest]
            return None
        squared = ((self.centres - p_B) ** 2).sum(axis=1)
        nearest = int(squared.argmin())
        distance = float(np.sqrt(squared[nearest]))
        if distance > threshold:
            return distance - self.reach - self.slack
        self._witness = self.centres[nearest]
        return None


def _directions(count: int) -> np.ndarray:
    """``count`` unit vectors spread over the sphere (the Fibonacci lattice), (count, 3)."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    azimuth = math.pi * (3.0 - math.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(azimuth), r * np.sin(azimuth), z])


class ReachabilityMap:
    """A robot's shell and capability map (docs/design-notes.md); queries take poses in the world of
    the planning model it was made for (:meth:`place`)."""

    def __init__(
        self, shell: ReachShell, *, origin, voxel_m: float, shape, counts, masks, seed_keys, seed_configurations, directions: np.ndarray, meta: dict
    ):
        self.shell = shell
        self.origin = np.asarray(origin, dtype=float)
        self.voxel_m = float(voxel_m)
        self.shape = tuple(int(n) for n in shape)
        self.counts = np.asarray(counts)
        self.masks = np.asarray(masks, dtype=np.uint64)
        self.seed_keys = np.asarray(seed_keys, dtype=np.int64)
        self.seed_configurations = np.asarray(seed_configurations)
        self.directions = np.asarray(directions, dtype=float)
        self.meta = dict(meta)
        self.R_BW, self.p_BW = np.eye(3), np.zeros(3)  # the world of the model it is placed in
        self._middle_W = shell.middle
        self._strides = (self.shape[1] * self.shape[2], self.shape[2], 1)

    # -- the world it is used in ---------------------------------------------------------------
    def place(self, handles) -> "ReachabilityMap":
        """Queries from now on take poses in the world of ``handles``' plant (its base's pose)."""
        X_WB = _base_pose(handles, handles.plant.CreateDefaultContext())
        X_BW = X_WB.inverse()
        self.R_BW, self.p_BW = X_BW.rotation().matrix(), X_BW.translation()
        self._middle_W = X_WB @ self.shell.middle
        return self

    def to_base(self, p_W: np.ndarray) -> np.ndarray:
        return self.R_BW @ np.asarray(p_W, dtype=float) + self.p_BW

    # -- queries ----------------------------------------------------------------------------------
    def beyond_reach(self, p_W: np.ndarray, tolerance: float) -> float | None:
        """:meth:`ReachShell.beyond` of a world position: the proved refusal. Most positions are
        within reach of every shoulder place: one distance (to the places' mean, plus their
        spread) says so without the rest."""
        shell = self.shell
        if not shell.enabled:
            return None
        x, y, z = (np.asarray(p_W, dtype=float) - self._middle_W).tolist()
        if math.sqrt(x * x + y * y + z * z) + shell.spread <= shell.reach + shell.slack + tolerance:
            return None
        return shell.beyond(self.to_base(p_W), tolerance)

    def _voxel(self, p_B: np.ndarray) -> int | None:
        flat = 0
        for value, low, size, stride in zip(p_B.tolist(), self.origin.tolist(), self.shape, self._strides):
            index = math.floor((value - low) / self.voxel_m)
            if not 0 <= index < size:
                return None
            flat += index * stride
        return flat

    def _bin(self, z_B: np.ndarray) -> int:
        return int((self.directions @ z_B).argmax())

    def reached(self, X_WE) -> bool:
        """Whether a sampled configuration put the TCP in this pose's voxel with its approach
        direction's bin (True proves reachability to the bin's resolution; False proves nothing)."""
        p_B = self.to_base(X_WE.translation())
        voxel = self._voxel(p_B)
        if voxel is None:
            return False
        z_B = self.R_BW @ X_WE.rotation().matrix()[:, 2]
        return bool((int(self.masks[voxel]) >> self._bin(z_B)) & 1)

    def reachability(self, p_W: np.ndarray) -> float:
        """The share of approach directions reached in the voxel of a world position (0 outside)."""
        voxel = self._voxel(self.to_base(p_W))
        return 0.0 if voxel is None else bin(int(self.masks[voxel])).count("1") / len(self.directions)

    def seed(self, X_WE) -> np.ndarray | None:
        """The arm configuration of a sample that reached this pose's voxel and direction bin, or None."""
        p_B = self.to_base(X_WE.translation())
        voxel = self._voxel(p_B)
        if voxel is None:
            return None
        key = voxel * len(self.directions) + self._bin(self.R_BW @ X_WE.rotation().matrix()[:, 2])
        at = int(np.searchsorted(self.seed_keys, key))
        if at < len(self.seed_keys) and self.seed_keys[at] == key:
            return self.seed_configurations[at].astype(float)
        return None

    # -- building and files -----------------------------------------------------------------------
    @classmethod
    def build(cls, handles, settings: ReachabilitySettings | None = None, *, progress=None) -> "ReachabilityMap":
        """Samples the map (``progress(done, total)`` every few per cent) and computes the shell."""
        settings = settings or ReachabilitySettings()
        started = time.perf_counter()
        plant = handles.plant
        context = plant.CreateDefaultContext()
        X_BW = _base_pose(handles, context).inverse()
        R_BW, p_BW = X_BW.rotation().matrix(), X_BW.translation()
        lower, upper = joint_box(handles)
        rng = np.random.default_rng(settings.seed)
        arm, frame, world = handles.arm_position_indices, handles.end_effector_frame, plant.world_frame()
        q = plant.GetDefaultPositions()
        configurations = rng.uniform(lower, upper, size=(settings.samples, len(arm)))
        positions = np.empty((settings.samples, 3))
        approach = np.empty((settings.samples, 3))
        report_every = max(1, settings.samples // 50)
        for k, row in enumerate(configurations):
            q[arm] = row
            plant.SetPositions(context, q)
            X = plant.CalcRelativeTransform(context, world, frame)
            positions[k] = R_BW @ X.translation() + p_BW
            approach[k] = R_BW @ X.rotation().matrix()[:, 2]
            if progress is not None and (k + 1) % report_every == 0:
                progress(k + 1, settings.samples)
        voxel = settings.voxel_m
        origin = np.floor(positions.min(axis=0) / voxel) * voxel - voxel
        shape = tuple(int(n) for n in np.floor((positions.max(axis=0) - origin) / voxel).astype(int) + 2)
        flat = np.ravel_multi_index(tuple(np.floor((positions - origin) / voxel).astype(int).T), shape)
        directions = _directions(settings.direction_bins)
        bins = np.argmax(approach @ directions.T, axis=1)
        counts = np.bincount(flat, minlength=int(np.prod(shape))).astype(np.uint32)
        masks = np.zeros(int(np.prod(shape)), dtype=np.uint64)
        np.bitwise_or.at(masks, flat, np.left_shift(np.uint64(1), bins.astype(np.uint64)))
        keys, first = np.unique(flat.astype(np.int64) * settings.direction_bins + bins, return_index=True)
        shell = ReachShell.from_model(handles, settings.shell_slack_m)
        meta = {
            "version": MAP_VERSION,
            "settings": dataclasses.asdict(settings),
            "key": map_key(handles, settings),
            "robot_model": str(handles.scenario.robot.model),
            "build_time_s": time.perf_counter() - started,
            "reached_voxels": int((counts > 0).sum()),
        }
        return cls(
            shell,
            origin=origin,
            voxel_m=voxel,
            shape=shape,
            counts=counts,
            masks=masks,
            seed_keys=keys,
            seed_configurations=configurations[first].astype(np.float32),
            directions=directions,
            meta=meta,
        ).place(handles)

    def save(self, path: Path) -> int:
        """Writes the map to ``path`` (.npz); returns its size in bytes."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary = path.with_suffix(".partial.npz")
        np.savez_compressed(
            temporary,
            origin=self.origin,
            shape=np.array(self.shape),
            counts=self.counts,
            masks=self.masks,
            seed_keys=self.seed_keys,
            seed_configurations=self.seed_configurations,
            directions=self.directions,
            shell_centres=self.shell.centres,
            shell=np.array([self.shell.slack, self.shell.reach, float(self.shell.enabled)]),
            voxel=np.array([self.voxel_m]),
            meta=np.array(json.dumps(self.meta)),
        )
        temporary.replace(path)  # whole or not at all
        return path.stat().st_size

    @classmethod
    def load(cls, path: Path) -> "ReachabilityMap":
        with np.load(path, allow_pickle=False) as data:
            slack, reach, enabled = data["shell"].tolist()
            shell = ReachShell(data["shell_centres"], slack, reach, enabled=bool(enabled))
            return cls(
                shell,
                origin=data["origin"],
                voxel_m=float(data["voxel"][0]),
                shape=data["shape"],
                counts=data["counts"],
                masks=data["masks"],
                seed_keys=data["seed_keys"],
                seed_configurations=data["seed_configurations"],
                directions=data["directions"],
                meta=json.loads(str(data["meta"])),
            )


def kinematic_description(handles) -> dict:
    """What the map depends on: per arm joint its type, axis, limits and the pose of its frames in
    their bodies; the TCP's pose from the last joint's frame (the arm at zero); the shoulder's
    and the base's names (rounded to 1e-12)."""
    rounded = lambda values: [round(float(v), 12) + 0.0 for v in np.ravel(values)]  # noqa: E731 (+ 0.0: no -0.0)
    joints = []
    for joint in handles.arm_joints:
        entry = {
            "name": joint.name(),
            "type": joint.type_name(),
            "lower": rounded(joint.position_lower_limits()),
            "upper": rounded(joint.position_upper_limits()),
            "parent": rounded(joint.frame_on_parent().GetFixedPoseInBodyFrame().GetAsMatrix34()),
            "child": rounded(joint.frame_on_child().GetFixedPoseInBodyFrame().GetAsMatrix34()),
        }
        if joint.type_name() == "revolute":
            entry["axis"] = rounded(joint.revolute_axis())
        joints.append(entry)
    context = handles.plant.CreateDefaultContext()  # the arm at zero, whatever the scenario's start
    q = handles.plant.GetPositions(context)
    q[handles.arm_position_indices] = 0.0
    handles.plant.SetPositions(context, q)
    last = handles.arm_joints[-1].frame_on_child()
    X_last_tcp = handles.plant.CalcRelativeTransform(context, last, handles.end_effector_frame)
    return {
        "joints": joints,
        "tcp_from_last_joint": rounded(X_last_tcp.GetAsMatrix34()),
        "shoulder": handles.shoulder_joint.name(),
        "base_frame": handles.scenario.robot.base_frame,
    }


def map_key(handles, settings: ReachabilitySettings) -> str:
    """The cache key: sha256 of the kinematic description, the model file's bytes and the settings."""
    digest = hashlib.sha256()
    digest.update(
        json.dumps(
            {"version": MAP_VERSION, "kinematics": kinematic_description(handles), "settings": dataclasses.asdict(settings)}, sort_keys=True
        ).encode()
    )
    try:
        scenario = handles.scenario
        digest.update(resolve_model_path(scenario.robot.model, source=scenario.source, packages=package_dirs(scenario)).read_bytes())
    except (OSError, ValueError):  # pragma: no cover - a model that is not a file: the kinematics decide alone
        pass
    return digest.hexdigest()[:32]


def cache_path(handles, settings: ReachabilitySettings | None = None) -> Path:
    return cache_dir() / "reachability" / f"{map_key(handles, settings or ReachabilitySettings())}.npz"


def load_or_build(handles, settings: ReachabilitySettings | None = None, *, rebuild: bool = False, progress=None):
    """(the map, its file, whether it was loaded from the cache, its size in bytes)."""
    settings = settings or ReachabilitySettings()
    path = cache_path(handles, settings)
    if path.is_file() and not rebuild:
        try:
            return ReachabilityMap.load(path).place(handles), path, True, path.stat().st_size
        except (OSError, ValueError, KeyError):  # a damaged file is built again
            pass
    reach_map = ReachabilityMap.build(handles, settings, progress=progress)
    return reach_map, path, False, reach_map.save(path)


def cached_map(handles, settings: ReachabilitySettings | None = None) -> ReachabilityMap | None:
    """The map of this robot if the cache holds it (never builds), placed in ``handles``' world."""
    path = cache_path(handles, settings)
    if not path.is_file():
        return None
    try:
        return ReachabilityMap.load(path).place(handles)
    except (OSError, ValueError, KeyError):
        return None


_SHELLS: dict[str, ReachShell] = {}


def shell_only(handles, settings: ReachabilitySettings | None = None) -> ReachabilityMap:
    """A map with the shell alone (no samples: :meth:`ReachabilityMap.reached` says False, and
    :meth:`ReachabilityMap.seed` None), computed in some 40 ms and remembered per robot."""
    settings = settings or ReachabilitySettings()
    key = map_key(handles, settings)
    if key not in _SHELLS:
        _SHELLS[key] = ReachShell.from_model(handles, settings.shell_slack_m)
    directions = _directions(settings.direction_bins)
    return ReachabilityMap(
        _SHELLS[key],
        origin=np.zeros(3),
        voxel_m=settings.voxel_m,
        shape=(1, 1, 1),
        counts=np.zeros(1, np.uint32),
        masks=np.zeros(1, np.uint64),
        seed_keys=np.zeros(0, np.int64),
        seed_configurations=np.zeros((0, len(handles.arm_joints))),
        directions=directions,
        meta={"version": MAP_VERSION, "key": key, "shell_only": True},
    ).place(handles)


def planner_map(handles) -> ReachabilityMap:
    """What a planner uses: the robot's shell (:func:`shell_only`), the only part that refuses
    anything. It is the shell the cached map holds, computed instead of read: the sampled part (13
    MB for a million samples) would cost every planner a load and change none of its answers; it
    serves ``sct-drake reachability`` and the start-pose IK's last seed (``planning.ik``)."""
    return shell_only(handles)
