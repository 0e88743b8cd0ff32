"""How the published road friction mu-hat scores against the plant's road.

Per case: ``n_mu_valid`` (samples with the vehicle mu-hat valid), ``n_mu_within`` (of those,
|mu-hat - mu| <= `MU_TOLERANCE`, mu the plant's road friction at that sample, the mean of the
four wheels' on a split road), ``n_mu_excited`` (samples from the first at which a wheel's truth
utilisation sqrt(F_x^2 + F_y^2) / F_z reached `EXCITED_UTILISATION` of its road's mu, on) and
``n_mu_excited_valid`` (of those, mu-hat valid). The bars: within in >= 95 % of the valid
samples, valid in >= 50 % of the excited ones; `acceptance` pools both over the cases.
"""
from __future__ import annotations

import numpy as np

from ..params import WHEELS
from .coverage import Published

MU_TOLERANCE = 0.1
EXCITED_UTILISATION = 0.6
MIN_LOAD_N = 500.0          # a wheel barely on the ground has no meaningful utilisation
FIELDS = ("n_mu_valid", "n_mu_within", "n_mu_excited", "n_mu_excited_valid")


def first_excited(columns: dict[str, np.ndarray]) -> int | None:
    """Index of the first sample at which any wheel (loaded by >= `MIN_LOAD_N`) uses at least
    `EXCITED_UTILISATION` of its road's friction; None if none does."""
    hits = np.zeros(len(columns["t"]), bool)
    for w in WHEELS:
        fz = columns[f"Fz_{w}"]
        mu = columns.get(f"mu_{w}", columns["mu"])
        used = np.hypot(columns[f"Fx_{w}"], columns[f"Fy_{w}"])
        hits |= (fz >= MIN_LOAD_N) & (used >= EXCITED_UTILISATION * mu * np.maximum(fz, 1.0))
    idx = np.flatnonzero(hits)
    return int(idx[0]) if len(idx) else None


def friction_row(columns: dict[str, np.ndarray], published: dict[str, Published]) -> dict[str, int]:
    """The case's `FIELDS` (all 0 without a published mu)."""
    out = dict.fromkeys(FIELDS, 0)
    p = published.get("mu")
    if p is None or "mu" not in columns or not len(p.value):
        return out
    valid = p.valid.astype(bool) & np.isfinite(p.value)
    err = np.abs(p.value - columns["mu"])
    out["n_mu_valid"] = int(valid.sum())
    out["n_mu_within"] = int(np.sum(valid & (err <= MU_TOLERANCE)))
    k = first_excited(columns)
    if k is not None:
        out["n_mu_excited"] = int(len(valid) - k)
        out["n_mu_excited_valid"] = int(valid[k:].sum())
    return out
