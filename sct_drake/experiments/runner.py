"""Running a sweep's trials: in local worker processes or on a Dask cluster, with a progress line.

:func:`run_local` runs trials in ``spawn`` worker processes (watchdogs, Ctrl-C handling, pool
restarts after a crash); :func:`connect_dask` and :func:`run_dask` run them on a Dask cluster
(address checked by :func:`parse_scheduler_address`, bounded connection). Both hand every outcome to
the caller's ``handle_result`` or ``handle_error`` in the main process; :class:`Progress` is the
progress line. Signals, restarts and Dask's checks: docs/design-notes.md.
"""

from __future__ import annotations

import asyncio
import concurrent.futures as cf
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
from concurrent.futures.process import BrokenProcessPool

from sct_drake.errors import OptionError
from sct_drake.experiments.table1.metrics import valid_rows
from sct_drake.experiments.table1.trial_log import parse_bool

MAX_POOL_RESTARTS = 3
#: How often a worker process checks that the main process is still its parent (s).
WATCHDOG_INTERVAL_S = 0.25
#: Connecting to a Dask scheduler takes at most this long in all, handshake included (s).
DASK_CONNECT_TIMEOUT_S = 10.0
#: A Dask scheduler without a worker for this long is refused (s); a test may lower it.
DASK_WORKER_WAIT_S = 30.0
#: The transports of Dask's that reach a scheduler over the network; besides them ``inproc://``
#: (Dask's in-process transport) is taken for a scheduler of this very process only, such as a
#: ``LocalCluster(processes=False)``. ``ucx://`` (it needs UCX) is not taken.
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss")
_ADDRESS_FORM = "[tcp://]HOST:PORT (or tls://, ws://, wss://)"


# --------------------------------------------------------------------------------------------
# progress


class Progress:
    """``[done/total] pct  rate  eta  failed k  predicted k`` on a stream (stderr)."""

    def __init__(self, total: int, done: int, stream=None, enabled: bool = True):
        self.total, self.done, self.resumed = total, done, done
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = time.perf_counter()
        self.failed = self.predicted = self.errors = self.invalid = 0
        self._step = max(1, total // 20)
        self._open_line = False

    def update(self, row: dict | None) -> None:
        self.done += 1
        if row is None:
            self.errors += 1
        elif not valid_rows([row]):
            self.invalid += 1
        else:
            self.failed += bool(parse_bool(row.get("failed")))
            self.predicted += bool(parse_bool(row.get("predicted_fail")))
        if self.enabled and (self.tty or self.done == self.total or (self.done - self.resumed) % self._step == 0):
            self._write()

    def _write(self) -> None:
        run = self.done - self.resumed
        elapsed = time.perf_counter() - self.start
        pct = 100.0 * self.done / self.total if self.total else 100.0
        rate = f"{elapsed / run:.1f} s/trial" if run else "-"
        eta = _hms(elapsed / run * (self.total - self.done)) if run else "-"
        text = (
            f"[{self.done}/{self.total}] {pct:3.0f}%  {rate}  elapsed {_hms(elapsed)}  eta {eta}  "
            f"failed {self.failed}  predicted-fail {self.predicted}"
            + (f"  invalid {self.invalid}" if self.invalid else "")
            + (f"  errors {self.errors}" if self.errors else "")
        )
        if self.tty:
            self.stream.write("\r" + text + "\033[K")
            self._open_line = True
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def message(self, text: str) -> None:
        """A log line that does not tear the bar."""
        if self._open_line:
            self.stream.write("\n")
            self._open_line = False
        self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self._open_line:
            self.stream.write("\n")
            self.stream.flush()
            self._open_line = False


def _hms(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


# --------------------------------------------------------------------------------------------
# execution


def _worker_init(parent_pid: int | None = None) -> None:
    # Ctrl-C reaches the whole process group: let the main process alone decide what to stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if parent_pid is not None:
        threading.Thread(target=_watch_parent, args=(parent_pid,), name="sct-drake-parent-watchdog", daemon=True).start()


def _watch_parent(parent_pid: int) -> None:
    """Exit the worker process at once when ``parent_pid`` is no longer its parent (the main
    process died, e.g. by SIGKILL, and the worker was re-parented)."""
    while os.getppid() == parent_pid:
        time.sleep(WATCHDOG_INTERVAL_S)
    os._exit(1)


class SigtermAsInterrupt:
    """Within the block, SIGTERM raises KeyboardInterrupt in the main thread (restored after)."""

    def __enter__(self):
        self._previous = None
        if threading.current_thread() is threading.main_thread():

            def handler(signum, frame):
                raise KeyboardInterrupt(f"signal {signum}")

            self._previous = signal.signal(signal.SIGTERM, handler)
        return self

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGTERM, self._previous)
        return False


def _terminate_pool(executor: cf.ProcessPoolExecutor) -> None:
    processes = list((getattr(executor, "_processes", None) or {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5)


def run_local(specs, trial_function, workers, handle_result, handle_error, log) -> None:
    """Run ``specs`` on a spawn-context process pool; re-queue the trials of a broken pool."""
    context = multiprocessing.get_context("spawn")
    queue = list(specs)
    restarts = 0
    while queue:
        executor = cf.ProcessPoolExecutor(max_workers=min(workers, len(queue)), mp_context=context, initializer=_worker_init, initargs=(os.getpid(),))
        broken: list = []
        try:
            futures = {executor.submit(trial_function, spec): spec for spec in queue}
            for future in cf.as_completed(futures):
                spec = futures[future]
                try:
                    result = future.result()
                except BrokenProcessPool:
                    broken.append(spec)
                    continue
                except Exception as error:  # noqa: BLE001 - a trial's bug must not stop the sweep
                    handle_error(spec, error)
                    continue
                handle_result(spec, result)
        except BaseException:
            _terminate_pool(executor)
            raise
        executor.shutdown(wait=True)
        queue = broken
        if queue:
            restarts += 1
            if restarts > MAX_POOL_RESTARTS:
                for spec in queue:
                    handle_error(spec, RuntimeError("a worker process died while running this trial (pool broken too often)"))
                return
            log(f"a worker process died; re-queueing {len(queue)} unfinished trials on a fresh pool ({restarts}/{MAX_POOL_RESTARTS})")


def parse_scheduler_address(address: str) -> tuple[str, str, int]:
    """``(scheme, host, port)`` of a ``--scheduler`` address, ``[SCHEME://]HOST:PORT`` (scheme
    tcp by default, one of :data:`SCHEDULER_SCHEMES`; an IPv6 host in brackets), checked without
    connecting: :class:`OptionError` naming ``--scheduler`` for another scheme, an empty host, or a
    port that is not a number in 1..65535. An ``inproc://`` address of a scheduler of this process
    is ``("inproc", its location, 0)``; any other ``inproc://`` address is refused."""
    text = address.strip()
    scheme, separator, location = text.partition("://")
    if not separator:
        scheme, location = "tcp", text
    scheme = scheme.lower()
    where = f"--scheduler '{address}'"
    if scheme == "inproc":
        if not _inproc_scheduler(location):
            raise OptionError(
                f"{where}: no Dask scheduler of this process listens there (inproc:// is Dask's in-process "
                f"transport: only the process that runs the scheduler reaches it); the address must be {_ADDRESS_FORM}"
            )
        return scheme, location, 0
    if scheme not in SCHEDULER_SCHEMES:
        raise OptionError(f"{where}: unknown scheme '{scheme}://'; the address must be {_ADDRESS_FORM}")
    location = location.rstrip("/")
    if location.startswith("["):  # [IPv6]:PORT
        host, closed, rest = location[1:].partition("]")
        if not closed or not rest.startswith(":"):
            raise OptionError(f"{where}: not an address of the form {_ADDRESS_FORM}")
        port_text = rest[1:]
    else:
        host, colon, port_text = location.rpartition(":")
        if not colon or ":" in host:
            raise OptionError(
                f"{where}: not an address of the form {_ADDRESS_FORM} (an IPv6 host goes in brackets)"
                if ":" in host
                else f"{where}: not an address of the form {_ADDRESS_FORM}"
            )
    if not host:
        raise OptionError(f"{where}: the host is empty; the address must be {_ADDRESS_FORM}")
    if not port_text.isascii() or not port_text.isdigit():
        raise OptionError(f"{where}: the port '{port_text}' is not a number; the address must be {_ADDRESS_FORM}")
    port = int(port_text)
    if not 1 <= port <= 65535:
        raise OptionError(f"{where}: port {port} is not in 1..65535")
    return scheme, host, port


def _inproc_scheduler(location: str) -> bool:
    """Whether a Dask server of this process listens at ``inproc://location``."""
    try:
        from distributed.comm.inproc import global_manager
    except ImportError:
        return False
    try:
        return global_manager.get_listener_for(location) is not None
    except (ValueError, TypeError):  # not IP/PID/N, or another process's
        return False


def is_loopback(host: str) -> bool:
    """Whether ``host`` is this machine's loopback: a loopback address, ``localhost``, or a name
    whose every address is a loopback one (a name that does not resolve is not)."""
    import ipaddress

    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    if host.lower() == "localhost":
        return True
    try:
        infos = socket.getaddrinfo(host, None)
    except (OSError, UnicodeError):
        return False
    addresses = {info[4][0].split("%", 1)[0] for info in infos}
    try:
        return bool(addresses) and all(ipaddress.ip_address(a).is_loopback for a in addresses)
    except ValueError:
        return False


def untrusted_scheduler_warning(address: str) -> str | None:
    """The one-line warning for a scheduler beyond this machine's loopback reached without
    ``tls://`` (Dask unpickles what its workers send: whoever runs a worker on it, or sits on the
    network between, runs code here); None on the loopback, in this process, or over TLS."""
    scheme, host, _ = parse_scheduler_address(address)
    if scheme in ("tls", "wss", "inproc") or is_loopback(host):
        return None
    return (
        f"sct-drake: warning: --scheduler '{address}' is not a loopback address and is not reached over tls://: the results "
        f"its workers send are unpickled here, so whoever can run a worker there, or sits on the network between, "
        f"can run code on this machine"
    )


def connect_dask(address: str, timeout: float | None = None, *, worker_wait: float | None = None, log=None):
    """A ``dask.distributed.Client`` of the scheduler at ``address``, with at least one worker.

    :class:`OptionError` naming ``--scheduler`` for an address that is not
    ``[SCHEME://]HOST:PORT`` (:func:`parse_scheduler_address`, checked before connecting);
    without dask; when it cannot connect within ``timeout`` seconds in all (default
    :data:`DASK_CONNECT_TIMEOUT_S`; the message says why: refused, unreachable, unknown host, not a
    Dask scheduler); when the scheduler has no worker after ``worker_wait`` seconds (default
    :data:`DASK_WORKER_WAIT_S`). A scheduler on another host reached without TLS is taken with a
    one-line warning (:func:`untrusted_scheduler_warning`) through ``log`` (default: stderr)."""
    scheme, host, port = parse_scheduler_address(address)
    try:
        from dask.distributed import Client
    except ImportError:
        raise OptionError("--scheduler needs dask.distributed: pip install 'sct-drake[dask]'") from None
    deadline = time.monotonic() + (DASK_CONNECT_TIMEOUT_S if timeout is None else timeout)
    where = f"the Dask scheduler at '{address}'"
    try:  # the TCP connection first (the network schemes run over TCP): a refusal is then told at once
        if scheme != "inproc":
            socket.create_connection((host, port), timeout=max(0.1, min(5.0, deadline - time.monotonic()))).close()
    except socket.gaierror as error:
        raise OptionError(f"cannot connect to {where}: unknown host '{host}' ({error.strerror or error})") from None
    except ConnectionRefusedError:
        raise OptionError(f"cannot connect to {where}: connection refused (nothing listens on port {port})") from None
    except (TimeoutError, socket.timeout):
        raise OptionError(f"cannot connect to {where}: unreachable (no answer within 5 s)") from None
    except OSError as error:
        raise OptionError(f"cannot connect to {where}: unreachable ({error.strerror or error})") from None
    kind = _dask_identity(address, deadline)
    if kind != "Scheduler":
        raise OptionError(f"--scheduler '{address}' is not a Dask scheduler ({kind})")
    try:
        client = Client(address, timeout=f"{max(1.0, deadline - time.monotonic()):.1f}s")
    except (OSError, TimeoutError, ValueError) as error:
        raise OptionError(f"cannot connect to {where}: {error}") from None
    wait = DASK_WORKER_WAIT_S if worker_wait is None else worker_wait
    try:
        client.wait_for_workers(1, timeout=wait)
    except (TimeoutError, asyncio.TimeoutError):
        client.close()
        raise OptionError(f"--scheduler: {where} has no workers after {wait:g} s (start one with: dask worker {address})") from None
    except BaseException:
        client.close()
        raise
    warning = untrusted_scheduler_warning(address)
    if warning:
        (log or (lambda message: print(message, file=sys.stderr, flush=True)))(warning)
    return client


def _dask_identity(address: str, deadline: float) -> str:
    """What answers at ``address``: "Scheduler" (a Dask server's ``identity`` type), or why
    nothing does, all within ``deadline`` (a server that accepts and stays silent is cut off)."""
    from distributed.comm import connect

    stage = ["connect"]

    async def ask():
        comm = await connect(address, timeout=max(0.1, deadline - time.monotonic()))  # handshake included
        stage[0] = "identity"
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    try:
        reply = asyncio.run(asyncio.wait_for(ask(), timeout=max(0.1, deadline - time.monotonic())))
    except (asyncio.TimeoutError, TimeoutError):
        if stage[0] == "connect":
            return "it accepted the connection but sent no Dask handshake in time"
        return "it sent no answer to an identity request in time"
    except Exception as error:  # noqa: BLE001 - whatever the other end sent, it is no Dask scheduler
        if stage[0] == "connect" and isinstance(error, (OSError, ValueError)):
            raise OptionError(f"cannot connect to the Dask scheduler at '{address}': {' '.join(str(error).split())[:200]}") from None
        return f"it answered, but not in Dask's protocol ({type(error).__name__})"
    if isinstance(reply, dict) and reply.get("type"):
        return str(reply["type"]) if reply["type"] == "Scheduler" else f"a Dask {reply['type']}"
    return f"it answered {str(reply)[:80]!r} to an identity request"


def run_dask(specs, trial_function, client, handle_result, handle_error, log) -> None:
    """Run ``specs`` on the cluster of ``client``; cancel what is left when interrupted."""
    from dask.distributed import as_completed

    futures = {}
    try:
        log(f"dask: scheduler {client.scheduler.address}, {len(client.scheduler_info().get('workers', {}))} workers")
        for spec in specs:
            future = client.submit(trial_function, spec, pure=False, key=f"sct-trial-{spec.trial_id}-{time.time_ns()}")
            futures[future.key] = (future, spec)
        for future in as_completed([f for f, _ in futures.values()]):
            spec = futures[future.key][1]
            try:
                result = future.result()
            except Exception as error:  # noqa: BLE001
                handle_error(spec, error)
                continue
            handle_result(spec, result)
    except BaseException:
        client.cancel([f for f, _ in futures.values()], force=True)
        raise
