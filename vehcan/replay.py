"""Run the strategy over a recorded bus log (candump -L .log, or .asc / .blf via python-can) as
fast as the CPU allows, one CSV row per sensor sample."""
from __future__ import annotations

from pathlib import Path

from .can.bus import read_log
from .can.ingest import Ingest
from .config import EstimatorConfig
from .errors import VehcanError
from .estimators.strategy import Strategy

WHEELS = ("FL", "FR", "RL", "RR")
COLUMNS = (["t"] + [f"{q}_{w}" for q in ("Fx", "Fy", "Fz", "slip") for w in WHEELS]
           + ["mass", "Vx", "Vx_baseline", "roll", "pitch"]
           + [f"{q}_{w}_valid" for q in ("Fx", "Fy", "Fz", "slip") for w in WHEELS]
           + ["mass_valid", "Vx_valid", "Vx_baseline_valid", "roll_valid", "pitch_valid", "sample_counter"])


_ROW_FORMAT = ",".join(["%.2f"] + ["%.6g"] * 21 + ["%d"] * 22) + "\n"


def row_of(e, counter: int) -> str:
    """One CSV line (NaN is written as nan). A single %-format: the CSV is a large share of replay."""
    values = [e.t, *e.fx, *e.fy, *e.fz, *e.slip, e.mass, e.vx, e.vx_baseline, e.roll, e.pitch,
              *e.fx_valid, *e.fy_valid, *e.fz_valid, *e.slip_valid, e.mass_valid, e.vx_valid,
              e.vx_baseline_valid, e.roll_valid, e.pitch_valid, counter]
    return _ROW_FORMAT % tuple(values)


def replay(log: Path, out: Path, config: EstimatorConfig | None = None) -> int:
    """Returns the number of samples written."""
    ingest = Ingest()
    strategy = Strategy(config)
    last_t = None
    n = 0
    try:
        fh = open(out, "w", newline="")
    except OSError as exc:
        raise VehcanError(f"cannot write {out}: {exc.strerror}") from None
    with fh:
        fh.write(",".join(COLUMNS) + "\n")
        for t, frame_id, data, is_error in read_log(log, ids=set(ingest.input_ids)):
            for sample in ingest.feed(frame_id, data, t, is_error=is_error):
                dt = 0.01 if last_t is None else sample.t - last_t
                last_t = sample.t
                e = strategy.step(sample, dt)
                fh.write(row_of(e, round(sample.t / 0.01) & 0x0F))
                n += 1
    return n
