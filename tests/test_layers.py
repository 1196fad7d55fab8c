"""The package's layers hold: every module imports only from its own layer or below (docs/architecture.md,
"Package shape"), every package imports first in a fresh interpreter, and no module grows past
the size a reader can hold."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "sct_drake"

#: Bottom to top. A module's layer is the first entry whose name is the module or a package
#: prefix of it; every module of the package must have one.
LAYERS = {
    "geometry": ["sct_drake.errors", "sct_drake.faults", "sct_drake.settings", "sct_drake.so3", "sct_drake.bounded_newton", "sct_drake.tsr",
                 "sct_drake.interpolation", "sct_drake.constraints", "sct_drake.poses", "sct_drake.lapack", "sct_drake.schema",
                 "sct_drake.yaml_limits", "sct_drake.output"],
    "model": ["sct_drake.scenario", "sct_drake.actuators", "sct_drake.scene", "sct_drake.tasks", "sct_drake.meshes", "sct_drake.obstacles", "sct_drake.vendor_urdf"],
    "control": ["sct_drake.control"],
    "planning": ["sct_drake.planning"],
    "systems": ["sct_drake.systems"],
    "diagram": ["sct_drake.diagram", "sct_drake.visualization", "sct_drake.explanation", "sct_drake.replay"],
    "apps": ["sct_drake.simulation", "sct_drake.demo", "sct_drake.teleop", "sct_drake.live", "sct_drake.live_input", "sct_drake.experiments", "sct_drake.cli",
             "sct_drake.options", "sct_drake.__main__"],
}
LEVEL = {name: level for level, names in enumerate(LAYERS.values()) for name in names}
MAX_LINES = 450


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer_of(module: str) -> int | None:
    """The layer index of a module of the package (None for ``sct_drake`` itself)."""
    candidates = [name for name in LEVEL if module == name or module.startswith(name + ".")]
    return LEVEL[max(candidates, key=len)] if candidates else None


def imported_modules(source: str, module: str, *, is_package: bool = False) -> list[tuple[int, str]]:
    """(line, module) of every import of the package in the source of ``module``, at any depth
    (lazy imports inside functions too)."""
    tree = ast.parse(source)
    package = module if is_package else module.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the package
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            found.append((node.lineno, module))
            # ``from sct_drake import tasks`` imports the module sct_drake.tasks
            found += [(node.lineno, f"{module}.{alias.name}") for alias in node.names if f"{module}.{alias.name}" in LEVEL]
    return [(line, module) for line, module in found if module == "sct_drake" or module.startswith("sct_drake.")]


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_of_the_package_has_a_layer():
    unplaced = [_module_name(path) for path in MODULES if _module_name(path) != "sct_drake" and layer_of(_module_name(path)) is None]
    assert not unplaced, f"add these modules to a layer of tests/test_layers.py and docs/architecture.md: {unplaced}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: _module_name(p))
def test_a_module_imports_only_from_its_own_layer_or_below(path):
    module = _module_name(path)
    own = layer_of(module)
    if own is None:
        return
    upward = []
    for line, imported in imported_modules(path.read_text(), module, is_package=path.name == "__init__.py"):
        level = layer_of(imported)
        if level is not None and level > own:
            upward.append(f"line {line}: {imported} ({list(LAYERS)[level]})")
    assert not upward, f"{module} ({list(LAYERS)[own]}) imports from a higher layer: {upward}"


def test_the_layer_check_sees_lazy_relative_and_from_package_imports():
    source = "def f():\n    from ..planning import connect\n    from sct_drake import tasks\n    import sct_drake.systems.hand\n"
    imports = [module for _, module in imported_modules(source, "sct_drake.control.hand")]
    assert "sct_drake.planning" in imports and "sct_drake.tasks" in imports and "sct_drake.systems.hand" in imports
    assert layer_of("sct_drake.planning.connect") > layer_of("sct_drake.control.hand") > layer_of("sct_drake.tasks")


PACKAGES = sorted({_module_name(path) for path in MODULES if path.name == "__init__.py"} | {"sct_drake.cli", "sct_drake.diagram"})


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_imports_first_in_a_fresh_interpreter(package):
    result = subprocess.run([sys.executable, "-c", f"import {package}"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr.strip().splitlines()[-1:]


@pytest.mark.parametrize("order", [("sct_drake.planning", "sct_drake.systems"), ("sct_drake.systems", "sct_drake.planning")])
def test_planning_and_systems_import_in_either_order_with_their_reexports(order):
    code = f"import {order[0]}, {order[1]}; from sct_drake.planning import PlanningSubsystem; from sct_drake.systems import SharedControlStateMachine"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr.strip().splitlines()[-1:]


@pytest.mark.parametrize("path", MODULES, ids=lambda p: _module_name(p))
def test_no_module_is_longer_than_450_lines(path):
    lines = len(path.read_text().splitlines())
    assert lines <= MAX_LINES, f"{_module_name(path)} has {lines} lines; split it by job"
