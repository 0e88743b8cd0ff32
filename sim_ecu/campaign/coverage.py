"""Are the published 1-sigmas honest? (issue 13, item 8: "for mass, mu-hat and Fy the truth lies
within +-2 published sigma in >= 90 % of valid samples")

The estimator publishes, beside some outputs, a 1-sigma (`vehcan.estimators.types.Estimates`:
``fy_std``, ``mass_std``, ``slip_std``, later perhaps ``mu_std``, ``vx_std``). `collect` records
them over a run (with the value and its validity flag), `coverage_row` scores them against the
plant's truth. For each quantity q (and wheel W for a per-wheel one):

- a sample **counts** when the output is flagged valid, the estimate is finite, its 1-sigma is
  finite and > 0, and the truth is finite; for Fy only on a wheel whose truth peak over the run is
  at least `FY_EXCITED_PEAK` (the summary's ``EXCITED_PEAK`` idea: a lateral force that barely
  moves in straight-line braking is no test of its 1-sigma);
- ``n_cover_<q>`` = the number of samples that count;
- ``cover2_<q>`` = the fraction of those with |estimate - truth| <= 2 sigma (a Gaussian: 95.4 %;
  the issue's bar: 90 %);
- ``std_ratio_<q>`` = rms(estimate - truth) / rms(sigma) over those samples: 1 is honest, > 1
  overconfident (the error is larger than published), < 1 conservative.

Per-wheel quantities give ``<q>_FL`` ... ``<q>_RR`` and ``<q>_worst``: the wheel with the lowest
coverage (of the wheels that count), with its own n and ratio. No samples: n 0, coverage and ratio NaN.
A quantity whose value, 1-sigma or flag is not a field of `Estimates` is skipped, without error.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..params import WHEELS

#: N, the truth peak of a wheel's Fy over the run below which its coverage is not scored
#: (the same floor as `summary.EXCITED_PEAK["Fy"]`; a test keeps them equal)
FY_EXCITED_PEAK = 500.0
#: sigmas: the half-width of the interval the truth should lie in
K_SIGMA = 2.0


@dataclass(frozen=True, kw_only=True)
class PublishedQuantity:
    """An output with a published 1-sigma and where the plant keeps its truth."""

    name: str                     # column suffix: cover2_<name>, ...
    value: str                    # `Estimates` field of the estimate
    std: str                      # `Estimates` field of its 1-sigma (same units)
    valid: str                    # `Estimates` field of its validity flag
    truth: str                    # plant column; per wheel: truth_FL ... truth_RR
    excited_peak: float | None = None   # truth peak (per wheel) below which it is not scored


PUBLISHED = (
    PublishedQuantity(name="Fy", value="fy", std="fy_std", valid="fy_valid", truth="Fy",
                      excited_peak=FY_EXCITED_PEAK),                    # N
    PublishedQuantity(name="mass", value="mass", std="mass_std", valid="mass_valid", truth="mass"),
    PublishedQuantity(name="slip", value="slip", std="slip_std", valid="slip_valid", truth="kappa"),
    PublishedQuantity(name="mu", value="mu", std="mu_std", valid="mu_valid", truth="mu"),
    PublishedQuantity(name="vx", value="vx", std="vx_std", valid="vx_valid", truth="u"),  # m/s
    # the body's angles (rad); the plant's phi, theta are to the ground, the estimator's to the
    # road: the same on the campaign's flat roads, off by the bank / grade on a slope
    PublishedQuantity(name="roll", value="roll", std="roll_std", valid="roll_valid", truth="phi"),
    PublishedQuantity(name="pitch", value="pitch", std="pitch_std", valid="pitch_valid",
                      truth="theta"),
)


class Published(NamedTuple):
    """One quantity over a run: (n,) or (n, 4) arrays (wheels FL FR RL RR), in its units."""

    value: np.ndarray
    std: np.ndarray
    valid: np.ndarray             # bool


def available(estimates_type: type) -> tuple[PublishedQuantity, ...]:
    """The quantities of `PUBLISHED` whose value, 1-sigma and flag are all fields of the type."""
    names = {f.name for f in dataclasses.fields(estimates_type)}
    return tuple(q for q in PUBLISHED if {q.value, q.std, q.valid} <= names)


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
            p.value[k], p.std[k], p.valid[k] = getattr(e, q.value), getattr(e, q.std), getattr(e, q.valid)

    def result(self) -> dict[str, Published]:
        return dict(self._out)


def coverage(estimate: np.ndarray, std: np.ndarray, valid: np.ndarray,
             truth: np.ndarray) -> tuple[float, int, float]:
    """(fraction within `K_SIGMA` sigma, number of counted samples, rms(error) / rms(sigma)) of
    (n,) arrays; a sample counts when valid, the estimate, sigma and truth are finite, sigma > 0."""
    est, sd, tr = (np.asarray(a, float) for a in (estimate, std, truth))
    ok = np.asarray(valid, bool) & np.isfinite(est) & np.isfinite(sd) & (sd > 0.0) & np.isfinite(tr)
    n = int(ok.sum())
    if not n:
        return math.nan, 0, math.nan
    err, sd = est[ok] - tr[ok], sd[ok]
    covered = float(np.mean(np.abs(err) <= K_SIGMA * sd))
    ratio = float(np.sqrt(np.mean(err**2)) / np.sqrt(np.mean(sd**2)))
    return covered, n, ratio


def _cells(name: str, cov: float, n: int, ratio: float) -> dict[str, float | int]:
    return {f"cover2_{name}": cov, f"n_cover_{name}": n, f"std_ratio_{name}": ratio}


def coverage_row(columns: dict[str, np.ndarray], published: dict[str, Published]) -> dict:
    """The coverage columns (module docstring) of one run, from the plant's ``columns``."""
    row: dict[str, float | int] = {}
    for q in PUBLISHED:
        p = published.get(q.name)
        if p is None:
            continue
        if p.value.ndim == 1:
            if q.truth in columns:
                truth = np.broadcast_to(np.asarray(columns[q.truth], float), p.value.shape)
                row.update(_cells(q.name, *coverage(p.value, p.std, p.valid, truth)))
            continue
        if not any(f"{q.truth}_{w}" in columns for w in WHEELS):
            continue
        wheels = {}
        for i, w in enumerate(WHEELS):
            col = f"{q.truth}_{w}"
            if col not in columns:
                continue
            truth = np.asarray(columns[col], float)
            scored = q.excited_peak is None or float(np.max(np.abs(truth))) >= q.excited_peak
            cells = coverage(p.value[:, i], p.std[:, i], p.valid[:, i], truth) if scored \
                else (math.nan, 0, math.nan)
            row.update(_cells(f"{q.name}_{w}", *cells))
            if cells[1]:
                wheels[w] = cells
        if wheels:
            worst = min(wheels, key=lambda w: wheels[w][0])
            row.update(_cells(f"{q.name}_worst", *wheels[worst]))
        else:
            row.update(_cells(f"{q.name}_worst", math.nan, 0, math.nan))
    return row
