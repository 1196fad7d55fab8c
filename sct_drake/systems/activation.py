"""How an activated SCT gets its refined region: at once, after a fixed simulated delay, or when a
background worker has it (the paper's sec. VI-D: "the initialization of shared control with the
single path computed in Step A1-A2, which is then replaced with the entire region soon
afterwards").

Three policies (``StateMachineSettings.refinement``): ``synchronous`` (B3-B5 inside the activation
request), ``deferred`` (activated at once on the narrow region, the refined one in force
``refinement_delay_s`` of simulated time later; the default) and ``background`` (B3-B5 in a worker
thread; teleop). The swap is continuous. Details: docs/design-notes.md.
"""

from __future__ import annotations

import queue
import threading
import time
from concurrent.futures import Future
from dataclasses import dataclass

POLICIES = ("synchronous", "deferred", "background")


class WorkerThread:
    """One daemon thread that runs the calls submitted to it in order, each giving a ``Future``
    (``ThreadPoolExecutor(max_workers=1)`` but for exit: the interpreter joins an executor's
    threads before it exits, so a search still running would hold up the end of a session; a
    daemon thread is left behind). Started at the first submit."""

    def __init__(self, name: str):
        self._name = name
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._shut = False

    def submit(self, call, /, *args, **kwargs) -> Future:
        future: Future = Future()
        with self._lock:
            if self._shut:
                raise RuntimeError(f"{self._name}: submit after shutdown")
            if self._thread is None:
                self._thread = threading.Thread(target=self._work, name=self._name, daemon=True)
                self._thread.start()
            self._queue.put((future, call, args, kwargs))
        return future

    def _work(self) -> None:
        while (item := self._queue.get()) is not None:
            future, call, args, kwargs = item
            if not future.set_running_or_notify_cancel():
                continue
            try:
                future.set_result(call(*args, **kwargs))
            except BaseException as error:  # noqa: BLE001 (the caller reads it from the future)
                future.set_exception(error)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """No more submits; ``cancel_futures``: the calls not started are cancelled; ``wait``: until
        the running one is done."""
        with self._lock:
            self._shut = True
            thread = self._thread
        if cancel_futures:
            while True:
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
                if item is not None:
                    item[0].cancel()
        self._queue.put(None)
        if wait and thread is not None:
            thread.join()


@dataclass(frozen=True)
class PendingRefinement:
    """A refined plan on its way: ready at simulated time ``ready_at`` (deferred) or when
    ``future`` is done (background); ``activated_at``: (simulated, wall) time of the activation."""

    activated_at: tuple[float, float]
    ready_at: float | None = None
    result: object | None = None
    future: Future | None = None

    def __deepcopy__(self, memo) -> "PendingRefinement":
        return self  # immutable once made (a future is a handle, shared by the state's copies)


class ActivationPolicy:
    """Makes the activation plan and delivers its refinement per the policy (docs/design-notes.md)."""

    def __init__(self, planner, policy: str, *, delay_s: float = 0.1, worker_planner=None):
        if policy not in POLICIES:
            raise ValueError(f"refinement policy must be one of {', '.join(POLICIES)}, got '{policy}'")
        if policy == "background" and worker_planner is None:
            raise ValueError("the background refinement needs a worker planner of its own (its own planning model)")
        self.planner = planner
        self.policy = policy
        self.delay_s = float(delay_s)
        self._worker_planner = worker_planner
        self._executor = WorkerThread("sct-refinement") if policy == "background" else None

    def activate(self, task_id: str, q_full, now: float):
        """``(plan, pending, latency_s)``: the plan whose SCT activates now, the refinement still to
        come (or None) and the wall time the activation took."""
        start = time.perf_counter()
        if self.policy == "synchronous":
            result = self.planner.plan(task_id, q_full)
            return result, None, time.perf_counter() - start
        result = self.planner.plan(task_id, q_full, narrow=True)
        latency = time.perf_counter() - start
        if result.sct is None:
            return result, None, latency
        activated_at = (float(now), time.perf_counter())
        if self.policy == "deferred":
            refined = self.planner.refinement_for(result, q_full)
            return result, PendingRefinement(activated_at, ready_at=now + self.delay_s, result=refined), latency
        future = self._executor.submit(self._worker_planner.refinement_for, result, q_full.copy())
        return result, PendingRefinement(activated_at, future=future), latency

    def off_loop(self, call, now: float, *, delay_s: float) -> PendingRefinement:
        """``call(planner)`` off the control loop by the same policy (the guidance's fallback search,
        ``sct_drake.systems.guidance``): ``synchronous``, in force at once; ``deferred``, computed now
        and in force ``delay_s`` of simulated time later; ``background``, on the worker planner in
        the worker thread (after whatever was queued there first). Its result comes with :meth:`ready`."""
        activated_at = (float(now), time.perf_counter())
        if self.policy == "background":
            return PendingRefinement(activated_at, future=self._executor.submit(call, self._worker_planner))
        return PendingRefinement(activated_at, ready_at=now + (delay_s if self.policy == "deferred" else 0.0), result=call(self.planner))

    def ready(self, pending: PendingRefinement, now: float):
        """``(refined plan, ready after s)`` if the refinement is in force at ``now``, else None
        (never waits). ``ready after``: simulated seconds (deferred) or wall seconds (background)
        since the activation. A worker that failed gives ``(None, s)``: the narrow region stays."""
        if pending.future is None:
            return (pending.result, now - pending.activated_at[0]) if now >= pending.ready_at - 1e-9 else None
        if not pending.future.done():
            return None
        if pending.future.exception() is not None:  # the narrow region stays in force
            return None, time.perf_counter() - pending.activated_at[1]
        return pending.future.result(), time.perf_counter() - pending.activated_at[1]


#: Bins of the update-time histogram: upper edges 0.01 ms * 1.1^k (10% resolution, up to ~1 s).
_BIN_RATIO = 1.1
_FIRST_EDGE_MS = 0.01
_BINS = 121


def record_update_time(histogram: tuple, max_ms: float, elapsed_ms: float) -> tuple[tuple, float]:
    """The histogram (a tuple of counts) and maximum with one more update of ``elapsed_ms``."""
    import math

    counts = list(histogram) if histogram else [0] * _BINS
    k = 0 if elapsed_ms <= _FIRST_EDGE_MS else min(_BINS - 1, math.ceil(math.log(elapsed_ms / _FIRST_EDGE_MS, _BIN_RATIO)))
    counts[k] += 1
    return tuple(counts), max(max_ms, elapsed_ms)


def update_time_summary(histogram: tuple, max_ms: float) -> dict | None:
    """``{p50, p99, max}`` in ms (percentiles to the histogram's 10% resolution; None before any)."""
    total = sum(histogram) if histogram else 0
    if not total:
        return None
    summary, cumulative = {}, 0
    wanted = [("p50", 0.5), ("p99", 0.99)]
    for k, count in enumerate(histogram):
        cumulative += count
        while wanted and cumulative >= wanted[0][1] * total:
            summary[wanted.pop(0)[0]] = min(_FIRST_EDGE_MS * _BIN_RATIO**k, max_ms)
    summary["max"] = max_ms
    return summary
