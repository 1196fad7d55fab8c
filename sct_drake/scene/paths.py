"""Where a scenario's files are: the models and scenarios folders, ``package://`` URIs, scenario
names, and the limits of the numbers in a scenario; :class:`ScenarioError` for a mistake in one."""

from pathlib import Path

from sct_drake.errors import SctDrakeError

PACKAGE_ROOT = Path(__file__).resolve().parent.parent
REPOSITORY_ROOT = PACKAGE_ROOT.parent


def _data_dir(name: str) -> Path:
    """``models`` or ``diagrams``: the checkout's top-level folder when the package runs from a
    checkout (an editable install), else the copy that the wheel installs as package data."""
    checkout = REPOSITORY_ROOT / name
    if (REPOSITORY_ROOT / "pyproject.toml").is_file() and (REPOSITORY_ROOT / "models" / "package.xml").is_file():
        return checkout
    return PACKAGE_ROOT / "_data" / name


MODELS_DIR = _data_dir("models")
#: The shipped scenarios (and, in a checkout, the rendered diagram SVGs and the figures).
DIAGRAMS_DIR = _data_dir("diagrams")
MODELS_PACKAGE_NAME = "sct_drake_models"
DEFAULT_SCENARIO = "mug_table"
#: Positions in a scenario lie within this distance of the world origin (m).
MAX_POSITION_M = 100.0
#: Angles of a scenario's poses (``rpy_deg``) lie within this many degrees of zero: beyond it a
#: degree is below the rounding of the angle, so the orientation is noise.
MAX_ANGLE_DEG = 1e4


class ScenarioError(SctDrakeError):
    """A scenario (or a model file it names) is malformed; the message names file and field."""


def scenario_dir(source: str) -> Path:
    """The folder of the scenario file ``source`` (the working directory for an inline scenario)."""
    path = Path(source)
    return path.parent if path.is_file() else Path.cwd()


def package_dirs(scenario) -> dict[str, Path]:
    """The scenario's ``robot.packages`` with their directories resolved, and sct_drake_models."""
    dirs = {MODELS_PACKAGE_NAME: MODELS_DIR}
    for name, directory in scenario.robot.packages.items():
        path = Path(directory)
        dirs[name] = path if path.is_absolute() else scenario_dir(scenario.source) / path
    return dirs


def split_package_uri(uri: str) -> tuple[str, str] | None:
    """``(package name, path inside it)`` of a ``package://NAME/...`` URI, else None. A third
    slash (``package:///NAME/...``, as PAL's Talos files write their meshes) is read as the same."""
    if not uri.startswith("package://"):
        return None
    name, _, rest = uri[len("package://") :].lstrip("/").partition("/")
    return name, rest


def resolve_model_path(uri: str, *, source: str = "<scenario>", field_name: str = "model", packages: dict[str, Path] | None = None) -> Path:
    """The file behind a ``package://NAME/...`` URI (NAME: sct_drake_models or one of
    ``packages``) or a path (absolute, relative to the scenario file, or relative to ``models/``);
    raises unless it exists."""
    if not uri:
        raise ScenarioError(f"{source}: field '{field_name}' is empty")
    packages = dict(packages or {})
    packages.setdefault(MODELS_PACKAGE_NAME, MODELS_DIR)
    package = split_package_uri(uri)
    if package is not None:
        name, rest = package
        if name not in packages:
            raise ScenarioError(
                f"{source}: field '{field_name}': unknown package '{name}' in '{uri}' "
                f"(known: {', '.join(sorted(packages))}; add it to robot.packages)"
            )
        path = packages[name] / rest
    else:
        path = Path(uri)
        if not path.is_absolute():
            beside = scenario_dir(source) / path
            path = beside if beside.exists() else ((MODELS_DIR / path) if (MODELS_DIR / path).exists() else path)
    if not path.is_file():
        raise ScenarioError(f"{source}: field '{field_name}': model file not found: {uri}")
    return path


def _scenario_dirs() -> list[Path]:
    """Where scenario names are looked up, in order: ``./diagrams`` (the user's own), then the
    package's scenarios."""
    local = Path.cwd() / "diagrams"
    dirs = [local] if local.is_dir() and local.resolve() != DIAGRAMS_DIR.resolve() else []
    return dirs + [DIAGRAMS_DIR]


def scenario_path(name_or_path: str) -> Path:
    """A scenario file path, or the name of a file (without ``.yaml``) in ``./diagrams`` or among
    the package's scenarios."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml"):
        if path.is_dir():
            raise ScenarioError(f"{name_or_path}: is a directory, not a scenario file")
        if not path.is_file():
            raise ScenarioError(f"scenario file not found: {name_or_path}")
        return path
    for directory in _scenario_dirs():
        candidate = directory / f"{name_or_path}.yaml"
        if candidate.is_file():
            return candidate
    known = ", ".join(available_scenarios())
    raise ScenarioError(f"unknown scenario '{name_or_path}' (known: {known})")


def available_scenarios() -> list[str]:
    return sorted({p.stem for directory in _scenario_dirs() for p in directory.glob("*.yaml")})


def check_angles_deg(values, *, source: str, where: str) -> None:
    """:class:`ScenarioError` naming ``where`` when an angle (degrees) lies beyond MAX_ANGLE_DEG."""
    largest = max((abs(v) for v in values), default=0.0)
    if largest > MAX_ANGLE_DEG:
        raise ScenarioError(f"{source}: field '{where}' holds an angle of {largest:.3g} degrees (at most {MAX_ANGLE_DEG:g} in magnitude)")
