"""Replay over two processes: the strategy split at its leaf, and the pipeline that runs the two
parts on two cores, against the one-process results (the same values, the same CSV bytes)."""
import dataclasses
import math
import multiprocessing
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from sim_ecu.ecu import write_log
from sim_ecu.validate import sensor_samples
from vehcan import replay as replay_module
from vehcan import replay_pipeline
from vehcan.errors import VehcanError
from vehcan.estimators.strategy import GAP_S, Strategy, sample_row
from vehcan.replay import replay


@pytest.fixture(scope="module")
def slalom(run_manoeuvre):
    return run_manoeuvre("slalom-wet", 1)


def _degraded(result):
    """The run's samples with what the bus does to them: every input group lost for a while in
    turn, NaN in a wheel speed, and two silent stretches (one stepped over, one longer)."""
    out = []
    for k, s in enumerate(sensor_samples(result)):
        if 300 <= k < 320 or 700 <= k < 712:
            continue                                   # silent bus: dt 0.2 s and 0.12 s
        phase = (k // 40) % 8
        if k > 100 and phase == 1:
            s = dataclasses.replace(s, accel_valid=False)
        elif k > 100 and phase == 3:
            s = dataclasses.replace(s, gyro_valid=False, steer_valid=False)
        elif k > 100 and phase == 5:
            s = dataclasses.replace(s, omega=np.array([s.omega[0], math.nan, *s.omega[2:]]),
                                    torque_valid=np.array([True, True, False, True]))
        out.append(s)
    return out


def _same(a: tuple, b: tuple) -> bool:
    """Equal value for value and type (NaN equal to NaN)."""
    return len(a) == len(b) and all(
        type(x) is type(y) and (x == y or (math.isnan(x) and math.isnan(y))) for x, y in zip(a, b))


def test_the_chain_and_the_leaf_on_two_strategies_give_step_values(slalom):
    """Module 4 is the hierarchy's one leaf: run apart from the rest (another Strategy, as in
    another process), fed every partial step in order, it gives what one strategy gives."""
    whole, chain, leaf = Strategy(), Strategy(), Strategy()
    last_t = None
    gaps = 0
    for s in _degraded(slalom):
        dt = 0.01 if last_t is None else s.t - last_t
        last_t = s.t
        gaps += dt > GAP_S
        expected = whole.step_values(s, dt)
        partials = chain.chain_values(sample_row(s), dt)
        assert len(partials) == (2 if dt > GAP_S else 1)
        for partial in partials:
            got = leaf.leaf_values(partial)
        assert _same(got, expected), s.t
    assert gaps == 2
    # the leaf really is stateful: its filter ran in ``leaf``, not in ``chain``
    assert leaf.lateral.x.tolist() == whole.lateral.x.tolist() != chain.lateral.x.tolist()


def _bus_log(result, path, shifted):
    """A candump log of two drives 5 s apart (a restart in between), the first with a 0.3 s
    silent stretch and a few corrupted frames."""
    one = path.with_suffix(".one")
    write_log(result, one)
    lines = one.read_text().splitlines(keepends=True)
    first = []
    for i, line in enumerate(lines):
        stamp = float(line[1:line.index(")")]) - 1_700_000_000.0
        if 2.0 <= stamp < 2.3:
            continue
        if i % 997 == 5:                          # flip a data bit: the CRC rejects the frame
            head, data = line.rstrip("\n").rsplit("#", 1)
            line = f"{head}#{int(data[0], 16) ^ 1:X}{data[1:]}\n"
        first.append(line)
    with open(path, "w") as fh:
        fh.writelines(first + shifted(lines, result.n * 0.01 + 5.0))


def test_the_pipelined_replay_writes_the_same_csv(slalom, tmp_path, monkeypatch, shifted):
    log = tmp_path / "two.log"
    _bus_log(slalom, log, shifted)
    monkeypatch.setattr(replay_pipeline, "BATCH", 37)    # many batches, a restart inside one
    monkeypatch.setattr(replay_pipeline, "MAX_AHEAD", 2)
    one, two = tmp_path / "one.csv", tmp_path / "two.csv"
    n = replay(log, one, jobs=1)
    assert replay(log, two, jobs=2) == n
    assert n > 2 * slalom.n - 40                          # the silent stretch lost 30 samples
    assert two.read_bytes() == one.read_bytes()
    assert not multiprocessing.active_children()


def _drives_log(result, path, lengths, shifted, *, trailing_frame=False):
    """Drives of the given numbers of samples, each starting 3 s after the last ended (a
    restart each); optionally one lone frame 3 s after the end (a restart with no sample)."""
    one = path.with_suffix(".one")
    write_log(result, one, truth=False)
    lines = one.read_text().splitlines(keepends=True)       # 6 frames a sample
    t = 0.0
    with open(path, "w") as fh:
        for n in lengths:
            fh.writelines(shifted(lines[:6 * n], t))
            t += n * 0.01 + 3.0
        if trailing_frame:
            fh.writelines(shifted(lines[:1], t))


@pytest.mark.parametrize("batch", [1, 37, 50, 128])
@pytest.mark.parametrize("lengths, trailing", [((50, 37, 64), False), ((50, 50), True), ((), False),
                                                ((1,), True)])
def test_restarts_at_and_around_batch_boundaries(slalom, tmp_path, monkeypatch, shifted, batch,
                                                 lengths, trailing):
    log = tmp_path / "drives.log"
    _drives_log(slalom, log, lengths, shifted, trailing_frame=trailing)
    monkeypatch.setattr(replay_pipeline, "BATCH", batch)
    one, two = tmp_path / "one.csv", tmp_path / "two.csv"
    if not lengths:                    # nothing usable: an error, from either, and no CSV
        for out, jobs in ((one, 1), (two, 2)):
            with pytest.raises(replay_module.ReplayError, match="no vehcan sensor frames"):
                replay(log, out, jobs=jobs)
        assert sorted(p.name for p in tmp_path.iterdir()) == ["drives.log", "drives.one"]
        assert not multiprocessing.active_children()
        return
    assert replay(log, one, jobs=1) == replay(log, two, jobs=2) == sum(lengths)
    assert two.read_bytes() == one.read_bytes()


def test_the_pipeline_on_compiled_kernels_writes_the_same_csv(slalom, tmp_path, shifted):
    log = tmp_path / "two.log"
    _bus_log(slalom, log, shifted)
    one, two = tmp_path / "one.csv", tmp_path / "two.csv"
    replay(log, one, jobs=1, compiled=False)
    replay(log, two, jobs=2, compiled=True)
    assert two.read_bytes() == one.read_bytes()


def test_the_default_pipelines_only_with_two_cpus_and_a_long_log(slalom, tmp_path, monkeypatch):
    log = tmp_path / "drive.log"
    write_log(slalom, log)
    chosen = []
    real = replay_module._pipelined
    monkeypatch.setattr(replay_module, "_pipelined",
                        lambda *a: chosen.append(2) or real(*a))
    monkeypatch.setattr(replay_module, "PIPELINE_ABOVE_BYTES", log.stat().st_size - 1)
    replay(log, tmp_path / "a.csv")
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0})
    replay(log, tmp_path / "b.csv")
    assert chosen == [2]
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def _boom(self, row, dt):
    raise RuntimeError("chain broke")


def _die(self, row, dt):
    os._exit(7)


@pytest.mark.parametrize("fault, message", [
    (_boom, "worker process failed: RuntimeError: chain broke"),
    (_die, r"worker process died \(exit code 7\)")])
def test_a_failing_worker_is_an_error_not_a_hang(slalom, tmp_path, monkeypatch, fault, message):
    log = tmp_path / "drive.log"
    write_log(slalom, log)
    monkeypatch.setattr(Strategy, "chain_values", fault)      # the forked worker inherits it
    with pytest.raises(VehcanError, match=message):
        replay(log, tmp_path / "x.csv", jobs=2)
    assert not multiprocessing.active_children()


def test_an_error_on_the_reading_side_stops_the_worker(slalom, tmp_path, monkeypatch):
    """A missing log, or anything raising in this process mid-log, ends the worker too."""
    with pytest.raises(VehcanError, match="no such log file"):
        replay(tmp_path / "none.log", tmp_path / "x.csv", jobs=2)
    log = tmp_path / "drive.log"
    write_log(slalom, log)
    calls = []
    real = Strategy.leaf_values

    def leaf_fails_late(self, partial):
        calls.append(1)
        if len(calls) > 700:
            raise RuntimeError("leaf broke")
        return real(self, partial)

    monkeypatch.setattr(Strategy, "leaf_values", leaf_fails_late)
    with pytest.raises(RuntimeError, match="leaf broke"):
        replay(log, tmp_path / "x.csv", jobs=2)
    assert not multiprocessing.active_children()


def test_jobs_must_be_one_or_two(tmp_path):
    with pytest.raises(VehcanError, match="jobs must be 1 or 2"):
        replay(tmp_path / "none.log", tmp_path / "x.csv", jobs=3)


def test_the_cli_replays_with_either_jobs_and_refuses_others(slalom, tmp_path):
    log = tmp_path / "drive.log"
    write_log(slalom, log)
    outs = []
    for jobs in ("1", "2"):
        out = tmp_path / f"j{jobs}.csv"
        res = subprocess.run([sys.executable, "-m", "vehcan.cli", "replay", str(log), "--out",
                              str(out), "--jobs", jobs], capture_output=True, text=True,
                             timeout=120)
        assert res.returncode == 0, res.stderr
        assert f"{slalom.n} samples" in res.stdout and "x real time" in res.stdout
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    res = subprocess.run([sys.executable, "-m", "vehcan.cli", "replay", str(log), "--out",
                          str(tmp_path / "x.csv"), "--jobs", "4"], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 2 and "--jobs" in res.stderr and "Traceback" not in res.stderr


_ORPHAN_SCRIPT = """
import sys, time
from vehcan import replay, replay_pipeline
from vehcan.estimators.strategy import Strategy
real = Strategy.chain_values
def slow(self, row, dt):
    time.sleep(0.002)
    return real(self, row, dt)
Strategy.chain_values = slow
replay_pipeline.BATCH = 16
if sys.argv[3] == "no-signal":
    replay_pipeline._die_with_parent = lambda: None
replay.replay(sys.argv[1], sys.argv[2], jobs=2)
"""


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            return [int(c) for c in fh.read().split()]
    except OSError:
        return []


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except OSError:
        return False


@pytest.mark.skipif(not os.path.exists(f"/proc/{os.getpid()}/task/{os.getpid()}/children"),
                    reason="needs Linux's /proc/PID/task/PID/children to find the worker")
@pytest.mark.parametrize("mode", ["signal", "no-signal"])
def test_a_killed_replay_takes_its_worker_with_it(slalom, tmp_path, mode):
    """SIGKILL the replaying process mid-log: its worker must not live on (blocked on a pipe
    nobody will write or read), with Linux's parent-death signal and, without it, by the end
    of file on its inbox."""
    log = tmp_path / "drive.log"
    write_log(slalom, log)
    proc = subprocess.Popen([sys.executable, "-c", _ORPHAN_SCRIPT, str(log),
                             str(tmp_path / "x.csv"), mode])
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 60
        while not (workers := _children(proc.pid)) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert workers, "the worker never started"
        time.sleep(0.5)                            # mid-log: the slowed chain needs ~3 s
        assert proc.poll() is None and all(map(_running, workers))
        proc.kill()
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10
        while any(map(_running, workers)) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not any(map(_running, workers))
    finally:
        if proc.poll() is None:
            proc.kill()
        for pid in workers:                        # never leave one behind, even on failure
            if _running(pid):
                os.kill(pid, signal.SIGKILL)
