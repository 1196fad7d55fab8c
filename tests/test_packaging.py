"""The package installs as a library: the wheel carries the models, the scenarios and the task
templates, and an installed copy works from any directory; scenario names resolve from ./diagrams
before the package's own."""

import json
import subprocess
import sys
import venv
from pathlib import Path

import pydrake
import pytest
import tomllib

from sct_drake.scene import scenario as scenario_module

ROOT = Path(__file__).resolve().parent.parent


def test_every_package_and_model_folder_is_listed_in_pyproject():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {
        ".".join(p.relative_to(ROOT).parts)
        for p in (ROOT / "sct_drake").rglob("*")
        if p.is_dir() and "__pycache__" not in p.parts and not p.name.startswith(".")
    } | {"sct_drake"}
    # The models' folders ship as data packages (setuptools ignores a folder it is not told of).
    found |= {"sct_drake._data.models." + p.name for p in (ROOT / "models").iterdir() if p.is_dir() and not p.name.startswith((".", "_"))}
    assert found <= listed, f"add to [tool.setuptools] packages: {sorted(found - listed)}"


def test_a_scenario_in_the_working_directory_diagrams_wins_over_the_shipped_one(tmp_path, monkeypatch):
    (tmp_path / "diagrams").mkdir()
    text = (scenario_module.DIAGRAMS_DIR / "mug_table.yaml").read_text().replace("time_step: 0.004", "time_step: 0.002")
    (tmp_path / "diagrams" / "mug_table.yaml").write_text(text)
    (tmp_path / "diagrams" / "my_scene.yaml").write_text(text)
    monkeypatch.chdir(tmp_path)
    assert scenario_module.scenario_path("mug_table") == tmp_path / "diagrams" / "mug_table.yaml"
    assert scenario_module.load_scenario("mug_table").plant_config.time_step == 0.002
    assert {"my_scene", "drawer_v"} <= set(scenario_module.available_scenarios())


@pytest.mark.slow
def test_the_built_wheel_installed_in_a_fresh_environment_checks_mug_table_from_any_directory(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels), str(ROOT)], check=True, capture_output=True, timeout=300
    )
    wheel = next(wheels.glob("sct_drake-*.whl"))
    env_dir = tmp_path / "env"
    venv.create(env_dir, with_pip=True)
    python = env_dir / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)], check=True, capture_output=True, timeout=300)
    # The dependencies (drake, numpy) come from this environment's site-packages, added last to
    # the path: no copy of sct_drake is there (it is installed editable, through a finder that a
    # path entry does not run), so the fresh environment runs the wheel's copy.
    site = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], check=True, capture_output=True, text=True
    ).stdout.strip()
    Path(site, "dependencies.pth").write_text(str(Path(pydrake.__file__).resolve().parent.parent) + "\n")
    where = tmp_path / "elsewhere"
    where.mkdir()
    result = subprocess.run(
        [str(env_dir / "bin" / "sct-drake"), "check", "mug_table", "--json"], cwd=where, capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads(result.stdout)
    assert report["feasible"] is True and report["refined_bounds"] is not None
    located = subprocess.run(
        [str(python), "-c", "import sct_drake, sct_drake.scene.scenario as s; print(sct_drake.__file__); print(s.MODELS_DIR)"],
        cwd=where,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split()
    assert str(env_dir) in located[0] and located[1].endswith("sct_drake/_data/models")


def test_diagram_without_graphviz_writes_the_dot_source_and_says_how_to_render_it(tmp_path, monkeypatch, capsys):
    import shutil

    from sct_drake.cli import main

    real_which = shutil.which
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: None if name == "dot" else real_which(name, *a, **k))
    assert main(["diagram", "mug_table", "--out", str(tmp_path / "mug.svg")]) == 0
    assert "digraph" in (tmp_path / "mug.dot").read_text() and not (tmp_path / "mug.svg").exists()
    out = capsys.readouterr().out
    assert "apt-get install graphviz" in out and f"dot -Tsvg {tmp_path / 'mug.dot'}" in out
