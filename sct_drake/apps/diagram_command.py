"""``sct-drake diagram``: the shared-control diagram of a scenario as Graphviz, written as an SVG
(``diagrams/<scenario>.svg`` in a checkout) stamped with the sha256 of its source. ``--level
shared-control``: the top-level view (``diagrams/<scenario>_shared_control.svg``), the project's
systems with the plant and its scene graph as one box and the planning subsystem they call."""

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

LEVELS = ("drake", "shared-control")
#: The file name of each level's SVG, from the scenario's name.
LEVEL_FILES = {"drake": "{name}.svg", "shared-control": "{name}_shared_control.svg"}


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("scenario", help="scenario name (diagrams/NAME.yaml) or file")
    parser.add_argument(
        "--level",
        choices=LEVELS,
        default="drake",
        help="drake: Drake's own graph of the diagram, every port (default); shared-control: the top-level view, "
        "the project's systems and the plant as one box, the planning subsystem they call",
    )
    parser.add_argument(
        "--out",
        type=arguments.output_file,
        help="where to write the SVG (default: diagrams/<scenario>.svg, or diagrams/<scenario>_shared_control.svg with "
        "--level shared-control, in a checkout; the same name in the current directory from an installed package)",
    )
    parser.set_defaults(run=run)
    return parser


def _built(scenario_name: str):
    from sct_drake.station.diagram import MakeSharedControlDiagram

    return MakeSharedControlDiagram(replace(load_scenario(scenario_name), joystick=ExternalJoystick()))


#: The systems drawn as one box in the top-level view: the plant and its scene graph.
PLANT_SYSTEMS = ("plant", "scene_graph")


def _edge_label(names: list[str], most: int = 3) -> str:
    names = sorted(set(names))
    return "\\n".join(names[:most] + ([f"+{len(names) - most} more"] if len(names) > most else []))


def shared_control_source(diagram) -> str:
    """Graphviz source of the top-level view of ``diagram``: one box per subsystem (the project's
    blue, Drake's grey), the plant and the scene graph one box, one edge per pair of systems
    labelled with the output ports it carries, the diagram's own inputs and outputs, and the
    planning subsystem that the state machine calls (dashed: a call, not a port)."""

    def node(system) -> str:
        return "plant" if system.get_name() in PLANT_SYSTEMS else system.get_name()

    lines = [
        "digraph shared_control {",
        '  rankdir=TB; node [shape=box, style="rounded,filled", fontname=Helvetica]; edge [fontname=Helvetica, fontsize=10];',
    ]
    for system in diagram.GetSystems():
        if system.get_name() in PLANT_SYSTEMS:
            continue
        ours = type(system).__module__.startswith("sct_drake")
        lines.append(f'  "{node(system)}" [label="{system.get_name()}\\n({type(system).__name__})", fillcolor="{"#cfe3ff" if ours else "#e6e6e6"}"];')
    lines.append('  "plant" [label="plant\\n(MultibodyPlant + SceneGraph: the arm, the hand, the scene)", fillcolor="#ffe8c2"];')
    edges: dict[tuple[str, str], list[str]] = {}
    for (receiver, _), (sender, output) in diagram.connection_map().items():
        if node(sender) != node(receiver):
            edges.setdefault((node(sender), node(receiver)), []).append(sender.get_output_port(output).get_name())
    for index in range(diagram.num_input_ports()):
        for receiver, _ in diagram.GetInputPortLocators(diagram.get_input_port(index).get_index()):
            edges.setdefault(("inputs", node(receiver)), []).append(diagram.get_input_port(index).get_name())
    for index in range(diagram.num_output_ports()):
        sender, output = diagram.get_output_port_locator(diagram.get_output_port(index).get_index())
        edges.setdefault((node(sender), "outputs"), []).append(diagram.get_output_port(index).get_name())
    lines.append('  "inputs" [label="the user\\n(joystick inputs)", shape=oval, fillcolor="#ffffff"];')
    lines.append('  "outputs" [label="the diagram\'s outputs", shape=oval, fillcolor="#ffffff"];')
    for (sender, receiver), names in sorted(edges.items()):
        lines.append(f'  "{sender}" -> "{receiver}" [label="{_edge_label(names)}"];')
    lines.append(
        '  "planning" [label="planning subsystem\\n(A1-A2 feasibility, B3-B4 refinement, B5 instantiation;\\nits own plant context)", fillcolor="#cfe3ff"];'
    )
    lines.append('  "shared_control" -> "planning" [style=dashed, label="plan(task, q)\\non activation", dir=both];')
    lines.append("}")
    return "\n".join(lines) + "\n"


def diagram_svg(scenario_name: str, level: str = "drake") -> tuple[str, str]:
    """(normalized Graphviz source, its sha256) of the shared-control diagram of a scenario
    (``level``: one of :data:`LEVELS`)."""
    built = _built(scenario_name)
    if level == "shared-control":
        source = shared_control_source(built.diagram)
        return source, hashlib.sha256(source.encode()).hexdigest()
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
    level = getattr(args, "level", "drake")
    default = default_dir / LEVEL_FILES[level].format(name=name)
    out = args.out if args.out else arguments.check_output_file(default, "the diagram (choose a path with --out)")
    source, digest = diagram_svg(args.scenario, level)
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
