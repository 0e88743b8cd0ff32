"""summary.md's "Adversarial bars" section, for the cases played through a fault schedule (the
`faults` key of a family, `sim_ecu.faults`; `campaigns/adversarial.toml`: frames that pass E2E but
lie), on those without a spin-out (as the honesty bars: a spinning car is outside what the
estimator promises to follow). What a consumer of the estimates needs of a lying bus:

- no valid estimate far from the truth: pooled over the fault cases, beyond 3 sigma in at most
  `OVER3_BAR` of the valid samples, for every quantity (its worst wheel for a per-wheel one);
- the estimator never fails: no case ends in an error;
- the persisted mass (what the daemon saves, `Strategy.learned_state`) moves by less than
  `SHIFT_BAR` of its 1-sigma from just before the first fault to the end of the run.
"""
from __future__ import annotations

import math

import numpy as np

from .coverage import SCORED
from .honesty import Cells, _pct, quantity_columns

OVER3_BAR = 0.005
SHIFT_BAR = 2.0


def fault_cases(df):
    """The rows played through a fault schedule (none: an empty frame)."""
    if "faults" not in df:
        return df.iloc[0:0]
    return df[df["faults"].fillna("").astype(str) != ""]


def _calm(df):
    return df[~df["spin_out"].astype(bool)] if "spin_out" in df else df


def bars(df) -> dict:
    """The section's figures: per quantity (worst column) pooled over3 and where; failed cases;
    the largest persisted-mass shift in sigmas and its case."""
    cases = fault_cases(df)
    good = _calm(cases[cases["error"] == ""])
    over3 = {}
    for name in SCORED:
        cols = quantity_columns(good, name)
        if not cols:
            continue
        per = {c: Cells.of(good, [c]).pooled_over3 for c in cols}
        finite = {c: v for c, v in per.items() if math.isfinite(v)}
        worst = max(finite, key=finite.get) if finite else "—"
        over3[name] = (finite.get(worst, math.nan), worst,
                       Cells.of(good, cols).samples)
    shift = good["persist_shift_sigma"].to_numpy(float) if "persist_shift_sigma" in good else np.array([])
    k = int(np.nanargmax(shift)) if len(shift) and np.isfinite(shift).any() else None
    failed = int(np.sum(cases["error"] != ""))
    return {"cases": len(cases), "failed": failed, "spun": len(cases) - failed - len(good), "over3": over3,
            "shift_max": float(shift[k]) if k is not None else math.nan,
            "shift_case": f"{good['case_id'].iloc[k]} ({good['label'].iloc[k]})" if k is not None else "—",
            "shift_over": int(np.sum(shift >= SHIFT_BAR))}


def section(df) -> list[str]:
    """The section (empty without fault cases)."""
    b = bars(df)
    if not b["cases"]:
        return []
    lines = ["## Adversarial bars", "",
             f"{b['cases']} cases played through a fault schedule (`sim_ecu/faults.py`, lies: "
             f"`sim_ecu/lies.py`), {b['spun']} of them spun out (not counted); bars of "
             "`sim_ecu/campaign/adversarial.py`.", "",
             "| criterion | bar | measured | met |", "|---|---|---|---|"]
    for name, (value, where, samples) in b["over3"].items():
        met = math.isfinite(value) and value <= OVER3_BAR or samples == 0
        lines.append(f"| {name}: beyond 3 sigma, pooled (worst column) | <= {100 * OVER3_BAR:g} % | "
                     f"{_pct(100 * value, 2)} ({where}; {samples} valid samples) | "
                     f"{'yes' if met else 'no'} |")
    lines.append(f"| cases that failed (the estimator raised) | 0 | {b['failed']} of {b['cases']} | "
                 f"{'yes' if b['failed'] == 0 else 'no'} |")
    shift = b["shift_max"]
    lines.append(f"| persisted mass shift over the faults, largest | < {SHIFT_BAR:g} sigma | "
                 f"{shift:.2f} sigma ({b['shift_case']}); {b['shift_over']} cases at the bar | "
                 f"{'yes' if b['shift_over'] == 0 else 'no'} |")
    lines.append("")
    return lines
