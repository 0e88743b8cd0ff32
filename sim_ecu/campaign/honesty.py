"""summary.md's "Honest uncertainty" section: whether each published value lies within its published
bound (`sim_ecu.campaign.coverage`'s cells), pooled over the campaign, per quantity and per family,
and the bars the service is held to.

The bars, on the cases without a spin-out (a spinning car is outside what the estimator promises
to follow; its outputs are scored all the same, in the tables):

- every quantity Q (each wheel of a per-wheel one): the truth within 2 sigma in >= `COVER_BAR`
  of the valid samples pooled over the campaign, and in >= `FAMILY_COVER_BAR` in every family;
- more than 3 sigma off in <= `OVER3_BAR` of the valid samples, pooled;
- the median case valid for >= `VALID_PCT_BAR` % of its run (what honesty may cost).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import WHEELS
from .coverage import K_FAR, K_SIGMA, PUBLISHED, SCORED

COVER_BAR = 0.9
FAMILY_COVER_BAR = 0.8
OVER3_BAR = 0.01
#: median % of the run valid, per quantity (those not named: not held to one)
VALID_PCT_BAR = {"Fx": 90.0, "Fz": 90.0, "Vx": 90.0, "mass": 90.0, "Fy": 80.0}


@dataclass(frozen=True)
class Cells:
    """One quantity's cells over cases (or case-wheels): (k,) arrays."""

    n: np.ndarray            # counted (valid) samples
    cover: np.ndarray        # fraction within 2 sigma
    over3: np.ndarray        # fraction beyond 3 sigma
    valid_pct: np.ndarray    # % of the run valid
    ratio: np.ndarray        # rms(error) / rms(sigma)

    @classmethod
    def of(cls, df, names: list[str]) -> Cells:
        """The cells of columns ``cover2_<name>`` ... for each name (several: one per wheel)."""
        def col(prefix: str) -> np.ndarray:
            return np.concatenate([df[f"{prefix}_{c}"].to_numpy(float) if f"{prefix}_{c}" in df
                                   else np.full(len(df), np.nan) for c in names])
        return cls(col("n_valid"), col("cover2"), col("over3"), col("valid_pct"), col("std_ratio"))

    def _counted(self) -> np.ndarray:
        return (self.n > 0) & np.isfinite(self.cover)

    @property
    def samples(self) -> int:
        return int(np.sum(self.n[self._counted()]))

    def pooled(self, fraction: np.ndarray) -> float:
        """A fraction pooled over the samples of every counted cell (NaN without any)."""
        k = self._counted()
        if not k.any():
            return math.nan
        return float(np.sum(np.round(fraction[k] * self.n[k])) / np.sum(self.n[k]))

    @property
    def pooled_cover(self) -> float:
        return self.pooled(self.cover)

    @property
    def pooled_over3(self) -> float:
        return self.pooled(self.over3)

    @property
    def median_valid_pct(self) -> float:
        v = self.valid_pct[np.isfinite(self.valid_pct)]
        return float(np.median(v)) if len(v) else math.nan

    def row(self) -> list[str]:
        """pooled within 2 sigma, pooled beyond 3, median % valid, median cover per case, cases
        at the bar, median ratio, cases, samples."""
        k = self._counted()
        valid = _pct(self.median_valid_pct, 1)
        if not k.any():
            return ["—", "—", valid, "—", "—", "—", "0", "0"]
        ratio = self.ratio[k & np.isfinite(self.ratio)]
        return [_pct(100 * self.pooled_cover, 1), _pct(100 * self.pooled_over3, 2), valid,
                _pct(100 * float(np.median(self.cover[k])), 1),
                _pct(100 * float(np.mean(self.cover[k] >= COVER_BAR)), 0),
                f"{float(np.median(ratio)):.2f}" if len(ratio) else "—",
                str(int(k.sum())), str(self.samples)]


def _pct(x: float, digits: int) -> str:
    return "—" if not math.isfinite(x) else f"{x:.{digits}f} %"


def quantity_columns(df, name: str) -> list[str]:
    """The column suffixes of quantity ``name`` in the table: its wheels, or itself."""
    wheels = [f"{name}_{w}" for w in WHEELS if f"cover2_{name}_{w}" in df]
    return wheels or ([name] if f"cover2_{name}" in df else [])


def table_rows(df) -> list[tuple[str, list[str]]]:
    """(row name, column suffixes) of each quantity in `PUBLISHED`'s order: a per-wheel one as all
    wheels (a case's four wheels are four cells), each wheel, and the worst wheel of each case."""
    rows = []
    for q in PUBLISHED:
        cols = quantity_columns(df, q.name)
        if len(cols) > 1:
            rows.append((f"{q.name} (all wheels)", cols))
            rows += [(f"{q.name} {c.rsplit('_', 1)[1]}", [c]) for c in cols]
            if f"cover2_{q.name}_worst" in df:
                rows.append((f"{q.name} (worst wheel of each case)", [f"{q.name}_worst"]))
        elif cols:
            rows.append((q.name, cols))
    return rows


_HEAD = (f"| quantity | within {K_SIGMA:g} sigma, pooled | beyond {K_FAR:g} sigma, pooled | "
         f"% of run valid, median | within {K_SIGMA:g} sigma, median case | cases >= "
         f"{100 * COVER_BAR:.0f} % | std ratio, median | cases | samples |")


def _family_table(good, names: list[str], metric: str) -> list[str]:
    head = "| family | " + " | ".join(names) + " |"
    lines = [head, "|---" * (len(names) + 1) + "|"]
    for label, group in good.groupby("label", sort=False):
        values = []
        for name in names:
            c = Cells.of(group, quantity_columns(group, name))
            if metric == "cover":
                values.append(_pct(100 * c.pooled_cover, 1))
            elif metric == "over3":
                values.append(_pct(100 * c.pooled_over3, 2))
            else:
                values.append(_pct(c.median_valid_pct, 1))
        lines.append(f"| {label} | " + " | ".join(values) + " |")
    return lines


def section(good) -> list[str]:
    """The "Honest uncertainty" section of the scored cases (empty without honesty columns)."""
    rows = table_rows(good)
    if not rows or not len(good):
        return []
    names = [q.name for q in PUBLISHED if quantity_columns(good, q.name)]
    lines = ["## Honest uncertainty", "",
             "Does each output lie within its published bound (`sim_ecu/campaign/coverage.py`)? A "
             "sample counts when the output went out valid and both its estimate and the truth are "
             "finite; a valid sample without a 1-sigma counts as outside any bound. 'pooled' = "
             "over every counted sample of the campaign; a case's four wheels are four cells; std "
             "ratio = rms(error) / rms(sigma): 1 honest, > 1 overconfident, < 1 conservative.", "",
             _HEAD, "|---" * 9 + "|"]
    for name, cols in rows:
        lines.append(f"| {name} | " + " | ".join(Cells.of(good, cols).row()) + " |")
    lines.append("")
    for title, metric in ((f"within {K_SIGMA:g} sigma, pooled", "cover"),
                          (f"beyond {K_FAR:g} sigma, pooled", "over3"),
                          ("% of the run valid, median case", "valid")):
        lines += [f"### Per family: {title}", ""] + _family_table(good, names, metric) + [""]
    lines += bar_lines(good)
    return lines


def bar_lines(good) -> list[str]:
    """The bars of the module docstring on the cases without a spin-out, one row per quantity
    (per wheel for a per-wheel one: its worst wheel is shown)."""
    if "spin_out" not in good:
        return []
    calm = good[~good["spin_out"].astype(bool)]
    lines = ["### Bars (cases without a spin-out)", "",
             f"| quantity | within {K_SIGMA:g} sigma pooled (>= {100 * COVER_BAR:.0f} %) | worst "
             f"family (>= {100 * FAMILY_COVER_BAR:.0f} %) | beyond {K_FAR:g} sigma pooled (<= "
             f"{100 * OVER3_BAR:g} %) | median % valid | met |", "|---|---|---|---|---|---|"]
    for name in SCORED:
        cols = quantity_columns(calm, name)
        if not cols:
            continue
        b = bars(calm, name, cols)
        lines.append(f"| {name} | {_pct(100 * b['cover'], 1)} ({b['cover_at']}) | "
                     f"{_pct(100 * b['family'], 1)} ({b['family_at']}) | "
                     f"{_pct(100 * b['over3'], 2)} ({b['over3_at']}) | "
                     f"{_pct(b['valid_pct'], 1)} ({b['valid_at']}) | {'yes' if b['met'] else 'no'} |")
    lines.append("")
    return lines


def bars(calm, name: str, cols: list[str]) -> dict:
    """One quantity's bar figures over the cases ``calm``: each figure is the worst of its
    columns (wheels), with where it is."""
    def worst(values: dict[str, float], *, high_bad: bool) -> tuple[float, str]:
        finite = {k: v for k, v in values.items() if math.isfinite(v)}
        if not finite:
            return math.nan, "—"
        key = (max if high_bad else min)(finite, key=finite.get)
        return finite[key], key
    suffix = lambda c: c.rsplit("_", 1)[1] if c != name else name  # noqa: E731
    cover, cover_at = worst({suffix(c): Cells.of(calm, [c]).pooled_cover for c in cols},
                            high_bad=False)
    over3, over3_at = worst({suffix(c): Cells.of(calm, [c]).pooled_over3 for c in cols},
                            high_bad=True)
    valid, valid_at = worst({suffix(c): Cells.of(calm, [c]).median_valid_pct for c in cols},
                            high_bad=False)
    fam: dict[str, float] = {}
    for label, group in calm.groupby("label", sort=False):
        for c in cols:
            fam[f"{label} {suffix(c)}" if len(cols) > 1 else label] = Cells.of(group, [c]).pooled_cover
    family, family_at = worst(fam, high_bad=False)
    bar = VALID_PCT_BAR.get(name)
    met = (cover >= COVER_BAR and (not math.isfinite(family) or family >= FAMILY_COVER_BAR)
           and over3 <= OVER3_BAR and (bar is None or valid >= bar))
    return {"cover": cover, "cover_at": cover_at, "family": family, "family_at": family_at,
            "over3": over3, "over3_at": over3_at, "valid_pct": valid,
            "valid_at": valid_at if bar is None else f"{valid_at}; bar {bar:g} %", "met": bool(met)}
