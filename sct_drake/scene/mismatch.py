"""Model mismatch of the simulated world: the scenario's ``mismatch`` block.

The planner, the controller's dynamics model and the predictor's context never read it: it
changes only the simulated world that the ground truth runs in (``sct_drake.station.mismatch``
wires it into the diagram). A named ``level`` (:data:`LEVELS`: ``none``, ``moderate``,
``severe``) gives every parameter; any field set in the block overrides the level's value::

    mismatch: {level: moderate, seed: 7, coulomb_friction_nm: 1.0}

Drawn parameters are half-ranges of uniform draws (``U[-h, h]``; friction ``U[0, h]``) taken
per trial from ``seed`` (one independent stream per parameter, :func:`stream`), so a trial's
world is reproduced from its seed; the same seed at another level gives the same draws scaled
(common random numbers). Where each level's number comes from: :data:`SOURCES`.
(No postponed annotations: Drake's YAML loader reads the fields' types from the class.)
"""

import dataclasses
import math
import typing
from dataclasses import dataclass

import numpy as np

from sct_drake.scene.paths import ScenarioError

#: The parameters of a level, in the order of the block (units in the names).
PARAMETERS = (
    "mass_scale",  # relative half-range of each arm link's mass and inertia (the same factor for both)
    "com_shift_m",  # half-range of each arm link's centre-of-mass shift, per axis of the link frame
    "viscous_friction_nms",  # per arm joint, U[0, h] Nm s/rad added to the model's damping
    "coulomb_friction_nm",  # per arm joint, U[0, h] Nm of Coulomb friction
    "delay_periods",  # actuator delay, whole control periods (not drawn)
    "torque_noise_nm",  # standard deviation of white torque noise per arm joint, per control period
    "encoder_noise_rad",  # standard deviation of the arm joints' measured positions, per control period
    "object_position_mm",  # task objects' position error, per axis (free objects: x and y)
    "object_angle_deg",  # task objects' rotation error, per angle (free objects: yaw only)
    "furniture_height_mm",  # one height error of the furniture and what stands on it
    "contact_friction_scale",  # relative half-range of each collision geometry's friction coefficients
)

#: The named levels (Table I under mismatch); the numbers' sources are :data:`SOURCES`.
LEVELS = {
    "none": dict.fromkeys(PARAMETERS, 0.0),
    "moderate": {
        "mass_scale": 0.10,
        "com_shift_m": 0.01,
        "viscous_friction_nms": 0.2,
        "coulomb_friction_nm": 0.5,
        "delay_periods": 1,
        "torque_noise_nm": 0.1,
        "encoder_noise_rad": 1e-4,
        "object_position_mm": 5.0,
        "object_angle_deg": 3.0,
        "furniture_height_mm": 5.0,
        "contact_friction_scale": 0.2,
    },
    "severe": {
        "mass_scale": 0.20,
        "com_shift_m": 0.02,
        "viscous_friction_nms": 0.6,
        "coulomb_friction_nm": 1.3,
        "delay_periods": 3,
        "torque_noise_nm": 0.3,
        "encoder_noise_rad": 5e-4,
        "object_position_mm": 10.0,
        "object_angle_deg": 6.0,
        "furniture_height_mm": 10.0,
        "contact_friction_scale": 0.4,
    },
}

#: Where each parameter's numbers come from ("chosen" where no source fixes them).
SOURCES = {
    "mass_scale": "+-10 / +-20 %: the order by which CAD and datasheet link masses differ from identified ones "
    "(e.g. the Franka Panda's identification, Gaz et al., RA-L 4(4), 2019); the levels themselves chosen",
    "com_shift_m": "1 / 2 cm: chosen (a cable loom, a motor off its CAD position)",
    "viscous_friction_nms": "0.2 / 0.6 Nm s/rad: chosen, the order of identified viscous terms of geared joints; not from a datasheet",
    "coulomb_friction_nm": "0.5 / 1.3 Nm: the Panda's identified static friction offsets span about 0.1-1.3 Nm per joint "
    "(Gaz et al., RA-L 2019): moderate a typical joint, severe the largest",
    "delay_periods": "1 / 3 control periods: chosen (one bus cycle of a torque interface; three with a slow link)",
    "torque_noise_nm": "0.1 / 0.3 Nm: chosen (joint torque sensing and current ripple)",
    "encoder_noise_rad": "1e-4 / 5e-4 rad: chosen, well above a 20-bit encoder's step (6e-6 rad), for link-side "
    "elasticity that a motor-side encoder does not see",
    "object_position_mm": "+-5 / +-10 mm: typical RGB-D pose-estimation errors at arm's length (depth error about "
    "1 % of the range of consumer RGB-D cameras at 0.5-1 m); the issue's range",
    "object_angle_deg": "+-3 / +-6 deg: typical pose-estimation orientation errors; the issue's range, chosen",
    "furniture_height_mm": "+-5 / +-10 mm: chosen (a table 5 mm lower than the scene model says)",
    "contact_friction_scale": "+-20 / +-40 %: chosen (friction coefficients of everyday materials are known to about this)",
}

#: Parameters drawn per trial from their own streams (the seed's second entry).
STREAMS = {name: index + 1 for index, name in enumerate(PARAMETERS)}


@dataclass
class Mismatch:
    """The ``mismatch`` block: a level (``none``, ``moderate``, ``severe``), the seed of the draws,
    and any of :data:`PARAMETERS` overriding the level's value (null: the level's)."""

    level: str = "none"
    seed: int = 0
    mass_scale: typing.Optional[float] = None
    com_shift_m: typing.Optional[float] = None
    viscous_friction_nms: typing.Optional[float] = None
    coulomb_friction_nm: typing.Optional[float] = None
    delay_periods: typing.Optional[int] = None
    torque_noise_nm: typing.Optional[float] = None
    encoder_noise_rad: typing.Optional[float] = None
    object_position_mm: typing.Optional[float] = None
    object_angle_deg: typing.Optional[float] = None
    furniture_height_mm: typing.Optional[float] = None
    contact_friction_scale: typing.Optional[float] = None


#: Largest values accepted (beyond them the world is no longer the robot's).
LIMITS = {
    "mass_scale": 0.9,
    "com_shift_m": 0.1,
    "viscous_friction_nms": 50.0,
    "coulomb_friction_nm": 50.0,
    "delay_periods": 50,
    "torque_noise_nm": 50.0,
    "encoder_noise_rad": 0.1,
    "object_position_mm": 100.0,
    "object_angle_deg": 45.0,
    "furniture_height_mm": 100.0,
    "contact_friction_scale": 0.9,
}


def parameters(mismatch: Mismatch) -> dict:
    """The level's numbers with the block's overrides: ``{parameter: value}``."""
    values = dict(LEVELS[mismatch.level])
    for name in PARAMETERS:
        given = getattr(mismatch, name)
        if given is not None:
            values[name] = given
    values["delay_periods"] = int(values["delay_periods"])
    return values


def is_none(mismatch: Mismatch | None) -> bool:
    """Whether the block changes nothing (every parameter zero)."""
    return mismatch is None or not any(parameters(mismatch).values())


def validate_mismatch(mismatch: Mismatch, *, source: str, where: str = "mismatch") -> None:
    """:class:`ScenarioError` naming the field for an unknown level or a value out of range."""
    if mismatch.level not in LEVELS:
        raise ScenarioError(f"{source}: field '{where}.level': unknown level '{mismatch.level}' (levels: {', '.join(LEVELS)})")
    if not 0 <= int(mismatch.seed) < 2**63:
        raise ScenarioError(f"{source}: field '{where}.seed' must be >= 0, got {mismatch.seed}")
    for name in PARAMETERS:
        value = getattr(mismatch, name)
        if value is None:
            continue
        if not (math.isfinite(value) and 0 <= value <= LIMITS[name]):
            raise ScenarioError(f"{source}: field '{where}.{name}' must be in [0, {LIMITS[name]:g}], got {value}")


def stream(mismatch: Mismatch, name: str) -> np.random.Generator:
    """The random stream of parameter ``name`` for this block's seed (independent of the others)."""
    return np.random.default_rng([int(mismatch.seed), STREAMS[name]])


def described(mismatch: Mismatch) -> dict:
    """The block as the sweep's JSON reports it: the level, the values and how each is drawn."""
    values = parameters(mismatch)
    draws = {
        "mass_scale": f"per arm link, factor U[{1 - values['mass_scale']:g}, {1 + values['mass_scale']:g}] of mass and inertia",
        "com_shift_m": f"per arm link and axis, U[-{values['com_shift_m']:g}, {values['com_shift_m']:g}] m",
        "viscous_friction_nms": f"per arm joint, U[0, {values['viscous_friction_nms']:g}] Nm s/rad added",
        "coulomb_friction_nm": f"per arm joint, U[0, {values['coulomb_friction_nm']:g}] Nm",
        "delay_periods": f"{values['delay_periods']} control periods",
        "torque_noise_nm": f"N(0, {values['torque_noise_nm']:g}) Nm per joint and period",
        "encoder_noise_rad": f"N(0, {values['encoder_noise_rad']:g}) rad per joint and period",
        "object_position_mm": f"per axis U[-{values['object_position_mm']:g}, {values['object_position_mm']:g}] mm",
        "object_angle_deg": f"per angle U[-{values['object_angle_deg']:g}, {values['object_angle_deg']:g}] deg",
        "furniture_height_mm": f"U[-{values['furniture_height_mm']:g}, {values['furniture_height_mm']:g}] mm",
        "contact_friction_scale": f"per geometry, factor U[{1 - values['contact_friction_scale']:g}, {1 + values['contact_friction_scale']:g}]",
    }
    return {"level": mismatch.level, "parameters": values, "draws": draws, "sources": dict(SOURCES)}


def object_errors(scenario) -> dict:
    """``{object id: (dxyz m, drpy deg)}`` drawn for the scenario's objects: a task object (a class
    with a template) its perception error (a free one in x, y and yaw: it rests on its support),
    furniture and every free object the one furniture height error."""
    from sct_drake.scene import tasks

    mismatch = scenario.mismatch
    values = parameters(mismatch)
    position, angle = values["object_position_mm"] / 1000.0, values["object_angle_deg"]
    height = values["furniture_height_mm"] / 1000.0 * stream(mismatch, "furniture_height_mm").uniform(-1.0, 1.0)
    positions, angles = stream(mismatch, "object_position_mm"), stream(mismatch, "object_angle_deg")
    errors = {}
    for item in scenario.objects:
        dxyz, drpy = np.zeros(3), np.zeros(3)
        u_xyz, u_rpy = positions.uniform(-1.0, 1.0, 3), angles.uniform(-1.0, 1.0, 3)  # drawn for every object: ids keep their draws
        if tasks.template_for_class(item.object_class) is not None:
            dxyz = position * u_xyz * (np.array([1.0, 1.0, 1.0]) if item.fixed else np.array([1.0, 1.0, 0.0]))
            drpy = angle * u_rpy * (np.array([1.0, 1.0, 1.0]) if item.fixed else np.array([0.0, 0.0, 1.0]))
        if not item.fixed or tasks.template_for_class(item.object_class) is None:
            dxyz = dxyz + np.array([0.0, 0.0, height])
        errors[item.id] = (dxyz, drpy)
    return errors


def world_scenario(scenario):
    """The scenario of the simulated world: its objects where the mismatch puts them (the scenario
    itself when it moves none). The robot and everything else are the scenario's."""
    from sct_drake.geometry.poses import Pose

    if is_none(scenario.mismatch):
        return scenario
    errors = object_errors(scenario)
    if not any(np.any(dxyz) or np.any(drpy) for dxyz, drpy in errors.values()):
        return scenario
    objects = []
    for item in scenario.objects:
        dxyz, drpy = errors[item.id]
        pose = Pose([float(v) for v in np.add(item.pose.xyz, dxyz)], [float(v) for v in np.add(item.pose.rpy_deg, drpy)])
        objects.append(dataclasses.replace(item, pose=pose))
    copy = dataclasses.replace(scenario, objects=objects)
    copy.source = scenario.source
    return copy


def nominal(scenario):
    """The scenario without its mismatch block (what the planner and the predictor are built from)."""
    copy = dataclasses.replace(scenario, mismatch=Mismatch())
    copy.source = scenario.source
    return copy


def load_mismatch(text: str, *, source: str) -> Mismatch:
    """A mismatch block from YAML ``text`` (the block's fields; or a document with a ``mismatch``
    field): :class:`ScenarioError` naming ``source`` and the field on bad input."""
    from pydrake.common.yaml import yaml_load_typed

    from sct_drake.scene.schema import first_mismatch
    from sct_drake.scene.yaml_limits import UNPARSED, check_yaml_limits, load_plain

    check_yaml_limits(text, source=source, error=ScenarioError)
    document = load_plain(text, source=source, error=ScenarioError)
    child = None
    if isinstance(document, dict) and set(document) == {"mismatch"}:
        document, child = document["mismatch"], "mismatch"
    if document is UNPARSED or not isinstance(document, dict):
        raise ScenarioError(f"{source}: a mismatch block must be a mapping of its fields ({', '.join(('level', 'seed') + PARAMETERS)})")
    unknown = sorted(set(document) - {item.name for item in dataclasses.fields(Mismatch)})
    if unknown:
        raise ScenarioError(f"{source}: unknown field 'mismatch.{unknown[0]}' (fields: level, seed, {', '.join(PARAMETERS)})")
    problem = first_mismatch(Mismatch, document, "mismatch")
    if problem:
        raise ScenarioError(f"{source}: {problem}")
    mismatch = yaml_load_typed(schema=Mismatch, data=text, child_name=child) if child else yaml_load_typed(schema=Mismatch, data=text)
    validate_mismatch(mismatch, source=source)
    return mismatch
