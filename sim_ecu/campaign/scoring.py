"""One case's row: the scores of ``sim-ecu validate`` (`sim_ecu.validate.score`, unchanged) flattened,
and the per-case flags, all from the plant's truth and the estimator's trace.

Flags (each with the continuous value it is decided on, so a reader can set another bar):

- **spin-out** (``spin_out``): above 5 m/s, the body slip angle |beta| = |atan2(v, u)| exceeds
  10 deg at any sample (``max_sideslip_deg``), or the yaw rate stays above what the road can turn
  the car at: |r| u > 1.5 mu g for at least 0.5 s (``max_yaw_excess`` = max |r| u / (mu g)). In a
  turn the tyres hold the car to a_y = u (beta' + r) <= mu g; a yaw rate well past mu g / u for half
  a second means the body rotates faster than its path curves: it is spinning. 10 deg of body slip
  is past what a driver recovers from (ESC interventions start at a few degrees). mu is the
  scenario's largest road friction (the ``mu`` column).
- **wheel lift-off** (``lift_off``): the smallest tyre load of the run ``min_Fz_N`` < 50 N.
- **ABS/TC active** (``abs_tc_pct``): percent of the samples in which any wheel's slip limiter
  acted (``slip_limited_<W>`` of the scenario); NaN when the scenario does not report it.
- **invalid outputs** (``invalid_pct_<q>``): percent of the samples (and wheels) in which the
  estimator flagged output q invalid, for q in fx fy fz slip mass vx vx_baseline.

- **mass excitation** (``straight_ax_phase_s``): the longest run of samples, in seconds, of straight
  acceleration or braking within the friction limit (truth: |a_x| >= 1 m/s^2, |a_y| < 0.5 m/s^2,
  above 3 m/s, no wheel's slip limiter acting). The mass bar holds it to 1.49 % in every case
  with such a phase of at least `STRAIGHT_PHASE_S`: what the force balance needs to see the mass.
- **the mass over a spin-out** (``spin_mass_shift_pct``, ``spin_mass_shift_after_pct``): the
  published mass at the end of an unstable episode (a run of moving samples past the body-slip
  bar, or past the yaw-excess bar for the hold time) less the one at its start, in percent of the
  true mass, the largest over the run's episodes; the second to 2 s after it, while the car
  recovers. NaN without a spin-out.
- **V_x valid but wrong** (``vx_outside_pct``, ``n_vx_valid``): percent of the samples above 1 m/s
  in which V_x went out valid more than 2 x max(0.3 m/s, 2 %) off the truth (the aided filter's
  validity bound, `velocity_aided` ``std_abs`` / ``std_rel``, taken as its 1-sigma promise), and
  how many such valid samples there were.
- **the final converged flag** (``mass_converged_final``): the estimator's ``mass_converged`` at
  the last sample; with ``mass_error_final_signed_pct`` it shows a converged estimate that is off.

Coverage of the published 1-sigmas (``cover2_<q>``, ``n_cover_<q>``, ``std_ratio_<q>``):
`sim_ecu.campaign.coverage`; the road friction's accuracy and availability (``n_mu_*``):
`sim_ecu.campaign.friction_score`.
"""
from __future__ import annotations

import math

import numpy as np

from ..params import WHEELS
from ..validate import Trace, score
from .coverage import Published, coverage_row
from .friction_score import friction_row

SPIN_SPEED_M_S = 5.0
SPIN_SIDESLIP_DEG = 10.0
SPIN_YAW_EXCESS = 1.5
SPIN_YAW_HOLD_S = 0.5
LIFT_OFF_N = 50.0
STRAIGHT_AX_M_S2 = 1.0      # |a_x| of a phase that excites the mass (truth)
STRAIGHT_AY_M_S2 = 0.5      # |a_y| below which the phase counts as straight
STRAIGHT_SPEED_M_S = 3.0
STRAIGHT_PHASE_S = 1.0      # the mass bar: cases with such a phase this long hold it to 1.49 %
SPIN_AFTERMATH_S = 2.0
VX_BOUND_ABS, VX_BOUND_REL = 0.3, 0.02   # m/s, 1: the aided V_x's validity bound (1-sigma)
VX_MIN_SPEED = 1.0
G = 9.81
QUANTITIES = ("fx", "fy", "fz", "slip", "mass", "vx", "vx_baseline")


def flatten_scores(doc: dict) -> dict[str, float]:
    """`validate.score`'s nested dict as flat columns: nrms_Fx_FL ..., nrms_Vx, max_Fz_RR, ..."""
    row: dict[str, float] = {}
    for label in ("Fx", "Fy", "Fz"):
        for w in WHEELS:
            row[f"nrms_{label}_{w}"] = doc["nrms_percent"][label][w]
    row["nrms_Vx"] = doc["nrms_percent"]["Vx"]
    row["nrms_Vx_baseline"] = doc["nrms_percent"]["Vx_baseline"]
    row["mass_error_percent"] = doc["mass_error_percent"]
    row["mass_converge_s"] = doc["mass_converge_s"]
    for label in ("Fx", "Fy", "Fz"):
        for w in WHEELS:
            row[f"max_{label}_{w}"] = doc["max"][label][w]
    row["max_Vx"] = doc["max"]["Vx"]
    return row


def _longest_run(mask: np.ndarray) -> int:
    best = run = 0
    for m in mask:
        run = run + 1 if m else 0
        best = max(best, run)
    return best


def _unstable(c: dict[str, np.ndarray], mu: float) -> tuple[np.ndarray, np.ndarray]:
    """Per sample: moving with |beta| past `SPIN_SIDESLIP_DEG`, and moving with the yaw excess
    past `SPIN_YAW_EXCESS` (the spin-out criteria, before the hold time)."""
    moving = c["u"] > SPIN_SPEED_M_S
    beta = np.degrees(np.abs(np.arctan2(c["v"], c["u"])))
    excess = np.abs(c["r"]) * c["u"] / (mu * G)
    return moving & (beta > SPIN_SIDESLIP_DEG), moving & (excess > SPIN_YAW_EXCESS)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of True."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def _episodes(c: dict[str, np.ndarray], mu: float, dt: float) -> list[tuple[int, int]]:
    """The unstable episodes that make a spin-out: each run past the body-slip bar, and each run
    past the yaw-excess bar that lasts the hold time; overlapping ones merged, in time order."""
    slid, turned = _unstable(c, mu)
    hold = int(round(SPIN_YAW_HOLD_S / dt))
    runs = _runs(slid) + [(a, b) for a, b in _runs(turned) if b - a + 1 >= hold]
    merged: list[tuple[int, int]] = []
    for a, b in sorted(runs):
        if merged and a <= merged[-1][1] + 1:
            merged[-1] = (merged[-1][0], max(merged[-1][1], b))
        else:
            merged.append((a, b))
    return merged


def _limited(c: dict[str, np.ndarray]) -> np.ndarray | None:
    """Per sample, whether any wheel's slip limiter acts (None if the scenario does not say)."""
    limited = [c[f"slip_limited_{w}"] for w in WHEELS if f"slip_limited_{w}" in c]
    if len(limited) != len(WHEELS):
        return None
    return np.any(np.column_stack(limited) > 0.5, axis=1)


def flags(columns: dict[str, np.ndarray], valid: dict[str, np.ndarray]) -> dict[str, float | bool]:
    c = columns
    t = c["t"]
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.01
    moving = c["u"] > SPIN_SPEED_M_S
    mu = float(np.max(c["mu"])) if "mu" in c else 1.0
    if moving.any():
        beta = np.degrees(np.abs(np.arctan2(c["v"][moving], c["u"][moving])))
        max_beta = float(beta.max())
        excess = np.abs(c["r"]) * c["u"] / (mu * G)
        max_excess = float(excess[moving].max())
        held = _longest_run(moving & (excess > SPIN_YAW_EXCESS)) * dt >= SPIN_YAW_HOLD_S - 1e-9
    else:
        max_beta = max_excess = 0.0
        held = False
    min_fz = float(min(np.min(c[f"Fz_{w}"]) for w in WHEELS))
    limited = _limited(c)
    abs_tc = math.nan if limited is None else float(100.0 * np.mean(limited))
    row: dict[str, float | bool] = {
        "spin_out": bool(max_beta > SPIN_SIDESLIP_DEG or held),
        "max_sideslip_deg": max_beta,
        "max_yaw_excess": max_excess,
        "lift_off": bool(min_fz < LIFT_OFF_N),
        "min_Fz_N": min_fz,
        "abs_tc_active": bool(abs_tc > 0.0) if math.isfinite(abs_tc) else None,
        "abs_tc_pct": abs_tc,
        "peak_ay_g": float(np.max(np.abs(c["ay"])) / G),
        "u_max_m_s": float(np.max(c["u"])),
        "mass_true_kg": float(c["mass"][0]),
        "mu_max": mu,
        "duration_s": float(t[-1] - t[0]),
    }
    for q in QUANTITIES:
        row[f"invalid_pct_{q}"] = float(100.0 * (1.0 - np.mean(valid[q])))
    return row


def case_row(columns_result, trace: Trace, valid: dict[str, np.ndarray],
             published: dict[str, Published] | None = None) -> dict:
    """Scores (as `sim-ecu validate`), flags and, given the published 1-sigmas, their coverage
    (`sim_ecu.campaign.coverage`) of one run."""
    row = {**flatten_scores(score(columns_result, trace)), **flags(columns_result.columns, valid)}
    row.update(mass_flags(columns_result.columns, trace, valid, spun=bool(row["spin_out"])))
    row.update(vx_flags(columns_result.columns, trace, valid))
    if published is not None:
        row.update(coverage_row(columns_result.columns, published))
        row.update(final_mass(columns_result.columns, published))
        row.update(friction_row(columns_result.columns, published))
    return row


def final_mass(columns: dict[str, np.ndarray], published: dict[str, Published]) -> dict[str, float]:
    """The mass at the end of the run as the estimator published it: its signed error and its
    1-sigma in percent of the true mass (``mass_error_final_signed_pct``, ``mass_std_final_pct``;
    NaN without a published mass). ``mass_converged`` (the estimator's flag) is 1-sigma < 1 % of
    the estimate (`MassConfig.converged_rel`): a converged mass more than 2 % off is a broken
    promise."""
    out = {"mass_error_final_signed_pct": math.nan, "mass_std_final_pct": math.nan}
    p = published.get("mass")
    if p is None or "mass" not in columns or not len(p.value):
        return out
    truth = float(columns["mass"][-1])
    value, std = float(p.value[-1]), float(p.std[-1])
    if math.isfinite(value) and math.isfinite(std) and truth > 0.0:
        out["mass_error_final_signed_pct"] = 100.0 * (value - truth) / truth
        out["mass_std_final_pct"] = 100.0 * std / truth
    return out


def mass_flags(columns: dict[str, np.ndarray], trace: Trace, valid: dict[str, np.ndarray], *,
               spun: bool) -> dict[str, float | bool]:
    """``straight_ax_phase_s``, ``spin_mass_shift_pct``, ``spin_mass_shift_after_pct`` and
    ``mass_converged_final`` of one run (module docstring)."""
    c = columns
    t = c["t"]
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.01
    limited = _limited(c)
    straight = ((np.abs(c["ax"]) >= STRAIGHT_AX_M_S2) & (np.abs(c["ay"]) < STRAIGHT_AY_M_S2)
                & (c["u"] > STRAIGHT_SPEED_M_S))
    if limited is not None:
        straight &= ~limited
    row: dict[str, float | bool] = {"straight_ax_phase_s": _longest_run(straight) * dt,
                                    "spin_mass_shift_pct": math.nan,
                                    "spin_mass_shift_after_pct": math.nan}
    converged = valid.get("mass_converged")
    row["mass_converged_final"] = bool(converged[-1]) if converged is not None and len(converged) else None
    mu = float(np.max(c["mu"])) if "mu" in c else 1.0
    truth = float(c["mass"][0])
    if spun and truth > 0.0:
        m = np.asarray(trace.mass, float)
        after = int(round(SPIN_AFTERMATH_S / dt))
        shifts = [(100.0 * (m[i1] - m[i0]) / truth,
                   100.0 * (m[min(i1 + after, len(m) - 1)] - m[i0]) / truth)
                  for i0, i1 in _episodes(c, mu, dt)]
        if shifts:
            row["spin_mass_shift_pct"] = float(max((s[0] for s in shifts), key=abs))
            row["spin_mass_shift_after_pct"] = float(max((s[1] for s in shifts), key=abs))
    return row


def vx_flags(columns: dict[str, np.ndarray], trace: Trace, valid: dict[str, np.ndarray]) -> dict:
    """``vx_outside_pct`` and ``n_vx_valid`` of one run (module docstring)."""
    u = np.asarray(columns["u"], float)
    est = np.asarray(trace.vx, float)
    counted = np.asarray(valid["vx"], bool) & np.isfinite(est) & (np.abs(u) > VX_MIN_SPEED)
    n = int(counted.sum())
    if not n:
        return {"vx_outside_pct": math.nan, "n_vx_valid": 0}
    bound = 2.0 * np.maximum(VX_BOUND_ABS, VX_BOUND_REL * np.abs(u[counted]))
    outside = np.abs(est[counted] - u[counted]) > bound
    return {"vx_outside_pct": float(100.0 * np.mean(outside)), "n_vx_valid": n}
