"""Run the strategy over a recorded bus log (candump -L .log, or .asc / .blf via python-can) as
fast as the CPU allows, one CSV row per sensor sample.

Throughput is the point here, so a long log runs the strategy on compiled kernels
(`vehcan.filters.jit`: the same results bit for bit as the daemon's interpreted ones). Measured
here on a 60 s log (`vehcan bench`): 113 us a sample compiled against 140 interpreted, but the
first compiled run in a process also imports numba and loads its cache, 0.26-0.33 s, which the
compiled kernels earn back only after ~11000 samples (~2 minutes of driving); a shorter log runs
interpreted (`COMPILE_ABOVE_BYTES`). The strategy's outputs go to the CSV as the flat tuple of
`Strategy.step_values`, without building `Estimates` arrays."""
from __future__ import annotations

from pathlib import Path

from .can.bus import read_log
from .can.ingest import Ingest
from .config import EstimatorConfig
from .errors import VehcanError
from .estimators.strategy import Strategy
from .filters import jit

WHEELS = ("FL", "FR", "RL", "RR")
COLUMNS = (["t"] + [f"{q}_{w}" for q in ("Fx", "Fy", "Fz", "slip") for w in WHEELS]
           + ["mass", "Vx", "Vx_baseline", "roll", "pitch"]
           + [f"{q}_{w}_valid" for q in ("Fx", "Fy", "Fz", "slip") for w in WHEELS]
           + ["mass_valid", "Vx_valid", "Vx_baseline_valid", "roll_valid", "pitch_valid", "sample_counter"])


#: Logs larger than this replay on compiled kernels. A sample is 6 sensor frames, often with 4
#: truth and 7 estimate frames, at ~49 bytes a candump line: 0.3-0.85 kB a sample, so 10 MB is
#: >= 12000 samples, at or past the ~11000-sample break-even of the module docstring.
COMPILE_ABOVE_BYTES = 10_000_000

_ROW_FORMAT = ",".join(["%.2f"] + ["%.6g"] * 21 + ["%d"] * 22) + "\n"
#: the CSV's columns but the sample counter are the first values of `Strategy.step_values`
#: (`VALUE_FIELDS`, the same names in lower case; tested)
_N_COLUMNS = len(COLUMNS) - 1


def row_of(e, counter: int) -> str:
    """One CSV line (NaN is written as nan). A single %-format over Python scalars (``tolist``:
    iterating an array gives numpy scalars, slower to format): the CSV is a large share of replay."""
    return _ROW_FORMAT % (e.t, *e.fx.tolist(), *e.fy.tolist(), *e.fz.tolist(), *e.slip.tolist(),
                          e.mass, e.vx, e.vx_baseline, e.roll, e.pitch, *e.fx_valid.tolist(),
                          *e.fy_valid.tolist(), *e.fz_valid.tolist(), *e.slip_valid.tolist(),
                          e.mass_valid, e.vx_valid, e.vx_baseline_valid, e.roll_valid,
                          e.pitch_valid, counter)


#: s: a gap in the sensor frames longer than this is a restart of the bus and of the daemon with
#: it (ignition off and on; the sensor ECUs and vehcan come up together): the replay starts a fresh
#: estimator there, as a daemon started without saved state would (`sim-ecu hil` runs one daemon
#: per manoeuvre). Shorter gaps are a silent bus that the running estimator steps over.
RESTART_GAP_S = 2.0


def replay(log: Path, out: Path, config: EstimatorConfig | None = None, *,
           compiled: bool | None = None, restart_gap_s: float = RESTART_GAP_S) -> int:
    """Returns the number of samples written. ``compiled``: the strategy on compiled kernels
    (True) or the daemon's interpreted ones (False: the same results); None (default) decides by
    the log's size (`COMPILE_ABOVE_BYTES`). ``restart_gap_s``: see `RESTART_GAP_S` (inf: one
    estimator for the whole log)."""
    if compiled is None:
        try:
            compiled = Path(log).stat().st_size > COMPILE_ABOVE_BYTES
        except OSError:
            compiled = False          # read_log names the missing file

    def fresh() -> Strategy:
        was = jit.compiled_in_use()
        jit.use_compiled(compiled)
        try:
            return Strategy(config)
        finally:
            jit.use_compiled(was)

    ingest = Ingest()
    strategy = fresh()
    last_t = None
    first_frame_t = last_frame_t = None
    offset = 0.0                  # s: sample time of the current estimator's index 0 in the log
    n = 0
    try:
        fh = open(out, "w", newline="")
    except OSError as exc:
        raise VehcanError(f"cannot write {out}: {exc.strerror}") from None
    with fh:
        fh.write(",".join(COLUMNS) + "\n")
        for t, frame_id, data, is_error in read_log(log, ids=set(ingest.input_ids)):
            if first_frame_t is None:
                first_frame_t = t
            elif t - last_frame_t > restart_gap_s:
                ingest, strategy, last_t = Ingest(), fresh(), None
                offset = round((t - first_frame_t) / 0.01) * 0.01
            last_frame_t = t
            for sample in ingest.feed(frame_id, data, t, is_error=is_error):
                dt = 0.01 if last_t is None else sample.t - last_t
                last_t = sample.t
                values = strategy.step_values(sample, dt)[:_N_COLUMNS]
                if offset:
                    values = (offset + sample.t,) + values[1:]
                fh.write(_ROW_FORMAT % (*values, round(sample.t / 0.01) & 0x0F))
                n += 1
    return n
