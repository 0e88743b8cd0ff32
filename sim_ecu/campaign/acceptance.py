"""summary.md's "Robustness bars" section: each campaign bar of the robustness work as a row with
what the campaign measured, so that re-running the campaign re-checks them.

The bars: on the cases without a spin-out, every case's worst wheel (where excited,
`summary.EXCITED_PEAK`) within the paper's worst value of Tables 2-4 (Fx 5.2, Fy 13.63, Fz 7.45,
V_x 2.73 %) and the median of each within half of it; the final mass error within the paper's 1.49 %
in every case that offers the force balance a straight acceleration or braking phase within the
friction limit (`scoring.STRAIGHT_PHASE_S` of it, ``straight_ax_phase_s``), and never "converged"
while more than 2 % off; on the spun cases V_x within 5 % and the mass unchanged (+-0.3 points) by
the episode (``spin_mass_shift_pct``); the road friction within 0.1 of the road's in >= 95 % of its
valid samples and valid in >= half of the samples after a wheel used 60 % of it. Rows for what vehcan does not estimate say so instead of a figure.
"""
from __future__ import annotations

import math

import numpy as np

from .scoring import SPIN_AFTERMATH_S, STRAIGHT_PHASE_S

MASS_CONVERGED_BAR_PCT = 2.0
SPUN_VX_BAR_PCT = 5.0
SPIN_MASS_SHIFT_BAR_PCT = 0.3
NOT_ESTIMATED = ("CG x error <= 5 cm, rolling radius error <= 0.3 % at the end of mixed drives",)
MU_WITHIN_BAR = 0.95
MU_AVAILABLE_BAR = 0.5


def _worst_wheel(df, kind: str) -> np.ndarray:
    """Per case, the largest NRMS of ``kind`` over its excited wheels (`summary.excited_values`;
    NaN: none excited)."""
    from .summary import QUANTITIES, excited_values

    stacked = np.column_stack([excited_values(df, q) for q in QUANTITIES if q.kind == kind])
    out = np.full(len(df), np.nan)
    some = np.any(np.isfinite(stacked), axis=1)
    out[some] = np.nanmax(stacked[some], axis=1)
    return out


def _row(criterion: str, values: np.ndarray, bar: float, *, what: str = "cases over") -> str:
    """A bar that every counted case must meet: how many are over it, and the worst."""
    v = values[np.isfinite(values)]
    if not len(v):
        return f"| {criterion} | {bar:g} | no case counted | — |"
    over = int(np.sum(v > bar))
    return (f"| {criterion} | {bar:g} | {what} {over} of {len(v)}, worst {float(np.max(v)):.2f} | "
            f"{'yes' if over == 0 else 'no'} |")


def _median_row(criterion: str, values: np.ndarray, bar: float) -> str:
    v = values[np.isfinite(values)]
    if not len(v):
        return f"| {criterion} | {bar:g} | no case counted | — |"
    med = float(np.median(v))
    return f"| {criterion} | {bar:g} | median {med:.2f} of {len(v)} | {'yes' if med <= bar else 'no'} |"


def acceptance_lines(good, paper_worst: dict[str, float]) -> list[str]:
    """The section's lines over the scored cases ``good`` (empty if the rows lack its columns)."""
    need = ("spin_out", "straight_ax_phase_s", "mass_error_percent")
    if not len(good) or any(c not in good for c in need):
        return []
    spun = good["spin_out"].astype(bool).to_numpy()
    calm = good[~spun]
    lines = ["## Robustness bars", "",
             "Each bar of the robustness work that a campaign measures (`sim_ecu/campaign/acceptance.py`): "
             "forces' and V_x's NRMS % of each case's worst excited wheel, on the cases without a "
             "spin-out unless the row says spun.", "",
             "| criterion | bar | measured | met |", "|---|---|---|---|"]
    for kind in ("Fx", "Fy", "Fz"):
        values = _worst_wheel(calm, kind)
        lines.append(_row(f"every case: {kind} worst wheel", values, paper_worst[kind]))
        lines.append(_median_row(f"median {kind} worst wheel", values, paper_worst[kind] / 2))
    vx = _worst_wheel(calm, "Vx")
    lines.append(_row("every case: V_x", vx, paper_worst["Vx"]))
    lines.append(_median_row("median V_x", vx, paper_worst["Vx"] / 2))
    mass = calm["mass_error_percent"].to_numpy(float)
    excited = calm["straight_ax_phase_s"].to_numpy(float) >= STRAIGHT_PHASE_S - 1e-9
    lines.append(_row(f"mass error, cases with >= {STRAIGHT_PHASE_S:g} s of straight "
                      "acceleration or braking within the friction limit",
                      np.where(excited, mass, np.nan), paper_worst["mass"]))
    lines.append(_median_row("median mass error", mass, paper_worst["mass"] / 2))
    if "mass_converged_final" in good:
        conv = good["mass_converged_final"].astype(float).to_numpy() > 0.5
        off = good["mass_error_percent"].to_numpy(float) > MASS_CONVERGED_BAR_PCT
        broken = int(np.sum(conv & off))
        lines.append(f"| converged at the end while more than {MASS_CONVERGED_BAR_PCT:g} % off "
                     f"(all cases) | 0 | {broken} of {int(np.sum(off))} cases more than "
                     f"{MASS_CONVERGED_BAR_PCT:g} % off; converged at the end in {int(np.sum(conv))} "
                     f"of {len(good)} | {'yes' if broken == 0 else 'no'} |")
    spun_df = good[spun]
    lines.append(_row("spun: V_x", spun_df["nrms_Vx"].to_numpy(float), SPUN_VX_BAR_PCT))
    if "spin_mass_shift_pct" in good:
        shift = np.abs(spun_df["spin_mass_shift_pct"].to_numpy(float))
        lines.append(_row("spun: |mass change| over the episode, points", shift,
                          SPIN_MASS_SHIFT_BAR_PCT))
        after = np.abs(spun_df["spin_mass_shift_after_pct"].to_numpy(float))
        lines.append(_row(f"spun: |mass change| to {SPIN_AFTERMATH_S:g} s after it (recovery; "
                          "information)", after, SPIN_MASS_SHIFT_BAR_PCT))
    if "vx_outside_pct" in good:
        n = good["n_vx_valid"].to_numpy(float)
        pct = good["vx_outside_pct"].to_numpy(float)
        keep = (n > 0) & np.isfinite(pct)
        pooled = float(np.sum(pct[keep] * n[keep]) / np.sum(n[keep])) if keep.any() else math.nan
        cases = int(np.sum(pct[keep] > 5.0))
        lines.append(f"| V_x valid but more than 2 x max(0.3 m/s, 2 %) off (the aided filter's bound; "
                     f"all cases, information) | | {pooled:.2f} % of {int(np.sum(n[keep]))} valid "
                     f"samples; {cases} of {int(keep.sum())} cases above 5 % | — |")
    lines += _friction_lines(good)
    lines += [f"| {text} | | not estimated by vehcan | no |" for text in NOT_ESTIMATED]
    lines.append("")
    return lines


def _fraction_row(criterion: str, hits: float, n: float, bar: float, what: str) -> str:
    if not n:
        return f"| {criterion} | {100 * bar:g} % | no sample counted | — |"
    frac = hits / n
    return (f"| {criterion} | {100 * bar:g} % | {100 * frac:.1f} % of {int(n)} {what} | "
            f"{'yes' if frac >= bar else 'no'} |")


def _friction_lines(good) -> list[str]:
    """mu-hat's two bars (`friction_score`), pooled over every case (spun included)."""
    from .friction_score import EXCITED_UTILISATION, MU_TOLERANCE

    if "n_mu_valid" not in good:
        return ["| road friction mu-hat | | not estimated by vehcan | no |"]
    total = {c: float(np.nansum(good[c].to_numpy(float)))
             for c in ("n_mu_valid", "n_mu_within", "n_mu_excited", "n_mu_excited_valid")}
    cases = int(np.sum(good["n_mu_valid"].to_numpy(float) > 0))
    return [_fraction_row(f"mu-hat within {MU_TOLERANCE:g} of the road's mu, pooled (all cases)",
                          total["n_mu_within"], total["n_mu_valid"], MU_WITHIN_BAR,
                          f"valid samples ({cases} cases with any)"),
            _fraction_row(f"mu-hat valid after a wheel first used {100 * EXCITED_UTILISATION:g} % "
                          "of mu, pooled (all cases)", total["n_mu_excited_valid"],
                          total["n_mu_excited"], MU_AVAILABLE_BAR, "samples")]
