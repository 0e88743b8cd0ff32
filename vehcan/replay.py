"""Run the strategy over a recorded bus log (candump -L .log, or .asc / .blf via python-can) as
fast as the CPU allows, one row per sensor sample: CSV, Parquet or MDF 4 by the output's suffix
(`vehcan.outputs`: the columns, their units, the sinks; docs/outputs.md), with a progress bar on
a terminal (`vehcan.progress`).

Two processes where the machine lets this one use two CPUs and the log is over 1 MB (`plan`;
the two-process path is `vehcan.replay_pipeline`): the strategy's hierarchy has one leaf, the
lateral-force module, so a worker runs every other module while this process reads and ingests
the log ahead of it and runs the leaf and the CSV behind it. Measured here on the 60 s bench
log (`vehcan bench`, interpreted kernels): ~70 us a sample against ~130 in one process, where
the worker's chain alone costs ~55 us; most of the rest is the two vCPUs slowing each other
(~20 % each when both are busy, measured). The same CSV byte for byte (tested).

A long log runs the strategy on compiled kernels (`vehcan.filters.jit`: the same results bit for
bit as the daemon's interpreted ones). The first compiled run in a process also imports numba and
loads its cache, 0.3-0.5 s, which the kernels earn back only on long logs: in one process they
save ~30 us a sample (100 against 130 us), i.e. after ~11000 samples (~2 minutes of driving);
pipelined ~15 us (53 against 67 us), after ~25000 (`COMPILE_ABOVE_BYTES`). The strategy's
outputs go to the CSV as the flat tuple of `Strategy.step_values`, without building `Estimates`
arrays.

Any file may be given: `vehcan.can.logs.read_log` turns what is not a readable log into one-line
`LogError`s and reads lines with a length cap; a log with nothing usable in it is a
`ReplayError` saying what it holds (`_check_usable`). The output appears complete or not at all
(`vehcan.outputs.open_sink`). The DBC and the configuration are loaded once: a restart
(`RESTART_GAP_S`) costs a fresh `Ingest` and `Strategy`, ~2-3 ms measured, where a DBC parse
per restart cost ~30 ms."""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from .can.codec import Codec
from .can.ingest import Ingest, IngestStats
from .can.logs import LogInfo, check_log_file, read_log
from .can.signal_ranges import rejection_line
from . import progress
from .config import EstimatorConfig, load_config
from .errors import VehcanError
from .estimators.values import VALUE_FIELDS
from .fileio import log_span_s
# the two-process path. BATCH and MAX_AHEAD are re-exported for reading only: `_pipelined`
# looks them up in vehcan.replay_pipeline, so that is where to set them.
from .replay_pipeline import BATCH, MAX_AHEAD  # noqa: F401 - re-exported
from .replay_pipeline import _RESTART, _pipelined, _strategy
# a car's own bus: the daemon's ticks and sample times on the log's clock
from .replay_ticks import Spans, mapped_stream

# the columns, their units and the formats (CSV, Parquet, MDF 4): vehcan.outputs
from .outputs import COLUMNS, WHEELS, open_sink  # noqa: F401 - COLUMNS, WHEELS re-exported


#: Logs larger than this replay on compiled kernels, in one process and pipelined. A sample is 6
#: sensor frames, often with 4 truth and 7 estimate frames, at ~49 bytes a candump line: 0.3-0.85
#: kB a sample, so 10 MB is >= 12000 samples and 30 MB >= 35000, past the break-evens of the
#: module docstring.
COMPILE_ABOVE_BYTES = {1: 10_000_000, 2: 30_000_000}

#: a row's values up to the sample counter are the first values of `Strategy.step_values`
#: (`VALUE_FIELDS`, the same names in lower case; tested); after the counter and the sample's
#: inputs come the 1-sigma of each value (`X_std` beside `X` and `X_valid`, the same units), the
#: mass's converged flag and the road friction mu-hat
_N_COLUMNS = COLUMNS.index("sample_counter")
_STD = slice(VALUE_FIELDS.index("fx_FL_std"), VALUE_FIELDS.index("mass_converged") + 1)
_MU = tuple(VALUE_FIELDS.index(f) for f in ("mu", "mu_valid", "mu_std"))


#: s: a gap in the sensor frames longer than this is a restart of the bus and of the daemon with
#: it (ignition off and on; the sensor ECUs and vehcan come up together): the replay starts a fresh
#: estimator there, as a daemon started without saved state would (`sim-ecu hil` runs one daemon
#: per manoeuvre). Shorter gaps are a silent bus that the running estimator steps over.
RESTART_GAP_S = 2.0


#: Logs smaller than this replay in one process: starting the worker costs ~40-50 ms (fork, the
#: queues' threads, the idle vCPU's ramp-up), which the second core saves back only after ~1200
#: samples (measured: 179 against 174 ms at 1224 samples, 227 against 283 ms at 2041). 1 MB is
#: >= 1200 samples.
PIPELINE_ABOVE_BYTES = 1_000_000


class ReplayError(VehcanError):
    """A log with nothing usable in it (no sensor frames, none accepted, no valid estimate)."""


#: the estimates of the summary and their validity columns
VALID_GROUPS = {"Fx": [f"Fx_{w}_valid" for w in WHEELS], "Fy": [f"Fy_{w}_valid" for w in WHEELS],
                "Fz": [f"Fz_{w}_valid" for w in WHEELS], "slip": [f"slip_{w}_valid" for w in WHEELS],
                "mass": ["mass_valid"], "Vx": ["Vx_valid"], "roll": ["roll_valid"],
                "pitch": ["pitch_valid"]}
_FLAGS = slice(COLUMNS.index("Fx_FL_valid"), _N_COLUMNS)     # the validity flags of a row
_SHOW_EVERY = 500                  # rows (5 s of driving) between updates of the progress bar


@dataclass
class ReplayResult:
    """What `run_replay` did."""

    samples: int
    restarts: int                  # fresh estimators started at sensor gaps (`RESTART_GAP_S`)
    valid_percent: dict            # estimate (`VALID_GROUPS`) -> % of samples valid (per wheel: mean)
    log: LogInfo
    ingest: IngestStats            # summed over the estimators
    jobs: int = 1
    compiled: bool = False
    #: a car's own bus: mapped signal -> (readings rejected by its range, readings)
    range_rejected: dict = field(default_factory=dict)
    #: s of driving by the log's clock: each estimator's first-to-last sensor frame, summed
    driving_s: float = 0.0

    def summary(self) -> str:
        """Validity, one line: 'valid (% of samples): Fx 98.9, Fy 97.8, ...'; and a second,
        'out of range (rejected): MSG.SIG 5412 of 6000, ...', when a range rejected readings."""
        line = "valid (% of samples): " + ", ".join(
            f"{name} {pct:.1f}" for name, pct in self.valid_percent.items())
        rejected = rejection_line(self.range_rejected)
        return line if rejected is None else f"{line}\n{rejected}"


def replay(log: Path, out: Path, config: EstimatorConfig | None = None, *,
           compiled: bool | None = None, restart_gap_s: float = RESTART_GAP_S,
           jobs: int | None = None, channel: str | None = None) -> int:
    """`run_replay`; returns the number of samples written."""
    return run_replay(log, out, config, compiled=compiled, restart_gap_s=restart_gap_s,
                      jobs=jobs, channel=channel).samples


def run_replay(log: Path, out: Path, config: EstimatorConfig | None = None, *,
               compiled: bool | None = None, restart_gap_s: float = RESTART_GAP_S,
               jobs: int | None = None, channel: str | None = None) -> ReplayResult:
    """Replay ``log`` into ``out`` (.csv, .parquet or .mf4: `vehcan.outputs.open_sink`). ``compiled``: the strategy on compiled kernels
    (True) or the daemon's interpreted ones (False: the same results); None (default) decides by
    the log's size and ``jobs`` (`COMPILE_ABOVE_BYTES`). ``restart_gap_s``: see `RESTART_GAP_S`
    (inf: one estimator for the whole log). ``jobs``: 1 runs everything in this process; 2
    pipelines it over two (`_pipelined`: the same CSV, byte for byte); None (default) takes 2
    when this process may run on two or more CPUs and the log is larger than
    `PIPELINE_ABOVE_BYTES` (`plan`). ``channel``: replay only that channel's frames (candump's
    interface column, python-can's ``msg.channel``); without it, sensor frames on more than
    one channel are an error (`vehcan.can.logs.MixedChannelsError`).

    ``out`` appears complete or not at all: it is written to a temporary file beside it
    and renamed at the end; an error or an interrupt (KeyboardInterrupt) removes it. A log with
    nothing usable — no sensor frames, none accepted (another car's frames with our IDs fail
    the E2E check), or no estimate ever valid — is a `ReplayError` that says what was found; a
    file that is not a readable log is a `vehcan.can.logs.LogError`."""
    jobs, compiled = plan(log, jobs=jobs, compiled=compiled)
    check_log_file(Path(log))            # before any work, and before the output is made
    out = Path(out)
    if out.exists() and os.path.samefile(out, log):
        raise ReplayError(f"the output {out} is the log itself")
    # built once for the whole log: a restart costs a fresh Ingest and Strategy (~1 ms), not
    # a DBC parse (~28 ms) and a config load (~1 ms) as well
    config = config if config is not None else load_config()
    signal_map = config.signal_map()       # [inputs]: a car's own bus, samples made on ticks
    codec = Codec()
    reading = _Reading(LogInfo())
    meta = {"log": Path(log).name}
    with open_sink(out, meta=meta) as sink, \
            progress.bar(_whole(log_span_s(log)), "replay", unit="s") as shown:
        writer = _Writer(sink, config.vehicle.wheel_radius_dynamic, shown)
        if signal_map is None:
            stream = _sample_stream(log, restart_gap_s, codec, channel, reading)
        else:
            stream = mapped_stream(log, restart_gap_s, signal_map, channel, reading)
        if jobs == 1:
            _sequential(stream, writer, config, compiled)
        else:
            _pipelined(stream, writer, config, compiled)
        result = ReplayResult(samples=writer.n, restarts=reading.restarts,
                              valid_percent=writer.valid_percent(), log=reading.info,
                              ingest=reading.ingest_stats(), jobs=jobs, compiled=compiled,
                              range_rejected=reading.range_rejected(),
                              driving_s=reading.spans.span_s)
        _check_usable(Path(log), result, channel, mapped=signal_map is not None)
    return result


#: a log in which more of the sensor frames fail the E2E/DLC/range checks than this share is
#: not a vehcan log (another car's frames on vehcan's IDs: a random payload passes the 8-bit CRC
#: 1 time in 256, and a few such frames make a sample now and then)
MAX_REJECTED_SHARE = 0.5


def _check_usable(log: Path, r: ReplayResult, channel: str | None, mapped: bool = False) -> None:
    """ReplayError if the replay found nothing usable, saying what it found."""
    info = r.log
    on = f" on channel {channel!r}" if channel is not None else ""
    if info.passed == 0:
        what = "vehcan sensor frames" if not mapped else "sensor frames of the [inputs] messages"
        raise ReplayError(f"no {what}{on} in {log} ({info.describe()})")
    s = r.ingest
    data_frames = s.frames - s.error_frames
    if r.samples == 0 or s.rejected > MAX_REJECTED_SHARE * data_frames:
        raise ReplayError(
            f"no usable sensor samples in {log}: of {data_frames} sensor frames{on}, "
            f"{s.rejected} failed the DLC/CRC/range checks ({r.samples} samples); "
            "a log of another car or DBC?")
    if not any(r.valid_percent.values()):
        raise ReplayError(
            f"{r.samples} samples from {log}{on} but no estimate was ever valid "
            f"({s.incomplete_samples} incomplete samples, {s.rejected} frames rejected); "
            "too short, or inputs missing throughout?")


class _Reading:
    """What `_sample_stream` found, for the report: the log's `LogInfo`, the restarts, the
    ingest statistics of every estimator, the stretches' spans on the log's clock."""

    def __init__(self, info: LogInfo) -> None:
        self.info = info
        self.restarts = 0
        self.spans = Spans()
        self.ingests: list[Ingest] = []

    def range_rejected(self) -> dict[str, tuple[int, int]]:
        """Per mapped signal, summed over the estimators: (rejected by its range, readings)."""
        total: dict[str, tuple[int, int]] = {}
        for ingest in self.ingests:
            if not hasattr(ingest, "range_rejections"):
                continue                # vehcan's own bus: ranges are the codec's
            for name, (bad, n) in ingest.range_rejections().items():
                old_bad, old_n = total.get(name, (0, 0))
                total[name] = (old_bad + bad, old_n + n)
        return total

    def ingest_stats(self) -> IngestStats:
        total = IngestStats()
        for ingest in self.ingests:
            for name, value in vars(ingest.stats).items():
                setattr(total, name, getattr(total, name) + value)
        return total


class _Writer:
    """The output's rows (`vehcan.outputs.COLUMNS`, to a sink of `open_sink`), counted, with
    the validity flags tallied (per distinct combination: a dict increment a row, not 21
    additions) and the progress shown every `_SHOW_EVERY` rows. ``radius``: m, the dynamic wheel
    radius that makes the wheel speeds circumferential speeds."""

    def __init__(self, sink, radius: float, shown=None) -> None:
        self._write = sink.write
        self.radius = radius
        self.n = 0
        self._flags: dict[tuple, int] = {}
        self._shown, self._shown_s = shown, 0

    def write(self, values: tuple, sample, offset: float) -> None:
        """One row from a `Strategy.step_values` tuple and the ``sample`` it stepped on: the
        values' first `_N_COLUMNS`, the sample counter, the sample's inputs, the 1-sigmas, the
        mass's converged flag and mu-hat."""
        t = sample.t
        mu = tuple(values[i] for i in _MU)
        if offset:
            values = (offset + t,) + values[1:]
        r = self.radius
        w = sample.omega.tolist()
        self._write((*values[:_N_COLUMNS], round(t / 0.01) & 0x0F,
                     w[0] * r, w[1] * r, w[2] * r, w[3] * r, *sample.torque_valid.tolist(),
                     *sample.omega_valid.tolist(), sample.steer_valid, sample.accel_valid,
                     sample.gyro_valid, *values[_STD], *mu))
        flags = values[_FLAGS]
        self._flags[flags] = self._flags.get(flags, 0) + 1
        self.n += 1
        if self._shown is not None and not self.n % _SHOW_EVERY:
            now = int(offset + t)          # whole seconds of driving: the bar counts them
            self._shown.update(now - self._shown_s)
            self._shown_s = now

    def valid_percent(self) -> dict[str, float]:
        sums = [0] * (_FLAGS.stop - _FLAGS.start)
        for flags, count in self._flags.items():
            for i, f in enumerate(flags):
                if f:
                    sums[i] += count
        out = {}
        for name, cols in VALID_GROUPS.items():
            idx = [COLUMNS.index(c) - _FLAGS.start for c in cols]
            out[name] = 100.0 * sum(sums[i] for i in idx) / (len(idx) * self.n) if self.n else 0.0
        return out


def plan(log: Path, *, jobs: int | None = None, compiled: bool | None = None) -> tuple[int, bool]:
    """(jobs, compiled) that `replay` runs this log with: the given ones, or its defaults."""
    try:
        size = Path(log).stat().st_size
    except OSError:
        size = 0                  # read_log names the missing file
    if jobs is None:
        jobs = 2 if (len(os.sched_getaffinity(0)) >= 2 and size > PIPELINE_ABOVE_BYTES) else 1
    if jobs not in (1, 2):
        raise VehcanError(f"replay jobs must be 1 or 2, not {jobs}")
    if compiled is None:
        compiled = size > COMPILE_ABOVE_BYTES[jobs]
    return jobs, bool(compiled)


def _sample_stream(log: Path, restart_gap_s: float, codec: Codec, channel: str | None,
                   reading: _Reading):
    """The log's sensor samples as (sample, dt, offset) in order, with `_RESTART` where a new
    estimator starts (a sensor gap longer than ``restart_gap_s``); ``offset``: s, the sample time
    of the current estimator's index 0 in the log. Every `Ingest` shares ``codec``."""
    ingest = Ingest(codec)
    reading.ingests.append(ingest)
    last_t = None
    first_frame_t = last_frame_t = None
    offset = 0.0
    for t, frame_id, data, is_error in read_log(log, ids=set(ingest.input_ids), channel=channel,
                                                one_channel=True, info=reading.info):
        if first_frame_t is None:
            first_frame_t = t
        elif t - last_frame_t > restart_gap_s:
            ingest, last_t = Ingest(codec), None
            reading.ingests.append(ingest)
            reading.restarts += 1
            offset = round((t - first_frame_t) / 0.01) * 0.01
            reading.spans.restart()
            yield _RESTART
        last_frame_t = t
        reading.spans.frame(t)
        for sample in ingest.feed(frame_id, data, t, is_error=is_error):
            dt = 0.01 if last_t is None else sample.t - last_t
            last_t = sample.t
            yield sample, dt, offset


def _whole(seconds: float | None) -> int | None:
    """The progress bar's total: whole seconds of driving (None: unknown, a counter)."""
    return None if seconds is None else max(1, round(seconds))


def _sequential(stream, writer: _Writer, config: EstimatorConfig, compiled: bool) -> None:
    strategy = _strategy(config, compiled)
    write = writer.write
    for item in stream:
        if item is _RESTART:
            strategy = _strategy(config, compiled)
            continue
        sample, dt, offset = item
        write(strategy.step_values(sample, dt), sample, offset)
