"""Dask for the campaign: a client on an embedded `LocalCluster` (one single-threaded worker
process per core, on 127.0.0.1) or on an existing cluster's scheduler; cases go out with
`Client.map` and come back through `as_completed`. Scheduling, retries after a lost worker and
data transfer are Dask's; this module only reports progress and hands each row on.

Every worker loads numba's caches once, when it joins (`WarmUp`, a worker plugin), and runs with
OPENBLAS_NUM_THREADS=1 (and OMP/MKL): one BLAS thread per single-threaded worker, so two
workers on two cores do not oversubscribe them. The embedded cluster's workers get that from their
nanny's environment; the workers of an existing cluster are started by whoever runs it (dask's
nannies set the same variables by default, `distributed.nanny.pre-spawn-environ`).
"""
from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from .case import Case, one_line, run_case, warm_up
from .errors import CampaignError
from .worker_death import PARENT_ENV

WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
CONNECT_TIMEOUT_S = 30
WORKERS_TIMEOUT_S = 60


def _warm_worker() -> str:
    for key, value in WORKER_ENV.items():
        os.environ.setdefault(key, value)     # for libraries loaded from now on
    t0 = time.perf_counter()
    warm_up()
    return f"{time.perf_counter() - t0:.2f}"


try:
    from distributed import WorkerPlugin
except ImportError:      # pragma: no cover - the 'campaign' extra is missing; `client` says so
    WorkerPlugin = object


class WarmUp(WorkerPlugin):
    """On every worker, present and future: numba caches and the codec loaded before its first
    case (in a thread: the worker's event loop keeps answering the scheduler meanwhile)."""

    name = "vehcan-campaign-warm-up"

    async def setup(self, worker) -> None:
        await asyncio.get_running_loop().run_in_executor(None, _warm_worker)


def _sync_cancel_race(record: logging.LogRecord) -> bool:
    """False for distributed's own error when an interrupt (Ctrl-C, SIGTERM) lands inside
    ``Client.sync`` before its future exists: the cancel callback it then schedules on the event
    loop's thread fails with a NameError that tornado logs as a traceback, at once, before this
    process's shutdown can quiet the logs (distributed 2026.11, `distributed.utils.sync`)."""
    exc = record.exc_info[1] if record.exc_info else None
    return not (isinstance(exc, NameError) and "sync.<locals>.cancel" in record.getMessage())


def _quiet_logs() -> None:
    """Dask's shutdown of interrupted work logs errors nobody needs to read."""
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Worker processes started meanwhile inherit SIGINT ignored: a Ctrl-C on the terminal
    reaches the whole process group, and only this process should answer it (with one line,
    results kept), not the workers with tracebacks. Only an ignored disposition survives the
    workers' exec (a blocked mask or a handler does not), so a Ctrl-C during the cluster's start
    itself (about a second) is lost: press it again."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise CampaignError("sim-ecu campaign needs Dask: pip install 'vehcan[campaign]'") from None
    return distributed


@contextlib.contextmanager
def client(*, workers: int | None = None, scheduler: str | None = None, warm: bool = True,
           processes: bool = True) -> Iterator[object]:
    """A `distributed.Client`: on ``scheduler`` (an address, e.g. tcp://10.0.0.5:8786), else on a
    LocalCluster of ``workers`` processes (default: the cores this process may use), closed on
    exit. With ``warm``, every worker is warmed up before this yields. ``processes=False``: the
    workers are threads of this process (tests that patch the vocabulary)."""
    distributed = _import_distributed()
    for name in ("distributed", "tornado", "bokeh"):
        logging.getLogger(name).setLevel(logging.ERROR)
    if _sync_cancel_race not in logging.getLogger("tornado.application").filters:
        logging.getLogger("tornado.application").addFilter(_sync_cancel_race)
    cluster = None
    try:
        if scheduler:
            try:
                c = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError, ValueError) as exc:
                raise CampaignError(f"cannot reach the Dask scheduler at {scheduler}: "
                                    f"{' '.join(str(exc).split())[:200]}") from None
            try:
                c.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)
            except TimeoutError:
                c.close()
                raise CampaignError(f"the scheduler at {scheduler} has no workers "
                                    f"(waited {WORKERS_TIMEOUT_S} s)") from None
        else:
            n = workers or len(os.sched_getaffinity(0))
            with _sigint_ignored(), warnings.catch_warnings():
                # the scheduler's HTTP server (health routes; no dashboard) takes a free port
                # on 127.0.0.1 when 8787 is taken: not worth a warning
                warnings.filterwarnings("ignore", message="Port .* is already in use")
                # worker processes talk tcp on 127.0.0.1 only; threads talk in-process (inproc://)
                # and die with this process (`worker_death`: also when it is killed)
                where = {"host": "127.0.0.1", "preload": ["sim_ecu.campaign.worker_death"],
                         "env": {**WORKER_ENV, PARENT_ENV: str(os.getpid())}} if processes else {}
                cluster = distributed.LocalCluster(
                    n_workers=n, threads_per_worker=1, processes=processes,
                    dashboard_address=None, worker_dashboard_address=None,
                    silence_logs=logging.ERROR, **where)
                c = distributed.Client(cluster)
        try:
            if warm:
                answers = c.register_plugin(WarmUp())
                bad = {w: a for w, a in (answers or {}).items()
                       if isinstance(a, dict) and a.get("status") != "OK"}
                for w, a in bad.items():
                    sys.stderr.write(f"campaign: warm-up failed on {w}: "
                                     f"{' '.join(str(a.get('exception', a)).split())[:200]}\n")
            yield c
        except BaseException as exc:       # Ctrl-C, SIGTERM or an error: shut down without noise
            _quiet_logs()
            if isinstance(exc, KeyboardInterrupt) and cluster is not None and processes:
                _kill_workers(cluster)     # at once: their cases are cancelled anyway
            else:
                with contextlib.suppress(Exception):
                    c.run(_quiet_logs, wait=True)
            raise
        finally:
            c.close()
    finally:
        if cluster is not None:
            cluster.close()


def _kill_workers(cluster) -> None:
    """The embedded cluster's worker processes killed now (SIGKILL): after an interrupt their
    running cases are cancelled and nothing of them is waited for, and a worker deep in compiled
    code would keep the cluster's graceful close waiting seconds for each (then it kills them
    all the same). The nannies are this process's; the cluster's close then takes milliseconds."""
    for nanny in list(getattr(cluster, "workers", {}).values()):
        pid = getattr(nanny, "pid", None)
        if isinstance(pid, int) and pid > 0:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)


@dataclass
class Progress:
    """Cases done / failed and the ETA on stderr: a bar on a terminal (`vehcan.progress`), else
    one plain line per finished case (what a log of a long campaign keeps)."""

    total: int
    skipped: int = 0
    done: int = 0
    failed: int = 0
    stream: object = None              # default: standard error (as it is when made)
    quiet: bool = False

    def __post_init__(self) -> None:
        if self.stream is None:
            self.stream = sys.stderr
        self.t0 = time.perf_counter()
        self._bar = None
        self._bars = contextlib.ExitStack()

    def start(self) -> None:
        """The cases go out now (the rate and ETA count from here, after the cluster's start)."""
        from vehcan import progress

        self.t0 = time.perf_counter()
        if not self.quiet:
            self.stream.write(f"campaign: {self.total} cases to run"
                              + (f", {self.skipped} already in DIR" if self.skipped else "") + "\n")
            self.stream.flush()
            if self.stream is sys.stderr and progress.enabled():
                self._bar = self._bars.enter_context(progress.bar(self.total, "campaign", unit="case"))

    def close(self) -> None:
        """The bar, if one is drawn, erased (safe to call twice)."""
        self._bars.close()
        self._bar = None

    def case(self, case: Case, row: dict) -> None:
        self.done += 1
        self.failed += bool(row.get("error"))
        if self.quiet:
            return
        if self._bar is not None:
            if row.get("error"):         # above the bar, which stays at the bottom
                self._bar.write(f"campaign: {case.label} seed {case.seed}: FAILED {row['error'][:120]}",
                                file=self.stream)
            self._bar.set_postfix_str(f"{self.failed} failed; {case.label} seed {case.seed}")
            self._bar.update(1)
            return
        elapsed = time.perf_counter() - self.t0
        rate = self.done / elapsed * 60.0 if elapsed > 0 else float("nan")
        eta = (self.total - self.done) / (rate / 60.0) if rate > 0 else float("nan")
        tail = f"  {case.label} seed {case.seed}: " + (f"FAILED {row['error'][:120]}" if row.get("error")
                                                        else f"{row.get('cpu_s', 0):.1f} s CPU")
        self.stream.write(f"campaign: [{self.done}/{self.total}] {self.failed} failed, "
                          f"{rate:.1f} cases/min, ETA {_clock(eta)}{tail}\n")
        self.stream.flush()


def _clock(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "-"
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def run_cases(c, cases: list[Case], on_result: Callable[[Case, dict], None],
              progress: Progress | None = None) -> None:
    """Every case on the cluster; ``on_result(case, row)`` as each one finishes, in the order they
    finish. A case that raised inside has its error in the row; one that Dask could not run (a
    worker lost more often than Dask's allowed failures, a cancellation) gets the error Dask gave.
    On KeyboardInterrupt, the cases still pending are cancelled and it propagates."""
    from distributed import as_completed

    by_key = {f"vehcan-case-{case.case_id}": case for case in cases}
    if progress:
        progress.start()
    futures = c.map(run_case, list(by_key.values()), key=list(by_key))
    try:
        for future in as_completed(futures):
            case = by_key[future.key]
            if future.status == "finished":
                row = future.result()
            else:
                try:
                    text = one_line(future.exception())
                except BaseException as exc:   # noqa: BLE001 - a cancelled future raises here
                    text = one_line(exc)
                row = {"case_id": case.case_id, "error": f"dask ({future.status}): {text}"}
            future.release()
            on_result(case, row)
            if progress:
                progress.case(case, row)
    except BaseException:
        c.cancel(futures)
        raise
    finally:
        if progress:
            progress.close()
