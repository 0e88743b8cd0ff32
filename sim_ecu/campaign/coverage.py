"""Are the published values within their published bounds? The honesty of every output.

The estimator publishes beside each output a validity flag and a 1-sigma (`vehcan.estimators.
types.Estimates`: ``fx`` / ``fx_valid`` / ``fx_std`` and so on). A consumer acts on both: a value
flagged valid promises that its truth lies within a few of its sigmas. `Collector` records value,
1-sigma and flag of each quantity over a run, `coverage_row` scores them against the plant's truth.

For each quantity Q (and wheel W for a per-wheel one: ``Q_FL`` ... ``Q_RR``), over one run:

- a sample **counts** when the output is flagged valid and both its estimate and the truth are
  finite; ``n_valid_Q`` is their number;
- ``cover2_Q``: the fraction of the counted samples with |estimate - truth| <= 2 sigma (a
  Gaussian: 95.4 %). A counted sample without a finite sigma > 0 is not covered: a value published
  valid with no bound at all keeps no promise;
- ``over3_Q``: the fraction of the counted samples more than 3 sigma off (a Gaussian: 0.27 %),
  again including those without a bound;
- ``valid_pct_Q``: the percentage of the run's samples in which the output went out valid (and
  finite): what the honesty costs in availability;
- ``std_ratio_Q``: rms(estimate - truth) / rms(sigma) over the counted samples with a bound: 1 is
  honest, > 1 overconfident, < 1 conservative.

Per-wheel quantities also give ``Q_worst``: the wheel with the lowest coverage of the wheels that
count, with its own cells. No counted sample: n 0, the fractions and the ratio NaN.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..params import WHEELS

#: sigmas: the half-width of the interval the truth should lie in, and the "far off" one
K_SIGMA = 2.0
K_FAR = 3.0


@dataclass(frozen=True, kw_only=True)
class PublishedQuantity:
    """An output with a published 1-sigma and where the plant keeps its truth."""

    name: str                     # column suffix: cover2_<name>, ...
    value: str                    # `Estimates` field of the estimate
    std: str                      # `Estimates` field of its 1-sigma (same units)
    valid: str                    # `Estimates` field of its validity flag
    truth: str                    # plant column; per wheel: truth_FL ... truth_RR
    unit: str


PUBLISHED = (
    PublishedQuantity(name="Fx", value="fx", std="fx_std", valid="fx_valid", truth="Fx", unit="N"),
    PublishedQuantity(name="Fy", value="fy", std="fy_std", valid="fy_valid", truth="Fy", unit="N"),
    PublishedQuantity(name="Fz", value="fz", std="fz_std", valid="fz_valid", truth="Fz", unit="N"),
    PublishedQuantity(name="Vx", value="vx", std="vx_std", valid="vx_valid", truth="u", unit="m/s"),
    PublishedQuantity(name="mass", value="mass", std="mass_std", valid="mass_valid", truth="mass",
                      unit="kg"),
    # the plant's road friction at each sample (the mean of the wheels' on a split road)
    PublishedQuantity(name="mu", value="mu", std="mu_std", valid="mu_valid", truth="mu", unit="1"),
    PublishedQuantity(name="slip", value="slip", std="slip_std", valid="slip_valid",
                      truth="kappa", unit="1"),
    # the body's angles; the plant's phi, theta are to the ground, the estimator's to the road:
    # the same on a flat road, off by the bank / grade on a slope
    PublishedQuantity(name="roll", value="roll", std="roll_std", valid="roll_valid", truth="phi",
                      unit="rad"),
    PublishedQuantity(name="pitch", value="pitch", std="pitch_std", valid="pitch_valid",
                      truth="theta", unit="rad"),
)
#: the quantities the honesty bars hold (roll and pitch are reported beside them)
SCORED = ("Fx", "Fy", "Fz", "Vx", "mass", "mu", "slip")


class Published(NamedTuple):
    """One quantity over a run: (n,) or (n, 4) arrays (wheels FL FR RL RR), in its units."""

    value: np.ndarray
    std: np.ndarray
    valid: np.ndarray             # bool


class Honesty(NamedTuple):
    """One quantity's (or one wheel's) cells of a run (module docstring)."""

    n_valid: int
    cover2: float
    over3: float
    valid_pct: float
    std_ratio: float


def available(estimates_type: type) -> tuple[PublishedQuantity, ...]:
    """The quantities of `PUBLISHED` whose value and flag are fields of the type (a missing
    1-sigma is scored as no bound)."""
    names = {f.name for f in dataclasses.fields(estimates_type)}
    return tuple(q for q in PUBLISHED if {q.value, q.valid} <= names)


class Collector:
    """Records the published quantities of each step's `Estimates` at its sample index.

    ``quantities`` defaults to those `available` on the first step's type. The arrays are
    allocated on the first step a quantity is seen (their shape is the field's)."""

    def __init__(self, n: int, quantities: tuple[PublishedQuantity, ...] | None = None) -> None:
        self.n = n
        self._quantities = quantities
        self._out: dict[str, Published] = {}

    def add(self, k: int, e) -> None:
        if self._quantities is None:
            self._quantities = available(type(e))
        for q in self._quantities:
            if q.name not in self._out:
                shape = (self.n, *np.shape(getattr(e, q.value)))
                self._out[q.name] = Published(np.full(shape, np.nan), np.full(shape, np.nan),
                                              np.zeros(shape, bool))
            p = self._out[q.name]
            p.value[k], p.valid[k] = getattr(e, q.value), getattr(e, q.valid)
            p.std[k] = getattr(e, q.std, math.nan)

    def result(self) -> dict[str, Published]:
        return dict(self._out)


_NOTHING = Honesty(0, math.nan, math.nan, math.nan, math.nan)


def honesty(estimate: np.ndarray, std: np.ndarray, valid: np.ndarray,
            truth: np.ndarray) -> Honesty:
    """The cells of (n,) arrays (module docstring)."""
    est, sd, tr = (np.asarray(a, float) for a in (estimate, std, truth))
    out = np.asarray(valid, bool) & np.isfinite(est)
    valid_pct = float(100.0 * np.mean(out)) if len(out) else math.nan
    ok = out & np.isfinite(tr)
    n = int(ok.sum())
    if not n:
        return _NOTHING._replace(valid_pct=valid_pct)
    err, sd = np.abs(est[ok] - tr[ok]), sd[ok]
    bounded = np.isfinite(sd) & (sd > 0.0)
    covered = bounded & (err <= K_SIGMA * np.where(bounded, sd, 0.0))
    near = bounded & (err <= K_FAR * np.where(bounded, sd, 0.0))
    ratio = (float(np.sqrt(np.mean(err[bounded] ** 2)) / np.sqrt(np.mean(sd[bounded] ** 2)))
             if bounded.any() else math.nan)
    return Honesty(n, float(np.mean(covered)), float(np.mean(~near)), valid_pct, ratio)


def cells(name: str, h: Honesty) -> dict[str, float | int]:
    """The columns of one quantity (or wheel) ``name``."""
    return {f"n_valid_{name}": h.n_valid, f"cover2_{name}": h.cover2, f"over3_{name}": h.over3,
            f"valid_pct_{name}": h.valid_pct, f"std_ratio_{name}": h.std_ratio}


def coverage_row(columns: dict[str, np.ndarray], published: dict[str, Published]) -> dict:
    """The honesty columns (module docstring) of one run, from the plant's ``columns``."""
    row: dict[str, float | int] = {}
    for q in PUBLISHED:
        p = published.get(q.name)
        if p is None:
            continue
        if p.value.ndim == 1:
            if q.truth in columns:
                truth = np.broadcast_to(np.asarray(columns[q.truth], float), p.value.shape)
                row.update(cells(q.name, honesty(p.value, p.std, p.valid, truth)))
            continue
        wheels = {}
        for i, w in enumerate(WHEELS):
            col = f"{q.truth}_{w}"
            if col not in columns:
                continue
            h = honesty(p.value[:, i], p.std[:, i], p.valid[:, i], np.asarray(columns[col], float))
            row.update(cells(f"{q.name}_{w}", h))
            if h.n_valid:
                wheels[w] = h
        if wheels:
            worst = min(wheels, key=lambda w: wheels[w].cover2)
            row.update(cells(f"{q.name}_worst", wheels[worst]))
        elif any(f"{q.truth}_{w}" in columns for w in WHEELS):
            row.update(cells(f"{q.name}_worst", _NOTHING))
    return row
