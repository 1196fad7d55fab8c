"""What the robot decided, in words a user understands (the captions of the live page and the replays).

:func:`body_phrase` turns a body label ``model::body`` into words ("the hand's finger", "the shelf's
sideboard") from the names alone; :func:`describe_reason` turns the planner's reason into one
sentence with the failed step first; :func:`describe_status` turns the state machine's ``status``
into a :class:`Caption`. How names become words: docs/design-notes.md.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

#: Words that name no part on their own (dropped when other words remain).
GENERIC_WORDS = {"link", "body", "geom", "geometry", "visual", "collision"}
_LABEL = re.compile(r"[\w.\-]+::[\w.\-]+")
_MEASURE = re.compile(r"(?:by|within) ([\d.]+ mm)")


@dataclass(frozen=True)
class Caption:
    """One line of the page: ``headline`` (the mode and state), ``detail`` (why, or what next) and
    ``kind``: default, checking, active, refused, completed, aborted, paused, guiding or walls.
    ``about``: what the reason is about in a few words (a pause's obstacle, "the forearm"), for the
    timeline's merged lines."""

    headline: str
    detail: str = ""
    kind: str = "default"
    about: str = ""


def words(name: str) -> list[str]:
    """The lower-case words of an identifier (split at anything not a letter or digit)."""
    return [word for word in re.split(r"[^A-Za-z0-9]+", name.lower()) if word]


def _is_index(word: str) -> bool:
    return word.isdigit() or len(word) == 1


def _common_prefix(names: list[list[str]]) -> list[str]:
    """The leading words that every name of ``names`` (two or more) starts with."""
    if len(names) < 2:
        return []
    prefix = []
    for column in zip(*names):
        if len(set(column)) != 1:
            break
        prefix.append(column[0])
    return prefix


def _part_words(name_words: list[str], model_words: list[str], prefix: list[str] = ()) -> list[str]:
    """The words of a part's name that say what it is: the model's name (or ``prefix``, the words
    every body of the model starts with) at the front removed, generic words and a trailing index
    dropped when a naming word remains."""
    for front in (model_words, list(prefix)):
        if front and name_words[: len(front)] == front and len(name_words) > len(front):
            rest = name_words[len(front) :]
            name_words = [front[-1]] + rest if all(_is_index(word) for word in rest) else rest  # "link 4", not "4"
    naming = [word for word in name_words if word not in GENERIC_WORDS and not _is_index(word)]
    if naming:
        name_words = [word for word in name_words if word not in GENERIC_WORDS]
        while name_words and _is_index(name_words[-1]) and len(name_words) > 1:
            name_words = name_words[:-1]
    return name_words


def _robot_role(handles, body_index) -> str:
    return "hand" if body_index in handles.hand_bodies else "arm"


def _possessive(owner: str, part: list[str]) -> str:
    if not part or part == words(owner):
        return f"the {owner}"
    if owner in part:  # the upper arm, not the arm's upper arm
        return f"the {' '.join(part)}"
    return f"the {owner}'s {' '.join(part)}"


def body_phrase(label: str, handles=None) -> str:
    """``model::body`` in words (see docs/design-notes.md); ``handles``
    (:class:`~sct_drake.scene.plant.SceneHandles`) tells the robot's hand and arm apart."""
    model, separator, body = label.partition("::")
    if not separator:
        model, body = "", model
    model_words, body_words = words(model), words(body)
    owner = " ".join(model_words) or "scene"
    prefix = []
    if handles is not None and handles.plant.HasModelInstanceNamed(model):
        plant, instance = handles.plant, handles.plant.GetModelInstanceByName(model)
        prefix = _common_prefix([words(plant.get_body(index).name()) for index in plant.GetBodyIndices(instance)])
        if instance == handles.robot and plant.HasBodyNamed(body, instance):
            owner = _robot_role(handles, plant.GetBodyByName(body, instance).index())
    if owner not in ("hand", "arm") and model_words and body_words == model_words[len(model_words) - len(body_words) :]:
        return f"the {owner}"  # the model's main body (shelf::shelf, drawer_cabinet::cabinet)
    if model.lower().startswith("world"):
        return "the world"
    return _possessive(owner, _part_words(body_words, model_words, prefix))


def joint_phrase(name: str, handles=None) -> str:
    """A joint's name in words, its index kept: ``arm8_joint_3`` of the arm is "the arm's joint 3"."""
    if handles is None or not handles.plant.HasJointNamed(name):
        return f"joint {name}"
    joint = handles.plant.GetJointByName(name)
    model_words = words(handles.plant.GetModelInstanceName(joint.model_instance()))
    owner = "hand" if any(joint.index() == j.index() for j in handles.hand_joints) else "arm"
    if joint.model_instance() != handles.robot:
        owner = " ".join(model_words)
    name_words = words(name)
    if name_words[: len(model_words)] == model_words:
        name_words = name_words[len(model_words) :]  # the index stays: which joint matters
    return _possessive(owner, name_words)


def _as_dict(reason) -> dict:
    return reason.to_dict() if hasattr(reason, "to_dict") else dict(reason)


def _collision_sentence(detail: str, bodies: list[str], handles) -> str:
    labels = _LABEL.findall(detail) or list(bodies)
    if handles is not None and len(labels) >= 2:
        robot = handles.plant.GetModelInstanceName(handles.robot)
        if labels[1].partition("::")[0] == robot and labels[0].partition("::")[0] != robot:
            labels[0], labels[1] = labels[1], labels[0]  # the robot's body first: it moves
    if not labels:
        return f"a collision ({detail})" if detail else "a collision"
    measure = _MEASURE.search(detail)
    if len(labels) == 1:
        text = f"{body_phrase(labels[0], handles)} would collide"
    elif "within" in detail:
        text = f"{body_phrase(labels[0], handles)} would pass within {measure.group(1) if measure else 'the clearance'} of {body_phrase(labels[1], handles)}"
    else:
        text = f"{body_phrase(labels[0], handles)} would hit {body_phrase(labels[1], handles)}"
    if "controller's path" in detail:
        text += " on the controller's path"
    return text


def reason_subject(reason, handles=None) -> str:
    """The body of a reason that is not the robot's (the obstacle: "the forearm"), in words; the
    first body if all are the robot's, "" if the reason names none."""
    reason = _as_dict(reason)
    labels = _LABEL.findall(reason.get("detail", "")) or list(reason.get("bodies") or ())
    if not labels:
        return ""
    if handles is None:
        return body_phrase(labels[-1])  # a reason names the robot's body first
    robot = handles.plant.GetModelInstanceName(handles.robot)
    others = [label for label in labels if label.partition("::")[0] != robot]
    return body_phrase((others or labels)[0], handles)


def describe_reason(reason, failed_step: str | None = None, handles=None, *, via: str | None = None) -> str:
    """The reason of a refusal (``{kind, detail, bodies}`` or a planner ``Reason``) as a sentence,
    with the failed step first. ``via``: the via point the failing connection was heading to."""
    reason = _as_dict(reason)
    kind, detail, bodies = reason.get("kind", ""), reason.get("detail", ""), reason.get("bodies", [])
    if kind == "collision":
        text = _collision_sentence(detail, bodies, handles)
    elif kind == "joint_limit":
        match = re.match(r"(.+?) (?:at its limit|outside its limits)", detail)
        names = [name.strip() for name in match.group(1).split(",")] if match else []
        if names:
            phrases = [joint_phrase(name, handles) for name in names]
            text = f"{' and '.join(phrases)} would reach {'its limit' if len(names) == 1 else 'their limits'}"
        else:
            text = f"a joint would reach its limit ({detail})"
    elif kind == "unreachable":
        target = f"the via point '{via}'" if via else "the task's next pose"
        text = f"the hand cannot reach {target} from here ({detail})"
    elif kind == "singularity":
        text = f"the arm would pass through a singular posture ({detail})"
    elif kind == "hand_aperture":
        text = f"the object does not fit in the open hand ({detail})"
    else:
        text = detail or kind or "no reason given"
    return f"{failed_step}: {text}" if failed_step else text


def describe_status(status: dict, handles=None, *, task: str | None = None, plan: dict | None = None, control_mode: str | None = None) -> Caption:
    """The ``status`` of the SCT state machine as a caption.

    ``task``: the task last active (a completed task's name; the status no longer has it);
    ``plan``: the JSON of the latest plan (``PlanResult.to_json()``), for a refusal's via point;
    ``control_mode``: "translation" or "rotation", what the joystick moves in the default mode.
    """
    reason = status.get("reason")
    visited = list(status.get("visited") or ())
    latency = status.get("activation_latency_s")
    if status.get("mode") == "ACTIVE" and status.get("paused"):
        paused = status["paused"]
        task = status.get("task") or task
        why = describe_reason(paused.get("reason") or {}, None, handles, via=paused.get("failed_via"))
        return Caption(
            f"PAUSED: {task} task, state '{status.get('sct_state')}': the arm holds",
            f"re-check failed: {why}; it goes on when a re-check passes (or abort)",
            "paused",
            about=reason_subject(paused.get("reason") or {}, handles),
        )
    if status.get("mode") == "ACTIVE":
        task = status.get("task") or task
        parts = [f"A1-A2 feasible: activated in {latency * 1e3:.0f} ms" if latency is not None else "activated"]
        if status.get("refinement_pending"):
            parts.append("refining the region (B3-B4)...")
        elif status.get("refinement_ready_s") is not None:
            parts.append("the refined region (B3-B4) constrains the hand")
        return Caption(f"ACTIVE: {task} task, state '{status.get('sct_state')}'", "; ".join(parts), "active")
    walls = status.get("walls") or {}
    if walls.get("holding"):
        wall, body = (walls.get("pair") or ["the virtual walls", "the arm"])[:2]
        distance = walls.get("distance_m")
        near = f"within {distance * 100:.1f} cm of" if distance is not None else "into"
        return Caption("DEFAULT: the virtual walls hold the arm", f"moving on would bring {body} {near} {wall}; move another way to go on", "walls")
    if reason:
        refused = reason.get("task") or task
        headline = f"REFUSED: shared control stays off for the {refused}"
        if latency is not None:
            headline += f" (checked in {latency * 1e3:.0f} ms)"
        why = describe_reason(reason, reason.get("failed_step"), handles, via=(plan or {}).get("failed_via"))
        return _with_guidance(Caption(headline, why, "refused", about=reason_subject(reason, handles)), status, refused)
    if visited and visited[-1] == "completed":
        done = visited[:-1]
        while "completed" in done:
            done = done[done.index("completed") + 1 :]
        return Caption(f"DEFAULT: the {task + ' task' if task else 'task'} was completed", " > ".join(done + ["completed"]), "completed")
    if visited and visited[-1] == "aborted":
        return Caption(f"DEFAULT: the {task + ' task' if task else 'task'} was aborted", "shared control is off until the hand moves away", "aborted")
    moves = f" ({control_mode})" if control_mode else ""
    return Caption("DEFAULT: you move the hand" + moves, "near an object, its task is checked before shared control starts", "default")


def _with_guidance(refused: Caption, status: dict, task: str | None) -> Caption:
    """The refusal's caption with the guidance to the fallback's suggestion (``sct_drake.systems.guidance``)."""
    guidance = status.get("guidance")
    if not guidance or guidance.get("task") != task:
        return refused
    phase, suggestion = guidance.get("phase"), status.get("suggestion")
    if phase == "searching":
        return Caption(refused.headline, f"{refused.detail}; looking for a place nearby from which it would work...", "refused")
    if phase == "none":
        return Caption(refused.headline, f"{refused.detail}; no place nearby found ({guidance.get('reason')})", "refused")
    from sct_drake.planning.fallback import Suggestion, suggestion_in_words

    where = suggestion_in_words(Suggestion(**suggestion)) if suggestion else "the suggested pose"
    if phase == "guiding":
        return Caption(
            f"DEFAULT: guiding the hand to where the {task} task is feasible",
            f"{where}; push forward to go on (your speed), release to stop, any other input or abort leaves",
            "guiding",
        )
    return Caption(refused.headline, f"{refused.detail}; feasible from {where}: press guide and push forward to go there", "refused")


class WatchedPlanner:
    """A :class:`~sct_drake.systems.planner.Planner` that tells its callers about every plan:
    ``before(task_id)`` as the check starts (to show it as it happens) and ``after(q_full, result)``
    once it is done; ``requests`` keeps every ``(q_full, result)``. Anything else is the wrapped
    planner's (``tasks()``, ``model``, ``connector``, ...)."""

    def __init__(self, planner, *, before=None, after=None):
        self._planner = planner
        self.before = before
        self.after = after
        self.requests: list = []

    def plan(self, task_id: str, q_full, **kwargs):
        if self.before is not None:
            self.before(task_id)
        result = self._planner.plan(task_id, q_full, **kwargs)
        q_full = tuple(float(value) for value in q_full)
        self.requests.append((q_full, result))
        if self.after is not None:
            self.after(q_full, result)
        return result

    def tasks_at(self, q_full):
        return self._planner.tasks_at(q_full)

    def latest_json(self) -> dict | None:
        """The JSON of the latest plan (``to_json()``), or None before any."""
        return self.requests[-1][1].to_json() if self.requests else None

    def __getattr__(self, name):
        return getattr(self._planner, name)
