"""``sct-drake diagram``: the shared-control diagram of a scenario as Graphviz, written as an SVG
(``diagrams/<scenario>.svg`` in a checkout) stamped with the sha256 of its source."""

from __future__ import annotations

import argparse
import hashlib
import re
import shutil
import subprocess
from pathlib import Path

from sct_drake.apps import arguments
from sct_drake.scene.joysticks import ExternalJoystick
from sct_drake.scene.scenario import DIAGRAMS_DIR, REPOSITORY_ROOT, load_scenario, replace, scenario_path


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("scenario", help="scenario name (diagrams/NAME.yaml) or file")
    parser.add_argument(
        "--out",
        type=arguments.output_file,
        help="where to write the SVG (default: diagrams/<scenario>.svg in a checkout, ./<scenario>.svg from an installed package)",
    )
    parser.set_defaults(run=run)
    return parser


def diagram_svg(scenario_name: str) -> tuple[str, str]:
    """(normalized Graphviz source, its sha256) of the shared-control diagram of a scenario."""
    from sct_drake.station.diagram import MakeSharedControlDiagram

    built = MakeSharedControlDiagram(replace(load_scenario(scenario_name), joystick=ExternalJoystick()))
    text = built.diagram.GetGraphvizString(max_depth=1)
    # Drake names nodes by process-wide system ids; number them in order of appearance instead.
    ids: dict[str, str] = {}
    text = re.sub(r"(?<=[s_r])\d+", lambda m: ids.setdefault(m.group(0), str(len(ids))), text)
    text = re.sub(r"drakelcminterface\d+", "drakelcminterface", text)  # an LCM bus is named by its address
    lines = text.splitlines()
    # Drake lists edges in an unspecified order; sort the edge lines so the source is stable.
    edges = sorted(line for line in lines if "->" in line)
    body = [line for line in lines if "->" not in line]
    source = "\n".join(body[:-1] + edges + body[-1:]) + "\n"
    return source, hashlib.sha256(source.encode()).hexdigest()


def run(args) -> int:
    name = scenario_path(args.scenario).stem
    load_scenario(args.scenario)  # a bad scenario is refused before the output path and the diagram
    # In a checkout the SVG goes next to the scenarios; from an installed package, here.
    default_dir = DIAGRAMS_DIR if DIAGRAMS_DIR == REPOSITORY_ROOT / "diagrams" else Path.cwd()
    out = args.out if args.out else arguments.check_output_file(default_dir / f"{name}.svg", "the diagram (choose a path with --out)")
    source, digest = diagram_svg(args.scenario)
    dot = shutil.which("dot")
    if dot is None:
        dot_file = out.with_suffix(".dot")
        dot_file.write_text(source)
        print(f"wrote {dot_file} (Graphviz 'dot' is not installed: apt-get install graphviz, then: dot -Tsvg {dot_file} -o {out})")
        return 0
    svg = subprocess.run([dot, "-Tsvg"], input=source, capture_output=True, text=True, check=True).stdout
    out.write_text(svg.replace("<svg ", f"<!-- sct-drake diagram source sha256: {digest} -->\n<svg ", 1))
    print(f"wrote {out}")
    return 0
