"""Re-checks of an active SCT while the scene changes (the paper's sec. VII "dynamic
obstacles"), for :class:`~sct_drake.systems.shared_control.SharedControlStateMachine`.

While a task is active, A1-A2 run again for the states still to come (``Planner.recheck``) when an
object or obstacle moved more than ``recheck_move_m`` and, with obstacles or while paused, every
``recheck_period_s``. Verdicts never block the loop (the refinement's policies apply). A failing
verdict pauses the SCT until one passes; a passing one may re-anchor it where its object moved.
When re-checks are asked and how verdicts apply: docs/design-notes.md.
"""

from __future__ import annotations

import time
from concurrent.futures import Future
from dataclasses import dataclass, replace

import numpy as np

from sct_drake.planning.remaining import handled
from sct_drake.systems.activation import POLICIES, WorkerThread


@dataclass(frozen=True)
class PendingRecheck:
    """A re-check on its way: asked at (simulated, wall) ``asked_at`` for activation number
    ``activation``; ready at simulated ``ready_at`` (deferred, synchronous) or when ``future`` is done."""

    asked_at: tuple[float, float]
    activation: int
    ready_at: float | None = None
    result: object | None = None
    future: Future | None = None

    def __deepcopy__(self, memo) -> "PendingRecheck":
        return self


@dataclass(frozen=True)
class RecheckState:
    """The re-checks of the run, in the state machine's abstract state (immutable).

    ``asked_at``: simulated time of the last request; ``positions``: ``((id, xyz), ...)`` of the
    watched objects and obstacles then; ``paused``: the failing verdict's JSON (with ``since``)
    while the SCT is paused, else None; ``count``, ``pauses``, ``resumes``, ``reanchored``:
    counters of the run; ``paused_s``: simulated time spent paused (closed pauses); ``last``:
    the latest verdict's JSON; ``max_ms``: the slowest re-check's compute time."""

    asked_at: float = -np.inf
    positions: tuple = ()
    pending: PendingRecheck | None = None
    paused: dict | None = None
    count: int = 0
    pauses: int = 0
    resumes: int = 0
    reanchored: int = 0
    paused_s: float = 0.0
    last: dict | None = None
    max_ms: float = 0.0

    def __deepcopy__(self, memo) -> "RecheckState":
        return self

    def summary(self, now: float) -> dict:
        """The ``rechecks`` of the status and of ``simulate --json``."""
        paused_s = self.paused_s + (now - self.paused["since"] if self.paused else 0.0)
        return {
            "count": self.count,
            "pauses": self.pauses,
            "resumes": self.resumes,
            "reanchored": self.reanchored,
            "paused_s": paused_s,
            "paused": self.paused is not None,
            "max_ms": self.max_ms,
            "last": self.last,
        }


def _moved(before: tuple, now: tuple) -> float:
    """The largest displacement of a watched body between two ``positions`` tuples (inf if the set changed)."""
    if [name for name, _ in before] != [name for name, _ in now]:
        return np.inf
    return max((float(np.linalg.norm(np.subtract(a, b))) for (_, a), (_, b) in zip(before, now)), default=0.0)


class Rechecker:
    """Asks for re-checks and delivers their verdicts per the policy (docs/design-notes.md)."""

    def __init__(self, planner, settings, *, worker_planner=None):
        policy = settings.refinement
        if policy not in POLICIES:
            raise ValueError(f"re-check policy must be one of {', '.join(POLICIES)}, got '{policy}'")
        if policy == "background" and worker_planner is None:
            policy = "deferred"  # no planner of its own for a worker: computed in the update (the diagram always gives one)
        self.planner, self.policy = planner, policy
        self.period_s, self.move_m = settings.recheck_period_s, settings.recheck_move_m
        self.delay_s = 0.0 if policy == "synchronous" else settings.recheck_delay_s
        self.margin_m, self.horizon_s = settings.recheck_margin_m, settings.recheck_horizon_s
        self._worker = worker_planner
        # The scenario's recheck_periodic; None: periodic when the scene has obstacles, which
        # watched() sees (until then periodic).
        self._periodic_setting = settings.recheck_periodic
        self._periodic = True if settings.recheck_periodic is None else settings.recheck_periodic
        self._executor = WorkerThread("sct-recheck") if policy == "background" else None

    def watched(self, context, handles, state) -> tuple:
        """``((id, xyz), ...)`` of the objects and obstacles in ``context`` (a context of
        ``handles.plant``), less the grasped object."""
        sct = state.sct
        grasped = sct.task.object_id if handled(sct, state.state_index) else None
        if self._periodic_setting is None:
            self._periodic = bool(handles.obstacles)
        return tuple((name, tuple(frame.CalcPoseInWorld(context).translation())) for name, frame in handles.model_frames.items() if name != grasped)

    def started(self, now: float, positions: tuple, rechecks: RecheckState) -> RecheckState:
        """At an activation: the next re-check a period from now (the activation's check just passed)."""
        return replace(rechecks, asked_at=now, positions=positions, pending=None, paused=None)

    def ended(self, now: float, rechecks: RecheckState) -> RecheckState:
        """When the task ends (completed, aborted): no pause, nothing pending."""
        paused_s = rechecks.paused_s + (now - rechecks.paused["since"] if rechecks.paused else 0.0)
        return replace(rechecks, pending=None, paused=None, paused_s=paused_s)

    def _ask(self, state, q_full, v_full, now: float) -> PendingRecheck:
        args = (state.sct, state.state_index, tuple(state.b), np.array(q_full))
        kwargs = {"v_full": np.array(v_full), "margin_m": self.margin_m, "horizon_s": self.horizon_s}
        asked = (float(now), time.perf_counter())
        if self.policy == "background":
            return PendingRecheck(asked, state.activations, future=self._executor.submit(self._worker.recheck, *args, **kwargs))
        return PendingRecheck(asked, state.activations, ready_at=now + self.delay_s, result=self.planner.recheck(*args, **kwargs))

    def _verdict(self, pending: PendingRecheck, now: float):
        if pending.future is None:
            return pending.result if now >= pending.ready_at - 1e-9 else None
        if not pending.future.done():
            return None
        return pending.future.result() if pending.future.exception() is None else False

    def step(self, state, *, now: float, q_full, v_full, positions: tuple):
        """The active machine state with the latest verdict applied (pause, resume, re-anchor) and
        a new re-check asked when one is due. Never waits (docs/design-notes.md)."""
        rechecks = state.recheck
        if rechecks.pending is not None:
            verdict = self._verdict(rechecks.pending, now)
            if verdict is False:  # the worker failed: no verdict, ask again
                rechecks = replace(rechecks, pending=None)
            elif verdict is not None:
                stale = rechecks.pending.activation != state.activations
                rechecks = replace(rechecks, pending=None)
                if not stale:
                    state, rechecks = self._apply(state, rechecks, verdict, now)
        moved = _moved(rechecks.positions, positions)
        due = self._periodic and now - rechecks.asked_at >= self.period_s - 1e-9
        if rechecks.pending is None and (
            due or moved > self.move_m or rechecks.paused is not None and now - rechecks.asked_at >= self.period_s - 1e-9
        ):
            rechecks = replace(rechecks, pending=self._ask(state, q_full, v_full, now), asked_at=now, positions=positions, count=rechecks.count + 1)
        return replace(state, recheck=rechecks)

    @staticmethod
    def _apply(state, rechecks: RecheckState, verdict, now: float):
        summary = verdict.to_json()
        rechecks = replace(rechecks, last=summary, max_ms=max(rechecks.max_ms, summary["time_s"] * 1e3))
        if not verdict.feasible:
            if rechecks.paused is None:
                rechecks = replace(rechecks, paused=summary | {"since": now}, pauses=rechecks.pauses + 1)
            else:
                rechecks = replace(rechecks, paused=summary | {"since": rechecks.paused["since"]})
            return state, rechecks
        if rechecks.paused is not None:
            rechecks = replace(rechecks, paused=None, resumes=rechecks.resumes + 1, paused_s=rechecks.paused_s + now - rechecks.paused["since"])
        if verdict.sct is not None:  # the object moved: the SCT follows it
            state = replace(state, sct=verdict.sct, pending=None)
            rechecks = replace(rechecks, reanchored=rechecks.reanchored + 1)
        return state, rechecks
