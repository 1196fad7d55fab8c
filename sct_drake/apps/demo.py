"""``sct-drake demo``: the default story of the paper, end to end.

1. ``mug_table``: the Automaton drives to the mug; A1-A2, B3-B4 and B5 run; the hand grasps and
   lifts the mug in the dynamic simulation with contact.
2. ``container_sideboard`` (Fig. 5): the sideboard is in the way; activation is refused with its reason.
3. The fallback on refusal: a suggested activation pose, then the same story with guidance on
   (refused, suggested, guided there, checked again, completed).
4. ``mug_table_crossing``: a forearm crosses the approach while the task is active.

The stories are recorded as self-contained Meshcat replays with captions (docs/design-notes.md).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams
from pydrake.math import RigidTransform

from sct_drake.apps import arguments
from sct_drake.apps.simulation import RunOptions, run_simulation
from sct_drake.planning import PlanningSubsystem
from sct_drake.planning.fallback import Suggestion, suggest_activation_pose, suggestion_in_words
from sct_drake.planning.ik import resolve_start_pose, solve_ik
from sct_drake.planning.model import PlanningModel
from sct_drake.scene.scenario import Scenario, load_scenario, replace, with_state_machine
from sct_drake.station import visualization
from sct_drake.station.explanation import Caption, WatchedPlanner
from sct_drake.station.replay import Narration, with_overlay

#: How far back (along the approach) and up the demo's arm starts from the scenario's start (m).
APPROACH_BACK_M = 0.12
APPROACH_UP_M = 0.05
#: A replay shorter than this (s) opens paused at its decision: it would be over before the page has loaded.
SHORT_REPLAY_S = 5.0


def backed_off(scenario: Scenario, *, back_m: float = APPROACH_BACK_M, up_m: float = APPROACH_UP_M) -> Scenario:
    """The scenario with the arm started ``back_m`` back (along the hand's approach axis) and ``up_m``
    up from its start pose, out of activation distance (the scenario itself if no collision-free
    configuration reaches there)."""
    scenario = resolve_start_pose(scenario)  # a start_pose becomes the start configuration backed off from
    model = PlanningModel(scenario)
    X = model.handles.end_effector_frame.CalcPoseInWorld(model.plant_context)
    approach = X.rotation().matrix()[:, 2]
    target = RigidTransform(X.rotation(), X.translation() - back_m * approach + [0.0, 0.0, up_m])
    q = solve_ik(model, target, np.array(scenario.robot.start_configuration), collision_free=True)
    if q is None:
        return scenario
    return replace(scenario, robot=dataclasses.replace(scenario.robot, start_configuration=[float(v) for v in q]))


def _object_position(planner, task_id: str) -> np.ndarray:
    return planner.tasks()[task_id].tsr.X_0w.translation()


def frame_story(meshcat, planner, task_id: str) -> None:
    """The task's object in its own colour and the camera on it and the hand where it starts."""
    model = planner.model
    visualization.tint_task_objects(meshcat, model, [task_id])
    p_hand = model.handles.end_effector_frame.CalcPoseInWorld(model.plant_context).translation()
    visualization.frame_task(meshcat, _object_position(planner, task_id), p_hand=p_hand)


def _narrated_run(
    scenario: Scenario, name: str, title: str, legend: list[str], *, log=None, first: Caption | None = None, guidance: bool = False, on_status=None
):
    """Simulates ``scenario`` with the Automaton, recording Meshcat and the captions of every check
    (``first``: a caption shown before them; ``guidance``: the state machine's guidance on;
    ``on_status(t, status)``: called at every check too)."""
    meshcat = Meshcat(MeshcatParams(host="127.0.0.1", port=0))  # this machine only: it records the replay
    planner = WatchedPlanner(PlanningSubsystem(scenario))
    narration = Narration(title=title, legend=legend)
    if first is not None:
        narration.say(0.0, first)
    handles = planner.model.handles
    last = {"state": None}

    def progress(t, status):
        narration.observe(t, status, handles, plan=planner.latest_json())
        if on_status is not None:
            on_status(t, status)
        state = status["sct_state"] or status["mode"]
        if log is not None and state != last["state"]:
            log(f"      t = {t:4.1f} s  {status['mode']:<7} {status['sct_state'] or ''}")
            last["state"] = state

    scenario = with_state_machine(scenario, guidance=guidance)
    report = run_simulation(scenario, RunOptions(name=name), meshcat=meshcat, planner=planner, progress=progress)
    return meshcat, planner, narration, report


def _refusal_time(narration: Narration) -> float | None:
    return next((entry.time_s for entry in narration.entries if entry.caption.kind == "refused"), None)


def run_demo(html: Path, *, log=print) -> dict:
    suggestion_html = arguments.check_output_file(html.with_name(html.stem + "_suggestion" + html.suffix), "--html (the third replay)")
    summary: dict = {}
    # 1. Mug: approach, activation with feasibility checks and refinement, grasp and lift.
    scenario = backed_off(load_scenario("mug_table"))
    log("[1/6] mug_table: the Automaton drives the EE toward the mug in default mode")
    legend = [
        "blue dots: entry poses sampled from the mug's TSR",
        "green lines: the refined constraints (Fig. 6)",
        "yellow line: the path planned by A1-A2",
    ]
    meshcat, planner, narration, report = _narrated_run(scenario, "mug_table", "mug_table: grasp and lift the mug", legend, log=log)
    log("[2/6] drawing the TSR, the refined constraints and the planned path")
    if report.plan_results:
        plan = report.plan_results[0]  # with the refined region, once it came into force
        visualization.draw_plan(meshcat, planner, plan, np.array(planner.requests[0][0]))
        summary["mug"] = {
            "feasible": plan.feasible,
            "bounds": plan.bounds.tolist(),
            "refined_bounds": plan.refinement.bounds.tolist() if plan.refinement else None,
            "timing_s": plan.timing_s,
        }
    summary.setdefault("mug", {}).update(
        activated=report.activated,
        success=report.success,
        states=report.states,
        lift_height_m=report.details.get("lift_height_m"),
        realtime_factor=report.realtime_factor,
    )
    frame_story(meshcat, planner, report.task)
    html.parent.mkdir(parents=True, exist_ok=True)
    html.write_text(with_overlay(meshcat.StaticHtml(), narration))
    summary["html"] = str(html)

    # 2. Container behind the sideboard: refused, with its reason.
    log("[3/6] container_sideboard: the hand is near the bottle, behind the shelf's sideboard")
    sideboard = load_scenario("container_sideboard")
    legend = [
        "red: the bodies of the reason; magenta pin: where they meet",
        "yellow line: the path A1 planned, up to the failure",
        "blue dots: entry poses sampled from the container's TSR",
    ]
    meshcat_2, planner_2, narration_2, refusal = _narrated_run(
        sideboard, "container_sideboard", "container_sideboard: the bottle behind the sideboard (Fig. 5)", legend
    )
    reason = refusal.reason
    plan = refusal.plan_results[0] if refusal.plan_results else None
    if plan is not None:
        visualization.draw_plan(meshcat_2, planner_2, plan, np.array(planner_2.requests[0][0]), time_s=_refusal_time(narration_2))
        meshcat_2.PublishRecording()  # with the highlight's keys
    explanation = narration_2.entries[-1].caption.detail if narration_2.entries else None
    fallback = None
    if plan is not None and not plan.feasible:
        log("[4/6] the fallback: is there a pose nearby from which the bottle could be grasped?")
        q_refused = np.array(planner_2.requests[0][0])
        fallback = suggest_activation_pose(planner_2.connector, planner_2.tasks()[refusal.task], q_refused)
        words = f"feasible from {suggestion_in_words(fallback.suggestion)}" if fallback.suggestion else f"no suggestion: {fallback.reason}"
        log(f"      {words}")
        if fallback.suggestion is not None:
            visualization.draw_suggestion(meshcat_2, planner_2.model, q_refused, fallback.suggestion.q, time_s=_refusal_time(narration_2))
            meshcat_2.PublishRecording()
        narration_2.say((_refusal_time(narration_2) or 0.0) + 0.5, Caption("DEFAULT: the fallback searched nearby", words))
    frame_story(meshcat_2, planner_2, refusal.task)
    refusal_html = html.with_name(html.stem + "_sideboard" + html.suffix)
    refused_at = _refusal_time(narration_2)
    start_s = refused_at + 0.05 if refused_at is not None and refusal.sim_time_s < SHORT_REPLAY_S else None
    refusal_html.write_text(with_overlay(meshcat_2.StaticHtml(), narration_2, start_s=start_s))
    summary["sideboard"] = {
        "activated": refusal.activated,
        "feasible": refusal.feasible,
        "reason": reason,
        "failed_step": plan.feasibility.failed_step if plan else None,
        "explanation": explanation,
        "timing_s": plan.timing_s if plan else None,
        "html": str(refusal_html),
        "suggestion": fallback.suggestion.to_json() if fallback and fallback.suggestion else None,
        "suggestion_reason": fallback.reason if fallback else None,
    }
    summary["suggestion"] = _suggestion_story(suggestion_html, log=log)
    summary["crossing"] = _crossing_story(html.with_name(html.stem + "_crossing" + html.suffix), log=log)
    log(f"[6/6] replays written: {html}, {refusal_html} and {suggestion_html}")
    return summary


def _suggestion_story(html: Path, *, log=print) -> dict:
    """Part 3: the Fig. 5 story continued in one run with the state machine's guidance on: the
    sideboard's refusal, the suggestion, the guidance there, the task completed (docs/design-notes.md)."""
    log("[5/6] container_sideboard, continued: shared control suggests where to put the hand and guides it there")
    scenario = load_scenario("container_sideboard")
    offers: list[tuple[float, dict]] = []  # (time, suggestion) of every suggestion offered

    def on_status(t, status):
        suggestion = status.get("suggestion")
        if suggestion is not None and (not offers or offers[-1][1] != suggestion):
            offers.append((t, suggestion))
            log(
                f"      t = {t:4.1f} s  suggestion: feasible from {suggestion_in_words(Suggestion(**suggestion))} "
                f"(found in {suggestion['time_s']:.2f} s); the Automaton presses guide"
            )

    legend = ["cyan ghost: the suggested hand; arrow: from the refused hand to it", "blue dots: entry poses sampled from the container's TSR"]
    meshcat, planner, narration, report = _narrated_run(
        scenario,
        "container_sideboard",
        "container_sideboard: refused, guided to a suggestion, and completed",
        legend,
        log=log,
        guidance=True,
        on_status=on_status,
    )
    activated_at = next((entry.time_s for entry in narration.entries if entry.caption.kind == "active"), None)
    refusals = [q for q, result in planner.requests if not result.feasible]  # the hand where each search started
    refused = next((result for _, result in planner.requests if not result.feasible), None)
    refused_at = _refusal_time(narration)
    if refused is not None and refused.reason is not None and refused.reason.bodies and refused_at is not None:
        # The refusal moment: the bodies of its reason red until the task activates.
        model = planner.model
        visualization.highlight_bodies(meshcat, refused.reason.bodies, model.plant, model.scene_graph, time_s=refused_at, until_s=activated_at)
    for k, ((t, suggestion), following) in enumerate(zip(offers, [t for t, _ in offers[1:]] + [activated_at])):
        path = f"explanation/suggestion_{k}"
        q_from = refusals[min(k, len(refusals) - 1)]
        nodes = visualization.draw_suggestion(meshcat, planner.model, np.array(q_from), suggestion["q"], path=path, time_s=t)
        if following is not None:
            hide_from(meshcat, nodes, following)
    meshcat.PublishRecording()
    visualization.draw_tsr_samples(meshcat, planner.tasks()[report.task].tsr)
    frame_story(meshcat, planner, report.task)
    html.write_text(with_overlay(meshcat.StaticHtml(), narration))
    first = offers[0][1] if offers else None
    story = {
        "refused": {"failed_step": refused.feasibility.failed_step, "reason": refused.reason.to_dict()} if refused is not None else None,
        "suggestion": first,
        "suggestion_reason": None if first else "no suggestion offered",
        "offers": len(offers),
        "activated": report.activated,
        "success": report.success,
        "states": report.states,
        "html": str(html),
        "words": suggestion_in_words(Suggestion(**first)) if first else None,
        "activated_at_s": activated_at,
        "completed_at_s": report.details.get("completed_at_s"),
        "sim_time_s": report.sim_time_s,
        "wall_time_s": report.wall_time_s,
    }
    log(
        f"      {story['offers']} suggestion(s), guided {report.states.count('guided')} time(s); activated at "
        f"{activated_at if activated_at is not None else float('nan'):.1f} s; success {report.success} ({' > '.join(report.states)})"
    )
    return story


def hide_from(meshcat, nodes: list[str], time_s: float) -> None:
    """The drawn ``nodes`` (leaves) hidden in the recording from ``time_s`` on. Not their groups: a
    group's only keyframe would hold for the whole replay, and the ghost would never show."""
    animation = meshcat.get_mutable_recording()
    frame = animation.frame(max(float(time_s), animation.start_time()))
    for node in nodes:
        animation.SetProperty(frame, f"/drake/{node}", "visible", False)


def _crossing_story(html: Path, *, log=print) -> dict:
    """The crossing story, ``mug_table_crossing``: a person's forearm crosses the mug approach while the task is
    active; a re-check fails, the SCT pauses with the reason on screen (the arm holds), resumes once
    the forearm has left, and the task is completed. Its replay goes to ``html``."""
    arguments.check_output_file(html, "--html (the crossing's replay)")
    log("[+] mug_table_crossing: a forearm crosses the approach while the task is active (re-checks at 5 Hz)")
    legend = [
        "the forearm crosses at 0.1 m/s; the caption says PAUSED while a re-check fails",
        "red: the bodies of the failed re-check; blue dots: entry poses sampled from the mug's TSR",
    ]
    pauses: list[list] = []  # [start, end, bodies] of every pause

    def on_status(t, status):
        paused = status.get("paused")
        if paused is None:
            if pauses and pauses[-1][1] is None:
                pauses[-1][1] = t
            return
        if not pauses or pauses[-1][1] is not None:
            pauses.append([t, None, set()])
        pauses[-1][2].update((paused.get("reason") or {}).get("bodies") or ())

    meshcat, planner, narration, report = _narrated_run(
        load_scenario("mug_table_crossing"),
        "mug_table_crossing",
        "mug_table_crossing: paused for the forearm, resumed after it left",
        legend,
        log=log,
        on_status=on_status,
    )
    for start, end, bodies in pauses:  # the pause's moments: the bodies of its reason red
        start = next((entry.time_s for entry in narration.entries if entry.caption.kind == "paused" and entry.time_s >= start - 0.2), start)
        visualization.highlight_bodies(meshcat, sorted(bodies), planner.model.plant, planner.model.scene_graph, time_s=start, until_s=end)
    meshcat.PublishRecording()
    visualization.draw_tsr_samples(meshcat, planner.tasks()[report.task].tsr)
    frame_story(meshcat, planner, report.task)
    html.write_text(with_overlay(meshcat.StaticHtml(), narration))
    rechecks = report.rechecks or {}
    paused = next((entry.caption for entry in narration.entries if entry.caption.kind == "paused"), None)
    story = {
        "activated": report.activated,
        "success": report.success,
        "states": report.states,
        "pauses": rechecks.get("pauses", 0),
        "resumes": rechecks.get("resumes", 0),
        "paused_s": rechecks.get("paused_s", 0.0),
        "rechecks": rechecks.get("count", 0),
        "pause_caption": paused.detail if paused else None,
        "robot_obstacle_contacts": report.contacts.get("obstacle_checks", 0),
        "completed_at_s": report.details.get("completed_at_s"),
        "html": str(html),
    }
    log(
        f"      paused {story['pauses']} time(s) for {story['paused_s']:.1f} s ({story['pause_caption']}); resumed {story['resumes']}; "
        f"success {story['success']}, {story['robot_obstacle_contacts']} contacts with the forearm; replay {html}"
    )
    return story


def format_summary(summary: dict) -> str:
    from sct_drake.geometry.tsr import ROW_NAMES

    mug, side = summary["mug"], summary["sideboard"]
    lines = ["== Mug on the table (mug_table)"]
    if "timing_s" in mug:
        t = mug["timing_s"]
        lines.append(
            f"feasibility (A1-A2): {'feasible' if mug['feasible'] else 'infeasible'} in {t['feasibility'] * 1000:.1f} ms; "
            f"refinement (B3-B4) {t['refinement'] * 1000:.1f} ms; instantiation (B5) {t['instantiation'] * 1000:.2f} ms"
        )
        lines.append("refined bounds (template -> refined):")
        for name, (lo, hi), (rlo, rhi) in zip(ROW_NAMES, mug["bounds"], mug["refined_bounds"]):
            if hi > lo:
                lines.append(f"  {name:<5} [{lo:7.3f}, {hi:7.3f}] -> [{rlo:7.3f}, {rhi:7.3f}]")
    lines.append(f"SCT: {' > '.join(mug['states'])}")
    lift = mug.get("lift_height_m")
    lines.append(
        f"success: {mug['success']}"
        + (f" (mug lifted {lift * 100:.1f} cm and held 2 s)" if lift is not None else "")
        + f"; realtime factor {mug['realtime_factor']:.1f}"
    )
    lines.append("== Bottle behind the sideboard (container_sideboard, Fig. 5)")
    reason = side["reason"]
    lines.append(
        f"activated: {side['activated']}; feasible: {side['feasible']} (failed step {side['failed_step']}, "
        f"{side['timing_s']['feasibility'] * 1000:.1f} ms)"
        if side["timing_s"]
        else f"activated: {side['activated']}"
    )
    if reason:
        lines.append(f"reason: {reason['kind']}: {reason['detail']}")
        lines.append(f"bodies: {', '.join(reason['bodies'])}")
    if side.get("explanation"):
        lines.append(f"in words: {side['explanation']}")
    if side.get("suggestion"):
        lines.append(f"fallback: feasible from {suggestion_in_words(Suggestion(**side['suggestion']))}")
    elif side.get("suggestion_reason"):
        lines.append(f"fallback: {side['suggestion_reason']}")
    story = summary.get("suggestion") or {}
    if story:
        lines.append("== The sideboard continued: refused, guided to a suggestion, completed (container_sideboard, guidance on, one run)")
        if story.get("refused"):
            lines.append(f"refused at {story['refused']['failed_step']}: {story['refused']['reason']['detail']}")
        if story.get("suggestion"):
            lines.append(
                f"suggestion: feasible from {story['words']}; the Automaton took the guidance ({story['offers']} suggestion(s), "
                f"guided {story['states'].count('guided')} time(s)): activated {story['activated']}, "
                f"success {story['success']} ({' > '.join(story['states'])})"
            )
        else:
            lines.append(f"no suggestion: {story['suggestion_reason']}")
    crossing = summary.get("crossing") or {}
    if crossing:
        lines.append("== A forearm crosses the approach (mug_table_crossing, re-checks while active)")
        lines.append(
            f"paused {crossing['pauses']} time(s) for {crossing['paused_s']:.1f} s ({crossing['pause_caption']}); "
            f"resumed {crossing['resumes']}; success {crossing['success']}; contacts with the forearm: {crossing['robot_obstacle_contacts']}"
        )
    replays = [summary["html"], side["html"]] + [part["html"] for part in (story, crossing) if part.get("html")]
    lines.append(f"replays: {', '.join(replays[:-1])} and {replays[-1]}")
    return "\n".join(lines)
