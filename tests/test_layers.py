"""The package's layers hold: every module imports only from its own layer or below (docs/architecture.md,
"Package shape"), every package imports first in a fresh interpreter, and no module grows past
the size a reader can hold."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "sct_drake"

#: Bottom to top: the package's folders, each a layer (and the few modules at its root). A
#: module's layer is that of the longest entry that is the module or a package prefix of it.
LAYERS = {
    "base": ["sct_drake.errors"],
    "geometry": ["sct_drake.geometry", "sct_drake.tsr"],
    "scene": ["sct_drake.scene"],
    "control": ["sct_drake.control"],
    "planning": ["sct_drake.planning"],
    "systems": ["sct_drake.systems"],
    "station": ["sct_drake.station"],
    "apps": ["sct_drake.apps", "sct_drake.experiments", "sct_drake.cli"],
}
#: The modules the package root may hold: the package, its errors, the command registry and the
#: TSR module under its contract name.
ROOT_MODULES = {"__init__.py", "errors.py", "cli.py", "tsr.py"}
LEVEL = {name: level for level, names in enumerate(LAYERS.values()) for name in names}
MAX_LINES = 450  # lines as ruff formats them (150 columns)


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
            # ``from sct_drake import tasks`` imports the module sct_drake.scene.tasks
            found += [
                (node.lineno, f"{module}.{alias.name}")
                for alias in node.names
                if (PACKAGE.parent / f"{module}.{alias.name}".replace(".", "/")).with_suffix(".py").exists()
                or (PACKAGE.parent / f"{module}.{alias.name}".replace(".", "/")).is_dir()
            ]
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


def test_the_layer_check_sees_lazy_relative_type_checking_and_from_package_imports():
    source = (
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from sct_drake.station import diagram\n"
        "def f():\n    from ..planning import connect\n    from sct_drake.scene import tasks\n    import sct_drake.systems.hand\n"
    )
    imports = [module for _, module in imported_modules(source, "sct_drake.control.hand")]
    assert {"sct_drake.planning", "sct_drake.scene.tasks", "sct_drake.systems.hand", "sct_drake.station.diagram"} <= set(imports)
    assert layer_of("sct_drake.planning.connect") > layer_of("sct_drake.control.hand") > layer_of("sct_drake.scene.tasks")


def test_the_package_root_holds_only_its_few_modules_and_the_layer_folders():
    modules = {path.name for path in PACKAGE.glob("*.py")}
    assert modules <= ROOT_MODULES, f"move these into the folder of their layer: {sorted(modules - ROOT_MODULES)}"
    folders = {path.name for path in PACKAGE.iterdir() if path.is_dir() and (path / "__init__.py").exists()}
    assert folders == {name.split(".")[1] for names in LAYERS.values() for name in names if "." in name and (PACKAGE / name.split(".")[1]).is_dir()}


def import_graph() -> dict[str, set[str]]:
    """{module: modules of the package it imports} over every import (lazy and TYPE_CHECKING ones
    too), each import taken to the module it names (a package's ``__init__`` for a package)."""
    known = {_module_name(path) for path in MODULES}
    graph = {}
    for path in MODULES:
        module = _module_name(path)
        targets = set()
        for _, imported in imported_modules(path.read_text(), module, is_package=path.name == "__init__.py"):
            while imported and imported not in known:
                imported = imported.rpartition(".")[0]
            if imported and imported != module:
                targets.add(imported)
        graph[module] = targets
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iteratively)."""
    index, low, on_stack, stack, found, counter = {}, {}, set(), [], [], [0]
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter[0]
                    counter[0] += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_no_circle_of_imports():
    """Packages re-export their modules (``from sct_drake.planning import PlanningSubsystem``), so
    an ``__init__`` is left out of the graph: a circle through it is no circle of the code."""
    graph = {
        module: {t for t in targets if not (PACKAGE.parent / t.replace(".", "/")).is_dir()}
        for module, targets in import_graph().items()
        if not (PACKAGE.parent / module.replace(".", "/")).is_dir()
    }
    assert cycles(graph) == []


def test_the_circle_check_finds_a_circle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


PACKAGES = sorted(
    {_module_name(path) for path in MODULES if path.name == "__init__.py"} | {"sct_drake.cli", "sct_drake.station.diagram", "sct_drake.tsr"}
)


@pytest.mark.slow
@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_imports_first_in_a_fresh_interpreter(package):
    result = subprocess.run([sys.executable, "-c", f"import {package}"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr.strip().splitlines()[-1:]


@pytest.mark.slow
@pytest.mark.parametrize("order", [("sct_drake.planning", "sct_drake.systems"), ("sct_drake.systems", "sct_drake.planning")])
def test_planning_and_systems_import_in_either_order_with_their_reexports(order):
    code = f"import {order[0]}, {order[1]}; from sct_drake.planning import PlanningSubsystem; from sct_drake.systems import SharedControlStateMachine"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr.strip().splitlines()[-1:]


@pytest.mark.parametrize("path", MODULES, ids=lambda p: _module_name(p))
def test_no_module_is_longer_than_500_lines(path):
    lines = len(path.read_text().splitlines())
    assert lines <= MAX_LINES, f"{_module_name(path)} has {lines} lines; split it by job"
