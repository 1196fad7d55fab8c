"""A notebook executed and written as Markdown with its outputs, for readers who do not run it.

    python tests/render_notebook.py notebooks/01_task_space_regions.ipynb docs/notebooks

The notebook runs in a fresh kernel (nbclient); markdown cells are copied, code cells fenced,
text outputs fenced after them, PNG figures written beside the Markdown and linked, and HTML
outputs (the Meshcat page) named, not inlined. The notebook itself stays without outputs.
"""

from __future__ import annotations

import base64
import sys
from pathlib import Path

import nbformat
from nbclient import NotebookClient


def render(notebook: Path, out_dir: Path) -> Path:
    """Executes ``notebook`` and writes ``out_dir/<name>.md`` (and its figures); returns the path."""
    nb = nbformat.read(notebook, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(notebook.parent)}}).execute()
    out_dir.mkdir(parents=True, exist_ok=True)
    lines = [f"<!-- Rendered from {notebook.as_posix()} by tests/render_notebook.py; run the notebook for the live Meshcat view. -->", ""]
    figure = 0
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            lines += [cell.source, ""]
            continue
        if cell.cell_type != "code":
            continue
        lines += ["```python", cell.source, "```", ""]
        for output in cell.get("outputs", []):
            if output.output_type == "stream":
                lines += ["```", output.text.rstrip("\n"), "```", ""]
            elif output.output_type in ("execute_result", "display_data"):
                data = output.get("data", {})
                if "image/png" in data:
                    figure += 1
                    name = f"{notebook.stem}_figure_{figure}.png"
                    (out_dir / name).write_bytes(base64.b64decode(data["image/png"]))
                    lines += [f"![figure {figure}]({name})", ""]
                elif "text/html" in data:
                    lines += ["*(an HTML view, the Meshcat page: run the notebook to see it)*", ""]
                elif "text/plain" in data:
                    lines += ["```", data["text/plain"].rstrip("\n"), "```", ""]
            elif output.output_type == "error":
                raise RuntimeError(f"{notebook}: a cell failed: {output.ename}: {output.evalue}")
    target = out_dir / f"{notebook.stem}.md"
    target.write_text("\n".join(lines).rstrip("\n") + "\n")
    return target


if __name__ == "__main__":
    print(render(Path(sys.argv[1]), Path(sys.argv[2])))
