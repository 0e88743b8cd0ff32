"""``vehcan bench``: what one service tick, a replay and the daemon's memory cost, measured here.

Figures (all measured in this process or in child processes started here, none estimated):

- ``tick_cpu_us``: CPU time of this thread (``time.thread_time_ns``) for one complete service tick
  (`vehcan.daemon.loop.Service.tick`) on python-can's in-process ``virtual`` bus: receive and
  E2E-check one sample's six sensor frames, decode them, assemble the sample, step the strategy,
  encode and send the seven estimate and status frames. The frames are a recorded log's, one
  sample per tick, sent by a second bus outside the timed region; the service's clock is a fake
  that advances 10 ms per tick, so message health sees the real cadence. The first
  ``warmup`` ticks (numba cache loads, first-call allocations) are left out of p50/p99/max and
  reported as ``first_tick_ms``.
- ``modules_us``: the same ticks again with every stage and every estimator module wrapped in a
  timer (``perf_counter_ns``; single-threaded, so wall time is CPU time up to preemption): mean and
  p99 per tick, in us. The wrappers add ~0.3 us each, so the stages sum to a little more than the
  unwrapped tick.
- ``reference``: the unwrapped tick once more with a deliberately plain codec (`ReferenceCodec`:
  cantools' generic ``Database.decode_message`` / ``encode_message`` per frame, nothing
  precompiled), and the ratio of the two p50s.
- ``replay_x_realtime``: `vehcan.replay.replay` on the log in this process, as the CLI runs it
  (log parsing, ingest, strategy, CSV; the codec load, the strategy's construction and, pipelined,
  the worker's start included; the interpreter start and imports not), best of ``repeats``:
  steady state, since the first compiled run in a process also imports numba and loads its cache
  (~0.5 s). The default decides the processes (``replay_jobs``: two where two CPUs are usable and
  the log is over `vehcan.replay.PIPELINE_ABOVE_BYTES`) and the kernels by the log's size
  (`vehcan.replay.COMPILE_ABOVE_BYTES`: a 60 s log runs pipelined, interpreted);
  ``replay_compiled_x_realtime`` / ``replay_interpreted_x_realtime`` force the kernels, the
  compiled one being the throughput on long logs; ``replay_one_process_x_realtime`` (and
  ``_compiled``) run it in one process (``jobs=1``); ``replay_x_realtime_cpu`` is per CPU second
  of this process and its worker (less sensitive to other load; OpenBLAS's idle worker threads
  spin after numpy's few matrix calls, so it can be lower than the wall-clock figure);
  ``replay_process_x_realtime`` is the whole ``vehcan replay`` process (interpreter start and
  imports included), best of ``repeats``.
- ``rss_mb``: peak resident memory (the child's own VmHWM) of a child process that runs the
  daemon's `Service` on a virtual bus over the whole log, one sample per tick, i.e. the running
  daemon with the same imports (asammdf kept out, as `vehcan run` keeps it), kernels, state and
  traffic (without sleeping between ticks); ``rss``: whether asammdf is installed and was
  loaded, and the same child's peak with python-can's optional asammdf let in (where installed).
- ``compiled``: the tick and its split again with the strategy on compiled kernels
  (`vehcan.filters.jit`), as replay runs it; the daemon runs the interpreted ones (memory).

The log: ``--log FILE`` (a candump -L log, e.g. from ``sim-ecu hil --log``), or, by default, a
60 s log the test bench (`sim_ecu.bench`, looked up only when asked for: vehcan never depends on
the plant) generates into a temporary folder from the paper's manoeuvres. The statistics (the
percentiles, the per-module summary) and the table are `vehcan.bench_report`'s.
"""
from __future__ import annotations

import importlib
import importlib.util
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# the figures' statistics and formatting (table and write_json re-exported: `vehcan.bench.table`)
from .bench_report import Percentiles, _summary, table, write_json  # noqa: F401
from .can.bus import open_bus, send_frame
from .can.codec import Codec, CodecError, MessageSpec
from .can.e2e import protect
from .can.ingest import INPUTS
from .can.logs import read_log
from .errors import VehcanError
from .filters import jit

PERIOD_S = 0.01
#: estimator modules timed in the instrumented pass: (label, Strategy attribute, method)
#: (the strategy calls the modules' ``step_values``, their array-free form, where they have one)
MODULES = (("longitudinal_force", "fx", "step_values"), ("roll", "roll", "step"),
           ("pitch", "pitch", "step"), ("mass", "mass", "step"),
           ("vertical_force", "fz", "step_values"), ("slip", "slip", "step_values"),
           ("velocity", "velocity", "step_values"), ("lateral_force", "lateral", "step_values"),
           ("friction", "friction", "step"))


class ReferenceCodec(Codec):
    """The plain way to use the DBC, for comparison only: cantools' generic decode and encode by
    frame ID / name on every frame (``Database.decode_message`` / ``encode_message``), no
    precompiled layout. Same values and bytes as `Codec` (E2E check and protection unchanged)."""

    def decode(self, spec: MessageSpec, data: bytes) -> dict[str, float]:  # type: ignore[override]
        values = self.db.decode_message(spec.frame_id, data, decode_choices=False)
        return {name: float(values[name]) for name in spec.signals}

    def encode(self, name: str, values: dict[str, float], counter: int, *,
               clamp: bool = False) -> bytes:
        spec = self.by_name[name]
        if clamp:
            values = {k: min(max(v, spec.ranges[k][0]), spec.ranges[k][1]) for k, v in values.items()}
        data = dict(values)
        data[f"{name}_CRC"] = 0
        data[f"{name}_Counter"] = 0
        try:
            raw = bytearray(self.db.encode_message(name, data, scaling=True, strict=True))
        except Exception as exc:  # noqa: BLE001 - cantools raises several types
            raise CodecError(f"{name}: {exc}") from None
        return bytes(protect(raw, spec.data_id, counter))


def sample_groups(log: Path, codec: Codec) -> list[list[tuple[int, bytes]]]:
    """The log's sensor frames grouped by sample: consecutive input frames with one alive counter
    value (every sensor ECU stamps a sample's frames alike). Truth and estimate frames are skipped."""
    ids = {codec.by_name[name].frame_id for name in INPUTS}
    groups: list[list[tuple[int, bytes]]] = []
    counter = None
    for _, frame_id, data, is_error in read_log(log, ids=ids):
        if is_error:
            continue
        c = codec.counter(data)
        if c != counter or not groups:
            groups.append([])
            counter = c
        groups[-1].append((frame_id, data))
    if len(groups) < 200:
        raise VehcanError(f"{log}: only {len(groups)} sensor samples; the benchmark needs a log of "
                          "at least a few seconds of the sensor frames (WheelSpeeds*, MotorTorques, "
                          "Imu*, Steering)")
    return groups


class _FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _service(codec: Codec, channel: str, compiled: bool):
    """A Service on a fresh virtual channel, a feeder bus on the same channel and the clock."""
    from .daemon.loop import Service
    from .estimators.strategy import Strategy

    was = jit.compiled_in_use()
    jit.use_compiled(compiled)
    try:
        strategy = Strategy()
    finally:
        jit.use_compiled(was)
    clock = _FakeClock()
    bus = open_bus("virtual", channel)
    feeder = open_bus("virtual", channel)
    service = Service(bus, strategy=strategy, codec=codec, clock=clock, sleep=lambda s: None)
    return service, bus, feeder, clock


def _drain(bus) -> int:
    n = 0
    while bus.recv(timeout=0.0) is not None:
        n += 1
    return n


def run_ticks(groups: list[list[tuple[int, bytes]]], codec: Codec, *, timers: dict | None = None,
              channel: str = "vehcan-bench", compiled: bool = False) -> tuple[list[float], int]:
    """One tick per sample group; returns (CPU us of each tick, frames the service sent).
    With ``timers`` (label -> list), every stage and module is wrapped and its time per tick
    (us, wall) appended to timers[label]. ``compiled``: the strategy on compiled kernels (the
    daemon runs the interpreted ones)."""
    service, bus, feeder, clock = _service(codec, channel, compiled)
    per_tick: dict[str, float] = {}
    labels: list[str] = []
    if timers is not None:
        labels = _instrument(service, per_tick)
    cpu = time.thread_time_ns
    out: list[float] = []
    sent = 0
    try:
        for group in groups:
            for frame_id, data in group:
                send_frame(feeder, frame_id, data)
            clock.now += PERIOD_S
            per_tick.clear()
            t0 = cpu()
            result = service.tick()
            out.append((cpu() - t0) / 1e3)
            sent += result.frames_out
            if timers is not None:
                for label in labels:
                    timers.setdefault(label, []).append(per_tick.get(label, 0.0))
            _drain(feeder)
    finally:
        feeder.shutdown()
        bus.shutdown()
    return out, sent


def _instrument(service, per_tick: dict[str, float]) -> list[str]:
    """Wrap the stages of `Service.tick` and the strategy's modules (instance attributes only);
    returns the labels."""
    clock = time.perf_counter_ns
    labels: list[str] = []

    def wrap(obj, attr: str, label: str) -> None:
        inner = getattr(obj, attr)

        def timed(*args, **kwargs):
            t0 = clock()
            try:
                return inner(*args, **kwargs)
            finally:
                per_tick[label] = per_tick.get(label, 0.0) + (clock() - t0) / 1e3

        setattr(obj, attr, timed)
        labels.append(label)

    wrap(service.bus, "recv", "stage/recv")
    wrap(service.ingest, "feed", "stage/ingest (E2E check, decode, assembly)")
    wrap(service.strategy, "step", "stage/strategy")
    wrap(service.publisher, "frames", "stage/encode (estimate + status frames)")
    wrap(service, "_send", "stage/send")
    for label, attr, method in MODULES:
        wrap(getattr(service.strategy, attr), method, f"module/{label}")
    return labels


#: replay runs timed: (label, compiled, jobs); None is replay's own default for this log
REPLAY_MODES = (("default", None, None), ("compiled", True, None), ("interpreted", False, None),
                ("one_process", None, 1), ("one_process_compiled", True, 1))


def replay_speed(log: Path, repeats: int, workdir: Path) -> dict[str, float]:
    """x real time of `vehcan.replay.replay` in this process, best of ``repeats`` per mode
    (`REPLAY_MODES`), per wall and per CPU second (this process and its workers), and of the
    whole CLI process."""
    from . import replay as replay_module

    out = workdir / "replay.csv"
    best: dict[str, float] = {}
    cpu: dict[str, float] = {}
    n = 0
    for mode, compiled, jobs in REPLAY_MODES:
        for _ in range(repeats):
            c0 = time.process_time() + _children_cpu_s()
            t0 = time.perf_counter()
            n = replay_module.replay(log, out, compiled=compiled, jobs=jobs)
            best[mode] = min(best.get(mode, math.inf), time.perf_counter() - t0)
            cpu[mode] = min(cpu.get(mode, math.inf), time.process_time() + _children_cpu_s() - c0)
    procs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "vehcan.cli", "replay", str(log), "--out", str(out)],
                       check=True, stdout=subprocess.DEVNULL)
        procs.append(time.perf_counter() - t0)
    driven = n * PERIOD_S
    jobs, compiled = replay_module.plan(log)
    doc = {"samples": n, "driven_s": driven, "process_wall_s": min(procs),
           "replay_process_x_realtime": driven / min(procs), "default_jobs": jobs,
           "default_compiled": float(compiled)}
    for mode, wall in best.items():
        doc[f"{mode}_wall_s"] = wall
        doc[f"{mode}_x_realtime"] = driven / wall
        doc[f"{mode}_x_realtime_cpu"] = driven / cpu[mode]
    return doc


def _children_cpu_s() -> float:
    """CPU seconds of this process's finished (joined) children: replay's pipeline worker."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


#: the RSS child: the daemon's imports as `vehcan run` makes them (asammdf kept out first,
#: `vehcan.outputs_mf4.keep_asammdf_out`), unless asked to let python-can load it (`{keep}` False)
_RSS_CHILD = ("import sys\nif {keep}:\n    from vehcan.outputs_mf4 import keep_asammdf_out\n"
              "    keep_asammdf_out()\nfrom vehcan.bench import _rss_child\n"
              "_rss_child(sys.argv[1])")


def daemon_rss_mb(log: Path, *, as_run: bool = True) -> tuple[float, bool]:
    """(peak RSS MB, whether asammdf was loaded) of a child process running the Service over the
    log (`_rss_child`): its own VmHWM (``ru_maxrss`` would include this larger parent's image
    from before the exec). ``as_run``: with the imports of `vehcan run` (asammdf kept out);
    False: with python-can's optional asammdf loaded where it is installed (for comparison)."""
    proc = subprocess.run([sys.executable, "-c", _RSS_CHILD.format(keep=as_run), str(log)],
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise VehcanError(f"the daemon child failed: {proc.stderr.strip()[-500:]}")
    kb, loaded = proc.stdout.split()[-2:]
    return int(kb) / 1024.0, loaded == "1"


def _peak_rss_kb() -> int:
    """VmHWM of this process (Linux), kB: the peak resident set since exec."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    raise VehcanError("/proc/self/status has no VmHWM (not Linux?)")


def _rss_child(log: Path | str) -> None:
    codec = Codec()
    run_ticks(sample_groups(Path(log), codec), codec, channel=f"vehcan-rss-{os.getpid()}")
    print(_peak_rss_kb(), int(sys.modules.get("asammdf") is not None))


def generate_log(path: Path, seconds: float) -> None:
    """Ask the test bench for a log of the paper's manoeuvres (only when no --log is given)."""
    try:
        bench = importlib.import_module("sim_ecu.bench")
    except ImportError:
        raise VehcanError("no --log FILE given and the sim_ecu test bench (which generates one) is "
                          "not installed; pass a candump log of >= 60 s, e.g. from "
                          "'sim-ecu hil --log bus.log'") from None
    bench.write_bench_log(path, seconds=seconds)


def run(log: Path | None = None, *, seconds: float = 60.0, repeats: int = 3, warmup: int = 100,
        progress=None) -> dict:
    """All figures of the module docstring as one JSON-ready dict."""
    say = progress or (lambda msg: None)
    with tempfile.TemporaryDirectory(prefix="vehcan-bench-") as tmp:
        workdir = Path(tmp)
        if log is None:
            log = workdir / "bench.log"
            say(f"generating a {seconds:.0f} s log of the paper's manoeuvres with the plant ...")
            generate_log(log, seconds)
        log = Path(log)
        codec = Codec()
        groups = sample_groups(log, codec)
        say(f"{len(groups)} samples; ticks (plain) ...")
        ticks, sent = run_ticks(groups, codec, channel=f"vehcan-bench-{os.getpid()}-a")
        say("ticks (instrumented) ...")
        timers: dict[str, list[float]] = {}
        run_ticks(groups, codec, timers=timers, channel=f"vehcan-bench-{os.getpid()}-b")
        say("ticks (reference codec) ...")
        ref_ticks, _ = run_ticks(groups, ReferenceCodec(), channel=f"vehcan-bench-{os.getpid()}-c")
        say("ticks (compiled kernels) ...")
        fast_ticks, _ = run_ticks(groups, codec, channel=f"vehcan-bench-{os.getpid()}-d",
                                  compiled=True)
        fast_timers: dict[str, list[float]] = {}
        run_ticks(groups, codec, timers=fast_timers, channel=f"vehcan-bench-{os.getpid()}-e",
                  compiled=True)
        say("replay ...")
        replay = replay_speed(log, repeats, workdir)
        say("daemon memory ...")
        rss, loaded = daemon_rss_mb(log)
        installed = importlib.util.find_spec("asammdf") is not None
        rss_with = daemon_rss_mb(log, as_run=False)[0] if installed else None
    steady, ref_steady = ticks[warmup:], ref_ticks[warmup:]
    tick = Percentiles.of(steady)
    ref = Percentiles.of(ref_steady)
    fast = Percentiles.of(fast_ticks[warmup:])
    return {
        "tick_cpu_us": tick.as_dict(),
        "first_tick_ms": round(ticks[0] / 1e3, 2),
        "ticks": len(steady), "warmup_ticks": warmup, "frames_sent": sent,
        "modules_us": _summary(timers, warmup),
        "compiled": {"note": "the strategy on compiled kernels (as replay runs it); the daemon "
                             "runs the interpreted ones",
                     "tick_cpu_us": fast.as_dict(), "first_tick_ms": round(fast_ticks[0] / 1e3, 2),
                     "modules_us": _summary(fast_timers, warmup)},
        "reference": {"codec": "cantools Database.decode_message / encode_message per frame",
                      "tick_cpu_us": ref.as_dict(),
                      "ratio_p50": round(ref.p50 / tick.p50, 2) if tick.p50 > 0 else math.nan},
        "replay_x_realtime": round(replay["default_x_realtime"], 1),
        "replay_jobs": replay["default_jobs"],
        "replay_compiled_x_realtime": round(replay["compiled_x_realtime"], 1),
        "replay_interpreted_x_realtime": round(replay["interpreted_x_realtime"], 1),
        "replay_one_process_x_realtime": round(replay["one_process_x_realtime"], 1),
        "replay_one_process_compiled_x_realtime": round(replay["one_process_compiled_x_realtime"], 1),
        "replay_process_x_realtime": round(replay["replay_process_x_realtime"], 1),
        "replay_x_realtime_cpu": round(replay["default_x_realtime_cpu"], 1),
        "load_average": [round(v, 2) for v in os.getloadavg()],
        "replay": {k: round(v, 3) for k, v in replay.items()},
        "rss_mb": round(rss, 1),
        "rss": {"asammdf_installed": installed, "asammdf_loaded": loaded,
                "with_asammdf_mb": None if rss_with is None else round(rss_with, 1)},
        "log": {"samples": len(groups), "seconds": round(len(groups) * PERIOD_S, 2)},
        "acceptance": {"tick_cpu_us.p99 <= 1500": tick.p99 <= 1500,
                       "replay_x_realtime >= 100": replay["default_x_realtime"] >= 100,
                       "rss_mb <= 150": rss <= 150},
    }


if __name__ == "__main__":
    sys.exit("vehcan.bench is run as 'vehcan bench' (see 'vehcan bench --help')")
