"""The notebooks in ``notebooks/`` run top to bottom, headless, and are committed without outputs.

Each notebook is executed with nbclient in a kernel of the interpreter running the tests, with
``SCT_DRAKE_NOTEBOOK_QUICK=1`` (the notebooks shrink their loops) and ``MPLBACKEND=Agg``, in a
temporary working directory that is also ``TMPDIR`` (for the files they write). Besides "no cell
raised", every notebook must print what it is about (``EXPECTED_OUTPUT``), show its scene inline
(``EXPECTED_HTML``: a ``Meshcat.StaticHtml()`` page in an iframe), and its matplotlib
figures must render (under Agg ``plt.show()`` shows nothing, so the test appends a cell that draws
every open figure and counts them).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOKS_DIR.glob("*.ipynb"))
KERNEL_NAME = "python3"
CELL_TIMEOUT_S = 600

#: Text that each notebook's outputs must contain (all of it).
EXPECTED_OUTPUT = {
    "01_task_space_regions": ["eqs. (4), (8) hold: True", "b_entry =", "Meshcat:", "forward the port"],
    "02_feasibility_checks": [
        "feasible False",
        "failed step A1",
        "shelf::sideboard",
        "task 'container': feasible True",
        "StaticHtml:",
        "in words: A1: the hand's finger would hit the shelf's sideboard",
    ],
    "03_constraint_refinement": ["refined [", "of the refined region's connect", "Meshcat:"],
    "04_shared_control_simulation": [
        "success True",
        "states: approach > pre_grasp > grasp > close_hand > lift",
        "realtime factor",
        "replay:",
        "Meshcat:",
    ],
    "05_evaluation": ["Table II", "Table I", "confusion:", "ours (mug)", "image/png"],  # the sweeps' PNGs
}

#: Text that each notebook's HTML outputs must contain: the scene inline (a StaticHtml page in an
#: iframe, self-contained), with its captions where the notebook explains a run.
EXPECTED_HTML = {
    "01_task_space_regions": ["<iframe srcdoc="],
    "02_feasibility_checks": ["<iframe srcdoc=", "sct-drake-explanation"],
    "03_constraint_refinement": ["<iframe srcdoc="],
    "04_shared_control_simulation": ["<iframe srcdoc=", "sct-drake-explanation"],
}

#: How many matplotlib figures each notebook leaves open (and the appended cell renders).
EXPECTED_FIGURES = {"01_task_space_regions": 1, "03_constraint_refinement": 1, "04_shared_control_simulation": 1}

RENDER_FIGURES = """\
import matplotlib.pyplot as _plt
for _number in _plt.get_fignums():
    _plt.figure(_number).canvas.draw()
print(f"rendered {len(_plt.get_fignums())} figures")"""


def _is_this_interpreter(argv0: str) -> bool:
    # jupyter_client replaces a bare "python" (or pythonX, pythonX.Y) with sys.executable.
    bare = {"python", f"python{sys.version_info[0]}", f"python{sys.version_info[0]}.{sys.version_info[1]}"}
    if argv0 in bare:
        return True
    # Not resolved: a venv's python is a symlink to the base interpreter, which lacks the venv's packages.
    return os.path.abspath(argv0) == os.path.abspath(sys.executable)


@pytest.fixture(scope="session")
def kernel_path(tmp_path_factory) -> str | None:
    """A JUPYTER_PATH entry with a ``python3`` kernelspec of this interpreter, or None when the one
    that jupyter_client finds already runs it."""
    from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel

    try:
        spec = KernelSpecManager().get_kernel_spec(KERNEL_NAME)
        if spec.argv and _is_this_interpreter(spec.argv[0]):
            return None
    except NoSuchKernel:
        pass
    from ipykernel.kernelspec import install

    prefix = tmp_path_factory.mktemp("jupyter_prefix")
    install(kernel_name=KERNEL_NAME, prefix=str(prefix))  # argv[0] = sys.executable
    return str(prefix / "share" / "jupyter")


def _outputs_text(nb) -> str:
    """Everything a notebook's code cells put out: streams, text/plain results, MIME types of rich output."""
    parts = []
    for cell in nb.cells:
        for output in cell.get("outputs", []):
            if output["output_type"] == "stream":
                parts.append(output["text"])
            elif output["output_type"] in ("execute_result", "display_data"):
                data = output.get("data", {})
                parts.extend(data.keys())
                parts.append(data.get("text/plain", ""))
            elif output["output_type"] == "error":
                parts.append("\n".join(output.get("traceback", [])))
    return "\n".join(parts)


def test_there_are_notebooks():
    assert {path.stem for path in NOTEBOOKS} == set(EXPECTED_OUTPUT)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.stem)
def test_notebook_outputs_are_cleared_and_every_cell_has_an_id(path):
    raw = json.loads(path.read_text())
    missing = [index for index, cell in enumerate(raw["cells"]) if "id" not in cell]
    assert not missing, f"{path.name}: cells {missing} have no id (nbformat 4.5 requires one; future nbformat refuses the file)"
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    assert nb.metadata.get("kernelspec", {}).get("name") == KERNEL_NAME
    for index, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{path.name} cell {index} has outputs; clear them before committing"
            assert cell.execution_count is None, f"{path.name} cell {index} has an execution count"


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.stem)
def test_notebook_runs(path, tmp_path, monkeypatch, kernel_path):
    monkeypatch.setenv("SCT_DRAKE_NOTEBOOK_QUICK", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # the notebooks' tempfile.mkdtemp() outputs land here
    if kernel_path is not None:
        monkeypatch.setenv("JUPYTER_PATH", os.pathsep.join(filter(None, [kernel_path, os.environ.get("JUPYTER_PATH")])))
    nb = nbformat.read(path, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell(RENDER_FIGURES))
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name=KERNEL_NAME, resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError, naming the cell, if a cell raises
    errors = [output for cell in nb.cells for output in cell.get("outputs", []) if output["output_type"] == "error"]
    assert errors == []
    text = _outputs_text(nb)
    for expected in EXPECTED_OUTPUT[path.stem]:
        assert expected in text, f"{path.name}: '{expected}' not in the outputs"
    html = "\n".join(
        output.get("data", {}).get("text/html", "")
        for cell in nb.cells
        for output in cell.get("outputs", [])
        if output["output_type"] in ("execute_result", "display_data")
    )
    for expected in EXPECTED_HTML.get(path.stem, []):
        assert expected in html, f"{path.name}: '{expected}' not in the HTML outputs"
    assert f"rendered {EXPECTED_FIGURES.get(path.stem, 0)} figures" in text


def test_the_rendered_notebook_in_docs_holds_every_markdown_and_code_cell_of_the_notebook():
    notebook = NOTEBOOKS_DIR / "01_task_space_regions.ipynb"
    rendered = (notebook.parent.parent / "docs" / "notebooks" / "01_task_space_regions.md").read_text()
    nb = nbformat.read(notebook, as_version=4)
    for cell in nb.cells:
        assert cell.source in rendered, (
            f"docs/notebooks/01_task_space_regions.md is out of date: re-run tests/render_notebook.py ({cell.source[:60]!r})"
        )
    assert "![figure 1](01_task_space_regions_figure_1.png)" in rendered
    assert (notebook.parent.parent / "docs" / "notebooks" / "01_task_space_regions_figure_1.png").is_file()


@pytest.mark.slow
def test_render_notebook_writes_the_cells_their_text_outputs_and_the_figures(tmp_path, monkeypatch, kernel_path):
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from render_notebook import render

    monkeypatch.setenv("SCT_DRAKE_NOTEBOOK_QUICK", "1")
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's inline backend: the figures come out as PNGs
    if kernel_path is not None:
        monkeypatch.setenv("JUPYTER_PATH", os.pathsep.join(filter(None, [kernel_path, os.environ.get("JUPYTER_PATH")])))
    target = render(NOTEBOOKS_DIR / "01_task_space_regions.ipynb", tmp_path)
    text = target.read_text()
    assert "```python" in text and "![figure 1](" in text and (tmp_path / "01_task_space_regions_figure_1.png").stat().st_size > 1000
    assert "via points:" in text  # a cell's printed output, fenced after it
