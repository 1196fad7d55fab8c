"""``sct-drake bench --controllers``: the planner's verdicts (A1-A2, ``check``'s) on the bench's starts
(sec. VI-C draws, :class:`~sct_drake.experiments.table2.tasks.TaskBench`) with the controller-path
layer rolling out the impedance controller and, on the same starts, the controller of the
scenario's driver (differential IK for a ``!JacoLcm`` joint-velocity arm,
``sct_drake.planning.rollout.controller_rollout``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from sct_drake.experiments.statistics import counts
from sct_drake.experiments.table2.tasks import TASKS, TaskBench, _no_log
from sct_drake.planning.feasibility import check_feasibility
from sct_drake.scene.drivers import Simulated, is_velocity
from sct_drake.scene.scenario import ScenarioError, load_scenario, replace


def verdict(bench: TaskBench, q_full) -> dict:
    """The feasibility check's verdict from ``q_full`` (``feasible``, ``decided_by``, the reason's kind)."""
    connector = bench.planner.connector
    connector.set_configuration(q_full)
    result = check_feasibility(connector, bench.task, q_full)
    return {"feasible": bool(result.feasible), "decided_by": result.decided_by, "reason": result.reason.kind if result.reason else None}


def compare_controllers(task: str, scenario_name: str, draws: int, *, seed: int = 0, log: Callable[[str], None] = _no_log) -> dict:
    """The verdicts on the first ``draws`` draws of the bench's ``task`` (seed ``seed``) in
    ``scenario_name`` (whose driver must be a joint-velocity arm's), under the impedance controller
    and under the driver's: counts, agreement, and every start where they differ."""
    scenario = load_scenario(scenario_name)
    if not is_velocity(scenario.driver):
        raise ScenarioError(
            f"{scenario.source}: field 'driver': --controllers compares a joint-velocity driver's controller (!JacoLcm) with the impedance controller"
        )
    spec = dataclasses.replace(TASKS[task], scenario=scenario_name)
    benches = {"diff_ik": TaskBench(spec, scenario=scenario), "impedance": TaskBench(spec, scenario=replace(scenario, driver=Simulated()))}
    rows, ik_failures = [], 0
    for draw in benches["impedance"].draws(seed):
        if draw.index >= draws:
            break
        if draw.q_arm is None:
            ik_failures += 1
            continue
        q_full = benches["impedance"].full_configuration(draw.q_arm)
        row = {"draw": draw.index, **{name: verdict(bench, q_full) for name, bench in benches.items()}}
        rows.append(row)
        log(f"[{task}] draw {draw.index}: impedance {row['impedance']['feasible']}, diff_ik {row['diff_ik']['feasible']}")
    differ = [row for row in rows if row["impedance"]["feasible"] != row["diff_ik"]["feasible"]]
    summary = {
        name: {
            "feasible": sum(row[name]["feasible"] for row in rows),
            "infeasible": sum(not row[name]["feasible"] for row in rows),
            "decided_by": counts(row[name]["decided_by"] for row in rows),
        }
        for name in benches
    }
    return {
        "task": task,
        "scenario": scenario_name,
        "seed": seed,
        "draws": draws,
        "ik_failures": ik_failures,
        "starts": len(rows),
        **summary,
        "agree": len(rows) - len(differ),
        "differ": differ,
    }
