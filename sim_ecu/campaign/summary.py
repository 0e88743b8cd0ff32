"""summary.md: per family (SPEC label) and overall, for each quantity the median, 95th percentile and
worst over the scored cases, with the paper's values beside (its Tables 2-4, `validate.PAPER_TABLES`);
the flags; the ten worst cases with their parameters; the failed cases with their errors.

"Worst" cases are ranked by how far their worst quantity is past the paper's worst value of that
quantity (Tables 2-4, any wheel, any manoeuvre): badness = max over Fx, Fy, Fz (each wheel), V_x and
the mass error of ours / paper's worst. Badness 1 means as bad as the worst figure the paper
published; errored cases are listed separately.

An NRMS cell counts (in the statistics and in badness) only where its signal is excited: eq. 13
divides the error by the signal's own peak, so a force that barely moves (Fy in straight-line
braking or coasting, peak a few tens of N from a bias or an off-centre load) gives hundreds of per
cent for an error of 100 N, which says nothing about the force estimate. The floors
(`EXCITED_PEAK`) are well below the paper's manoeuvres (its "Max." rows: Fx ~1.7-2 kN, Fy up to
~7 kN per wheel); each table says how many cells a floor left out.

"Honest uncertainty": whether each output lies within its published bound, per quantity and per
family, and the bars it is held to (`sim_ecu.campaign.honesty`). "Robustness bars": the NRMS and
mass bars of a robustness campaign, measured (`sim_ecu.campaign.acceptance`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import WHEELS
from ..validate import PAPER_TABLES
from . import adversarial, honesty
from .acceptance import acceptance_lines

#: a campaign family that is one of the paper's manoeuvres, as run by `sim-ecu validate`
PAPER_FAMILIES = {f"paper-{name}": name for name in PAPER_TABLES}


@dataclass(frozen=True)
class Quantity:
    column: str
    name: str
    kind: str              # Fx Fy Fz Vx Vx_baseline mass converge
    wheel: int | None = None

    def paper(self, manoeuvre: str) -> float | None:
        table = PAPER_TABLES[manoeuvre]
        if self.kind in ("Fx", "Fy", "Fz"):
            return float(table[self.kind][self.wheel])
        if self.kind == "Vx":
            return float(table["Vx"])
        if self.kind == "mass":
            return float(table["mass"])
        return None

    def paper_worst(self) -> float | None:
        values = [self.paper(m) for m in PAPER_TABLES]
        return max(values) if values[0] is not None else None


QUANTITIES = tuple(
    [Quantity(f"nrms_{k}_{w}", f"{k} {w} NRMS %", k, i) for k in ("Fx", "Fy", "Fz")
     for i, w in enumerate(WHEELS)]
    + [Quantity("nrms_Vx", "V_x NRMS % (with slip)", "Vx"),
       Quantity("nrms_Vx_baseline", "V_x NRMS % (baseline)", "Vx_baseline"),
       Quantity("mass_error_percent", "mass error % (final)", "mass"),
       Quantity("mass_converge_s", "mass within 2 % after (s)", "converge")])

#: the truth peak (per wheel for forces) below which a case's NRMS of that kind is not counted
#: (module docstring): N, N, m/s
EXCITED_PEAK = {"Fx": 500.0, "Fy": 500.0, "Vx": 5.0, "Vx_baseline": 5.0}


def excited_values(df, q: Quantity) -> np.ndarray:
    """``q``'s column as floats, NaN where its signal is not excited (`EXCITED_PEAK`)."""
    values = df[q.column].to_numpy(float)
    floor = EXCITED_PEAK.get(q.kind)
    if floor is None:
        return values
    peak_col = f"max_{q.kind}_{WHEELS[q.wheel]}" if q.wheel is not None else "max_Vx"
    if peak_col not in df:
        return values
    return np.where(df[peak_col].to_numpy(float) >= floor, values, np.nan)


#: the paper's worst value per kind (any wheel, any of its three manoeuvres): badness's yardstick
PAPER_WORST = {kind: max(q.paper_worst() for q in QUANTITIES if q.kind == kind)
               for kind in ("Fx", "Fy", "Fz", "Vx", "mass")}
BADNESS_COLUMNS = [q for q in QUANTITIES if q.kind in PAPER_WORST]


def scored(df):
    return df[df["error"] == ""] if len(df) else df


def badness(df):
    """(badness, worst column) per row of scored cases."""
    ratios = np.column_stack([excited_values(df, q) / PAPER_WORST[q.kind]
                              for q in BADNESS_COLUMNS])
    ratios = np.where(np.isnan(ratios), -np.inf, ratios)     # not excited: does not count
    ratios = np.where(np.isfinite(ratios) | (ratios == -np.inf), ratios, np.inf)
    idx = np.argmax(ratios, axis=1)
    return ratios[np.arange(len(df)), idx], [BADNESS_COLUMNS[i] for i in idx]


def varied_params(df) -> list[str]:
    """The parameter columns that take more than one value in the campaign."""
    return [c for c in df.columns if c.startswith("p_") and df[c].nunique(dropna=True) > 1]


def _fmt(x, digits: int = 2) -> str:
    if x is None:
        return "—"
    if isinstance(x, float) and math.isinf(x):
        return "never"
    if isinstance(x, float) and math.isnan(x):
        return "—"
    return f"{x:.{digits}f}"


def _stats_table(group, paper_label: str, paper_of) -> list[str]:
    lines = [f"| quantity | median | 95th pct | worst | worst case | {paper_label} | cases |",
             "|---|---|---|---|---|---|---|"]
    for q in QUANTITIES:
        values = excited_values(group, q)
        v = values[~np.isnan(values)]
        counted = f"{len(v)} of {len(values)}"
        if not len(v):
            lines.append(f"| {q.name} | — | — | — | — | {_fmt(paper_of(q))} | {counted} |")
            continue
        worst_i = int(np.argmax(np.where(np.isnan(values), -np.inf, values)))
        # an infinite value (mass never within 2 %) makes interpolation meaningless: take ranks
        method = "linear" if np.all(np.isfinite(v)) else "higher"
        med = float(np.percentile(v, 50, method=method)) if len(v) else math.nan
        p95 = float(np.percentile(v, 95, method=method)) if len(v) else math.nan
        paper = paper_of(q)
        paper_text = "< 2.5 (text)" if q.kind == "converge" else _fmt(paper)
        lines.append(f"| {q.name} | {_fmt(med)} | {_fmt(p95)} | {_fmt(values[worst_i])} | "
                     f"`{group['case_id'].iloc[worst_i]}` | {paper_text} | {counted} |")
    return lines


def _flags_line(group) -> str:
    n = len(group)
    abs_tc = group["abs_tc_active"].dropna() if "abs_tc_active" in group else []
    inv = {q: group[f"invalid_pct_{q}"].median() for q in ("fx", "fy", "fz", "mass", "vx")}
    return (f"spin-out in {int(group['spin_out'].sum())} of {n}, wheel lift-off in "
            f"{int(group['lift_off'].sum())}, ABS/TC active in "
            + (f"{int(abs_tc.sum())} of {len(abs_tc)}" if len(abs_tc) else "— (not reported)")
            + "; median % of time invalid: "
            + ", ".join(f"{q} {v:.1f}" for q, v in inv.items())
            + f"; CPU per case median {group['cpu_s'].median():.2f} s")


def worst_cases(df, n: int = 10):
    """The ``n`` worst parameter points of the scored cases, worst first: for each point the case
    (seed) with the largest badness, and under ``seeds_badness`` every seed's badness (so ten
    rows are ten different conditions, and a reader sees whether the noise seed matters)."""
    good = scored(df).copy()
    if not len(good):
        return good
    b, cols = badness(good)
    good["badness"] = b
    good["worst_quantity"] = [q.name for q in cols]
    good["worst_value"] = [good[q.column].iloc[i] for i, q in enumerate(cols)]
    params = [c for c in good.columns if c.startswith("p_")]
    good["_point"] = ["|".join(map(repr, t)) for t in good[["label", *params]].itertuples(index=False)]
    seeds = good.groupby("_point").apply(
        lambda g: ", ".join(f"{s}: {v:.2f}" for s, v in zip(g["seed"], g["badness"])),
        include_groups=False)
    good["seeds_badness"] = good["_point"].map(seeds)
    worst = good.sort_values("badness", ascending=False, kind="stable").drop_duplicates("_point")
    return worst.drop(columns="_point").head(n)


def _flag_text(row) -> str:
    out = [name for name, col in (("spin-out", "spin_out"), ("lift-off", "lift_off"))
           if bool(row.get(col))]
    if row.get("abs_tc_pct") is not None and row.get("abs_tc_pct") == row.get("abs_tc_pct") \
            and row["abs_tc_pct"] > 0:
        out.append(f"ABS/TC {row['abs_tc_pct']:.0f} %")
    return ", ".join(out) or "—"


def shown_params(row, params: list[str]) -> list[str]:
    """Of the campaign's varied parameters, those the SPEC set for this row's family."""
    chosen = set(str(row.get("spec_params", "")).split())
    return [p for p in params if p[2:] in chosen] if chosen else params


def _param_text(row, params: list[str]) -> str:
    parts = []
    for p in shown_params(row, params):
        v = row[p]
        if isinstance(v, float) and math.isnan(v):
            continue
        parts.append(f"{p[2:]}={v:.3g}" if isinstance(v, float) else f"{p[2:]}={v}")
    return " ".join(parts)


def _wall_text(meta: dict) -> str:
    runs = [h for h in meta.get("history", []) if h.get("ran")]
    if not runs:
        return ""
    total = sum(h["wall_s"] for h in runs)
    where = "; ".join(sorted({h["workers"] for h in runs}))
    return (f"; cases run in {total:.0f} s of wall time on {where}"
            + (f" over {len(runs)} runs of the command" if len(runs) > 1 else ""))


def markdown(df, meta: dict) -> str:
    good = scored(df)
    failed = df[df["error"] != ""] if len(df) else df
    lines = [f"# Campaign {meta.get('name', '')}: today's estimator against the paper", "",
             f"{len(df)} cases ({len(good)} scored, {len(failed)} failed) over "
             f"{df['label'].nunique() if len(df) else 0} families; code {meta.get('code_version')}, "
             f"scenarios from `{meta.get('vocabulary')}`"
             + (", through the bus codec (DBC quantisation, E2E, ingest)" if meta.get("bus") else "")
             + _wall_text(meta) + ".", "",
             "NRMS as the paper's eq. 13 in percent over each run; the paper's values are its "
             "Tables 2-4 (`sim_ecu/validate.py`). 'worst of Tables 2-4' is the largest of its three "
             "manoeuvres. Flags: `sim_ecu/campaign/scoring.py`. An NRMS counts only where its "
             "signal is excited (truth peak at least "
             + ", ".join(f"{k} {v:g}" for k, v in EXCITED_PEAK.items() if k != "Vx_baseline")
             + " N / m/s): eq. 13 divides by the signal's own peak; 'cases' says how many counted.",
             ""]
    if len(good):
        lines += ["## Overall", "", _flags_line(good), ""]
        lines += _stats_table(good, "paper (worst of Tables 2-4)", lambda q: q.paper_worst())
        lines.append("")
        calm = good[~good["spin_out"].astype(bool)]
        if 0 < len(calm) < len(good):
            lines += [f"## Overall, the cases without a spin-out ({len(calm)} of {len(good)})", "",
                      "The paper's manoeuvres keep the car on its path; a spinning car is outside "
                      "what its Tables 2-4 measure.", ""]
            lines += _stats_table(calm, "paper (worst of Tables 2-4)", lambda q: q.paper_worst())
            lines.append("")
        for label, group in good.groupby("label", sort=False):
            family = group["family"].iloc[0]
            manoeuvre = PAPER_FAMILIES.get(family)
            lines += [f"## {label} (family {family}, {len(group)} scored)", "", _flags_line(group), ""]
            if manoeuvre:
                lines += _stats_table(group, f"paper ({manoeuvre})", lambda q, m=manoeuvre: q.paper(m))
            else:
                lines += _stats_table(group, "paper (worst of Tables 2-4)", lambda q: q.paper_worst())
            lines.append("")
        worst = worst_cases(df)
        params = varied_params(df)
        lines += ["## The ten worst cases", "",
                  "Ten different parameter points, each by its worst noise seed; "
                  "badness = the case's worst quantity / the paper's worst value of it "
                  f"(Fx {PAPER_WORST['Fx']}, Fy {PAPER_WORST['Fy']}, Fz {PAPER_WORST['Fz']}, "
                  f"V_x {PAPER_WORST['Vx']} %, mass {PAPER_WORST['mass']} %). Re-run one with "
                  "`sim-ecu campaign --case DIR ID --plots`.", "",
                  "| # | case | label | seed | badness (per seed) | worst quantity | parameters | flags |",
                  "|---|---|---|---|---|---|---|---|"]
        for i, (_, row) in enumerate(worst.iterrows(), 1):
            lines.append(f"| {i} | `{row['case_id']}` | {row['label']} | {row['seed']} | "
                         f"{row['badness']:.2f} ({row['seeds_badness']}) | "
                         f"{row['worst_quantity']} = {row['worst_value']:.2f} | "
                         f"{_param_text(row, params)} | {_flag_text(row)} |")
        lines.append("")
        lines += honesty.section(good)
        lines += adversarial.section(df)
        lines += acceptance_lines(good, PAPER_WORST)
    if len(failed):
        lines += ["## Failed cases", "", "| case | label | seed | error |", "|---|---|---|---|"]
        for _, row in failed.iterrows():
            lines.append(f"| `{row['case_id']}` | {row['label']} | {row['seed']} | "
                         f"{str(row['error']).replace('|', '/')} |")
        lines.append("")
    return "\n".join(lines)
