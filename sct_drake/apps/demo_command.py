"""``sct-drake demo``: the mug story and the refusal of Fig. 5, with Meshcat replays
(:func:`sct_drake.apps.demo.run_demo`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sct_drake.apps import arguments
from sct_drake.apps.output import log


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument(
        "--html", type=arguments.output_file, default="sct_drake_demo.html", help="where to write the Meshcat replay (default: %(default)s)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(run=run)
    return parser


def run(args) -> int:
    from sct_drake.apps.demo import format_summary, run_demo

    html = Path(args.html)  # the mug replay; the refusal's goes next to it
    arguments.check_output_file(html.with_name(html.stem + "_sideboard" + html.suffix), "--html (the second replay)")
    summary = run_demo(html, log=log)
    if args.json:
        print(json.dumps(summary))
    else:
        print(format_summary(summary))
    return 0
