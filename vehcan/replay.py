"""Run the strategy over a recorded bus log (candump -L .log, or .asc / .blf via python-can) as
fast as the CPU allows, one CSV row per sensor sample."""
from __future__ import annotations

import csv
import math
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


def row_of(e, counter: int) -> list:
    def num(x):
        return f"{x:.6g}" if math.isfinite(x) else "nan"
    row = [f"{e.t:.2f}"]
    for arr in (e.fx, e.fy, e.fz, e.slip):
        row += [num(float(x)) for x in arr]
    row += [num(e.mass), num(e.vx), num(e.vx_baseline), num(e.roll), num(e.pitch)]
    for arr in (e.fx_valid, e.fy_valid, e.fz_valid, e.slip_valid):
        row += [str(int(bool(x))) for x in arr]
    row += [str(int(e.mass_valid)), str(int(e.vx_valid)), str(int(e.vx_baseline_valid)),
            str(int(e.roll_valid)), str(int(e.pitch_valid)), str(counter)]
    return row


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
        writer = csv.writer(fh)
        writer.writerow(COLUMNS)
        for t, frame_id, data, is_error in read_log(log):
            for sample in ingest.feed(frame_id, data, t, is_error=is_error):
                dt = 0.01 if last_t is None else sample.t - last_t
                last_t = sample.t
                e = strategy.step(sample, dt)
                writer.writerow(row_of(e, round(sample.t / 0.01) & 0x0F))
                n += 1
    return n
