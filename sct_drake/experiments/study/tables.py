"""The study's report as the Markdown tables of docs/results.md (``study --figures-from
REPORT.json`` writes them beside the figures as ``study_tables.md``): per start type, a row per
impairment level and condition, the paired differences, and the single-type ablation in one
table of its own. Every number is read from the report."""

from __future__ import annotations

from sct_drake.systems.impairment_models import COMBINED

CONDITIONS = (("default_only", "(a)"), ("distance_only", "(b)"), ("full", "(c)"), ("fallback", "(d)"))
LABEL = dict(CONDITIONS)


def _number(value, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _success(cell: dict) -> str:
    low, high = cell["success_ci"]
    return f"{cell['successes']} = {cell['success']:.2f} [{low:.2f}, {high:.2f}]"


def _cell_row(level: str, condition: str, cell: dict) -> str:
    after = cell.get("time_to_success_after_refusal_s")
    refused = f"{cell['success_after_refusal']}/{cell['refused_trials']} ({_number(after)})"
    return (
        f"| {level} | {LABEL[condition]} | {cell['n']} | {_success(cell)} | {_number(cell['time_to_success_s'])} | {cell['mode_switches']:.1f} "
        f"| {cell['switch_time_share']:.3f} | {_number(cell['intended_effort'])} | {_number(cell['futile_time_s'])} | {cell['collisions']} | {refused} |"
    )


def _pair_name(pair: str) -> str:
    first, second = pair.split(" - ")
    return f"{LABEL[first]} - {LABEL[second]}"


def _pair_row(level: str, pair: str, values: dict) -> str:
    low, high = values["diff_ci"]
    p = values["mcnemar_p"]
    return f"| {level} | {_pair_name(pair)} | {values['diff']:+.2f} | [{low:+.2f}, {high:+.2f}] | {list(values['discordant'])} | {p:.3g} |"


def combined_levels(report: dict) -> list[str]:
    """The report's combined levels (none, moderate, severe), in that order; the others are the ablation's."""
    return [level for level in COMBINED if level in report["levels"]]


def ablation_levels(report: dict) -> list[str]:
    return [level for level in report["levels"] if level not in COMBINED]


def markdown_tables(report: dict) -> str:
    """The tables of the combined levels per start type, then the ablation's."""
    lines: list[str] = []
    levels = combined_levels(report)
    for start_type in ("feasible", "infeasible"):
        cells, pairs = report["cells"].get(start_type, {}), report["pairs"].get(start_type, {})
        if not cells:
            continue
        lines += [
            f"**{start_type} starts**",
            "",
            "| level | condition | n | success [95% Wilson] | time to success s | mode switches | switch share | intended effort | futile s | collisions | refused -> succeeded (median s) |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        lines += [
            _cell_row(level, condition, cells[level][condition])
            for level in levels
            for condition, _ in CONDITIONS
            if condition in cells.get(level, {})
        ]
        lines += [
            "",
            f"Paired differences ({start_type}): success difference, 95% bootstrap over starts, discordant [first only, second only], exact McNemar p",
            "",
            "| level | pair | diff | diff_ci | discordant | mcnemar_p |",
            "|---|---|---|---|---|---|",
        ]
        lines += [_pair_row(level, pair, values) for level in levels for pair, values in pairs.get(level, {}).items()]
        lines.append("")
    ablation = ablation_levels(report)
    if ablation:
        lines += [
            "**Single-type ablation**: success per condition, feasible | infeasible starts (n = "
            f"{report['cells']['feasible'][ablation[0]]['default_only']['n']} each), and two paired differences with their bootstrap intervals",
            "",
            "| impairment | (a) | (b) | (c) | (d) | (a) - (c), feasible | (c) - (d), infeasible |",
            "|---|---|---|---|---|---|---|",
        ]
        for level in ablation:
            feasible, infeasible = report["cells"]["feasible"][level], report["cells"]["infeasible"][level]
            counts = [f"{feasible[c]['successes']} \\| {infeasible[c]['successes']}" for c, _ in CONDITIONS]
            a_c = report["pairs"]["feasible"][level]["default_only - full"]
            c_d = report["pairs"]["infeasible"][level]["full - fallback"]
            lines.append(
                f"| {level} | "
                + " | ".join(counts)
                + f" | {a_c['diff']:+.2f} [{a_c['diff_ci'][0]:+.2f}, {a_c['diff_ci'][1]:+.2f}], p = {a_c['mcnemar_p']:.3g} "
                f"| {c_d['diff']:+.2f} [{c_d['diff_ci'][0]:+.2f}, {c_d['diff_ci'][1]:+.2f}], p = {c_d['mcnemar_p']:.3g} |"
            )
        lines.append("")
    return "\n".join(lines)
