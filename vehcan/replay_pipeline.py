"""The two-process path of `vehcan.replay` (``jobs=2``, `vehcan.replay.plan`): `_pipelined`,
its worker (`_chain_worker`) and the batches that cross between them (`_Batch`, `BATCH`,
`MAX_AHEAD`); and `_strategy`, a `Strategy` on the chosen kernels, which the one-process path
(`vehcan.replay._sequential`) shares. Why two processes and what they gain: `vehcan.replay`'s
docstring and `_pipelined`'s. `vehcan.replay` is the entry (`run_replay`: the log, the sample
stream, the CSV) and imports this module; this module imports nothing from it at run time (the
``writer`` here is its `_Writer`, named for the type checker only)."""
from __future__ import annotations

import ctypes
import gc
import multiprocessing
import os
import signal
import traceback
from collections import deque
from pathlib import Path
from queue import Empty
from typing import TYPE_CHECKING

import numpy as np

from .config import EstimatorConfig
from .errors import VehcanError
from .estimators.strategy import Strategy
from .filters import jit

if TYPE_CHECKING:
    from .replay import _Writer


#: Pipelined replay (``jobs=2``): samples per message between the processes (1.28 s of driving:
#: the queues' per-message cost, ~50 us, vanishes against the ~9 ms of work in a batch), and how
#: many batches the log reader may run ahead of the chain (bounds the memory of a long log).
#: Measured on the 60 s log: 256 x 4, 128 x 4, 128 x 8 and 64 x 16 within 5 % of each other.
BATCH = 128
MAX_AHEAD = 8
_RESTART = None                 # in the sample stream: a fresh estimator from here on


def _strategy(config: EstimatorConfig | None, compiled: bool) -> Strategy:
    was = jit.compiled_in_use()
    jit.use_compiled(compiled)
    try:
        return Strategy(config)
    finally:
        jit.use_compiled(was)


def _pipelined(stream, writer: _Writer, config: EstimatorConfig, compiled: bool) -> None:
    """Two processes, one stage each, overlapping in time. The strategy's hierarchy has one leaf,
    the lateral-force module (`Strategy.leaf_values`): nothing reads its outputs. So a worker
    process runs everything else (`Strategy.chain_values`) while this one reads and ingests the
    log ahead of it and runs the leaf and the CSV behind it, every sample in order: the same rows
    as one process, byte for byte (tested). The samples cross as arrays (`_Batch`): unpickling a
    float array costs nothing, unpickling the same values as Python objects ~6 us a sample, in
    the stage that is the bottleneck."""
    # built before the fork, so that the worker inherits the imports (numba's, if compiled)
    leaf = _strategy(config, compiled)
    ctx = multiprocessing.get_context("fork")
    # Batches go out on a pipe written here directly: with its read end closed in this process,
    # a worker that is gone is a broken pipe at the next batch, not a thread blocked for ever.
    # Results come back on a queue, whose feeder thread in the worker never lets the worker
    # block on a full pipe while this process is blocked sending to it.
    inbox, to_worker = ctx.Pipe(duplex=False)
    from_worker = ctx.Queue()
    worker = ctx.Process(target=_chain_worker, name="vehcan-replay-chain", daemon=True,
                         args=(inbox, to_worker, from_worker, os.getpid(), config, compiled))
    # Ctrl-C / SIGTERM are held (blocked) over the fork: the worker starts with them blocked,
    # ignores SIGINT (this process stops it) before it lets them in, and a signal that came
    # meanwhile reaches this process inside the try below, whose clean-up ends the worker.
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    try:
        gc.freeze()  # the worker's collector would touch (and so copy) every inherited object
        try:
            worker.start()
        finally:
            gc.unfreeze()
            inbox.close()
    except BaseException:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        raise
    ahead: deque[list | None] = deque()   # per message sent: (sample, offset) each, or None
    write = writer.write

    def complete_one() -> None:
        nonlocal leaf
        meta = ahead.popleft()
        if meta is None:                  # a restart: nothing comes back for it
            leaf = _strategy(config, compiled)
            return
        for (sample, offset), partials in zip(meta, _receive(from_worker, worker)):
            for partial in partials:
                values = leaf.leaf_values(partial)
            write(values, sample, offset)

    def send(message) -> None:
        try:
            to_worker.send(message)
        except OSError:                   # the worker is gone: its own report says why
            while True:
                _receive(from_worker, worker)       # raises once the reason is in

    def send_batch(batch: _Batch | None, meta: list | None) -> None:
        send(batch)
        ahead.append(meta)
        while len(ahead) > MAX_AHEAD:
            complete_one()

    try:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        batch, meta = _Batch(), []
        for item in stream:
            if item is _RESTART:
                if meta:
                    send_batch(batch, meta)
                    batch, meta = _Batch(), []
                send_batch(None, None)
                continue
            sample, dt, offset = item
            batch.add(sample, dt)
            meta.append((sample, offset))   # the writer takes the sample's inputs
            if len(meta) >= BATCH:
                send_batch(batch, meta)
                batch, meta = _Batch(), []
        if meta:
            send_batch(batch, meta)
        send(_END)
        while ahead:
            complete_one()
        worker.join(timeout=10.0)
    finally:
        if worker.is_alive():
            worker.terminate()
            worker.join(timeout=5.0)
        to_worker.close()
        from_worker.close()


_END = "end"                   # to the worker: no more batches (None: a restart)
_STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


class _Batch:
    """Samples on their way to the worker: their floats and flags as two arrays (`sample_row`'s
    fields in order) and the dt of each."""

    __slots__ = ("dts", "flags", "floats")

    def __init__(self) -> None:
        self.floats: list | np.ndarray = []
        self.flags: list | np.ndarray = []
        self.dts: list[float] = []

    def add(self, s, dt: float) -> None:
        self.floats.append([s.t, *s.torque.tolist(), *s.omega.tolist(), s.steer_wheel_angle,
                            *s.accel.tolist(), *s.gyro.tolist(), *s.brake_torque.tolist()])
        self.flags.append([*s.torque_valid.tolist(), *s.omega_valid.tolist(), s.steer_valid,
                           s.accel_valid, s.gyro_valid, *s.imu_fresh.tolist()])
        self.dts.append(dt)

    def __getstate__(self):
        return np.array(self.floats, float), np.array(self.flags, bool), self.dts

    def __setstate__(self, state) -> None:
        self.floats, self.flags, self.dts = state

    def rows(self):
        """(`sample_row`, dt) of each sample, in order."""
        for f, b, dt in zip(self.floats.tolist(), self.flags.tolist(), self.dts):
            yield (f[0], f[1:5], f[5:9], f[9], f[10:13], f[13:16], b[0:4], b[4:8], b[8], b[9],
                   b[10], f[16:20], b[11:17]), dt


class _WorkerFailed:
    """What the worker sends instead of a batch's results when it raised."""

    def __init__(self, error: str) -> None:
        self.error = error


def _receive(queue, worker) -> list:
    """The worker's next batch of results; VehcanError if it failed or died."""
    while True:
        try:
            results = queue.get(timeout=1.0)
        except Empty:
            if not worker.is_alive():
                raise VehcanError(f"replay's worker process died (exit code {worker.exitcode})"
                                  ) from None
            continue
        if isinstance(results, _WorkerFailed):
            raise VehcanError(f"replay's worker process failed: {results.error}")
        return results


def _chain_worker(inbox, parent_end, outbox, parent: int, config: EstimatorConfig,
                  compiled: bool) -> None:
    """The worker of `_pipelined`: ``Strategy.chain_values`` on every sample of every batch; a
    None message restarts the estimator. It ends with the process that started it (``parent``),
    killed or not: the kernel kills it then (Linux's parent-death signal), and an end of file on
    its inbox (whose write end only the parent holds) ends it where that signal is not there."""
    parent_end.close()
    # Ctrl-C reaches the whole process group: this process leaves it to the parent, which
    # stops it (SIGTERM, default action: gone without a word). Both arrive blocked (`_pipelined`).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)
    _die_with_parent()
    if os.getppid() != parent:            # gone before the signal was armed
        os._exit(1)
    try:
        strategy = _strategy(config, compiled)
        while True:
            try:
                batch = inbox.recv()
            except EOFError:
                os._exit(1)               # the parent is gone: nobody reads the results
            if batch == _END:
                break
            if batch is None:
                strategy = _strategy(config, compiled)
                continue
            chain = strategy.chain_values
            outbox.put([chain(row, dt) for row, dt in batch.rows()])
    except BaseException as exc:           # noqa: BLE001 - reported to the parent, which raises
        where = traceback.extract_tb(exc.__traceback__)[-1]
        outbox.put(_WorkerFailed(f"{type(exc).__name__}: {exc} (at {Path(where.filename).name}:"
                                 f"{where.lineno}, in {where.name})"))
    finally:
        outbox.close()
        outbox.join_thread()


def _die_with_parent() -> None:
    """Ask Linux to kill this process when its parent dies (prctl PR_SET_PDEATHSIG, SIGKILL); a
    no-op where there is no such call."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)       # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
