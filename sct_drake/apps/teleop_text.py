"""What ``sct-drake teleop`` says: its keys (the page's controls, ``--help`` and the caption box),
the legend of its drawings, and the one line a session ends with. Pure Python.
"""

from __future__ import annotations

#: What each key does, as its control in the page is labelled (the default mode moves the hand in
#: the world frame: x forward from the wheelchair, y to the left, z up).
KEY_LABELS = {
    "KeyW": "W: forward +x (rotate: roll +)",
    "KeyS": "S: back -x (rotate: roll -)",
    "KeyA": "A: left +y (rotate: pitch +)",
    "KeyD": "D: right -y (rotate: pitch -)",
    "KeyE": "E: up +z (rotate: yaw +)",
    "KeyQ": "Q: down -z (rotate: yaw -)",
    "KeyM": "M: switch move / rotate",
    "KeyX": "X: abort the task",
    "KeyG": "G: guide to the suggestion (then W)",
}
HELP_LINES = [
    "keys: W/S forward/back (+x/-x), A/D left/right (+y/-y), E/Q up/down (+z/-z); M: move/rotate (roll, pitch, yaw)",
    "in a task: W/S go on/back, A/D and E/Q slide in its region; X aborts it",
    "refused: the cyan ghost is where it would work; G guides the hand there while W is held",
    "gamepad: left stick = W/S, A/D; right stick up/down = E/Q; buttons 0 = M, 1 = X, 2 = G",
]
LEGEND = [
    "blue dots: the task's TSR samples; green lines: its refined constraints",
    "yellow: the path A1-A2 planned; red: the bodies of a refusal, magenta pin: where they meet",
]
#: The keys as ``teleop --help`` and the session's start list them.
KEYS_TABLE = """keys (click the page first; a gamepad works too):
  W / S   forward +x / back -x     rotate mode: roll + / -    in a task: go on / back
  A / D   left +y / right -y       rotate mode: pitch + / -   in a task: slide in its region
  E / Q   up +z / down -z          rotate mode: yaw + / -     in a task: slide in its region
  M       switch move / rotate
  X       abort the active task (nothing to abort outside a task)
  G       after a refusal: guide the hand to the suggestion (the cyan ghost) while W is held
  gamepad left stick = W/S, A/D; right stick up/down = E/Q; buttons 0 = M, 1 = X, 2 = G"""
#: Behind real time by more than this (s), the caption says so.
LAG_SHOWN_S = 0.25
#: How long (simulated s) the caption says that X had nothing to abort.
NOTICE_S = 2.0


def _counts(counts: dict) -> str:
    return ", ".join(f"{kind} {count}" for kind, count in counts.items()) or "none"


def summary_line(summary: dict) -> str:
    """The one line a session ends with."""
    completed = summary["tasks_completed"]
    latencies = summary.get("activation_latency_ms") or []
    checks = f"{len(latencies)} checks (request to verdict {', '.join(f'{ms:.0f}' for ms in latencies)} ms)" if latencies else "no checks"
    return (
        f"teleop ended ({summary['ended']}) after {summary['wall_s']:.1f} s ({summary['sim_s']:.1f} s simulated): "
        f"{completed} task{'' if completed == 1 else 's'} completed, {summary['activations']} activations, {checks}; "
        f"at most {summary.get('max_behind_real_time_s', 0.0):.1f} s behind real time; "
        f"faults: {_counts(summary['faults'])}; refused connections: {_counts(summary['refused_connections'])}"
    )
