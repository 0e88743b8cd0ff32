"""The campaign's figures (matplotlib, Agg), each readable at a glance:

- ``heatmaps.png``: NRMS (median per cell) over road mu x payload position, one panel per
  quantity (forces: the worst wheel of each case), the paper's worst value marked on the colour bar;
- ``cdf.png``: the distribution over the cases of each quantity, the paper's worst value marked;
- ``worst10.png``: the ten worst cases, each quantity's NRMS against the paper's worst value of
  it (a dot plot, log axis), labelled with the case's family, seed and parameters.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..params import WHEELS
from .errors import CampaignError
from .summary import (PAPER_WORST, QUANTITIES, excited_values, scored, shown_params, varied_params,
                      worst_cases)

#: heatmap axes: (column, label); the first column of each that the table has is used (the
#: vocabularies' names for road mu, the payload's x and its mass)
HEATMAP_X = (("p_payload_x", "p_payload_x_m", "p_payload0_x_m"),
             "payload position x (m, + forward of the unladen sprung CG)")
HEATMAP_Y = (("p_mu",), "road mu")
PAYLOAD_MASS = ("p_payload_kg", "p_payload0_kg")
PANELS = (("Fx", "Fx NRMS % (worst wheel)"), ("Fy", "Fy NRMS % (worst wheel)"),
          ("Fz", "Fz NRMS % (worst wheel)"), ("Vx", "V_x NRMS % (with slip)"),
          ("Vx_baseline", "V_x NRMS % (baseline)"), ("mass", "final mass error %"))


def _plt():
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise CampaignError("the campaign's plots need matplotlib: pip install 'vehcan[campaign]'") from None
    return plt


def _values(df, kind: str) -> np.ndarray:
    """Per case, the worst wheel's NRMS of ``kind`` where excited (`summary.excited_values`;
    NaN where no wheel's signal is), or the V_x NRMS / the mass error."""
    if kind in ("Fx", "Fy", "Fz"):
        cols = np.column_stack([excited_values(df, q) for q in QUANTITIES
                                if q.kind == kind and q.wheel is not None])
        out = np.full(len(df), np.nan)
        some = ~np.all(np.isnan(cols), axis=1)
        out[some] = np.nanmax(cols[some], axis=1)
        return out
    return excited_values(df, next(q for q in QUANTITIES if q.kind == kind))


def heatmaps(df, path: Path, bins: int = 6) -> Path | None:
    good = scored(df)
    x_col = next((c for c in HEATMAP_X[0] if c in good), None)
    y_col = next((c for c in HEATMAP_Y[0] if c in good), None)
    mass_col = next((c for c in PAYLOAD_MASS if c in good), None)
    x_label, y_label = HEATMAP_X[1], HEATMAP_Y[1]
    if x_col is None or y_col is None:
        return None
    good = good[np.isfinite(good[x_col].to_numpy(float)) & np.isfinite(good[y_col].to_numpy(float))]
    if mass_col is not None:
        good = good[good[mass_col].to_numpy(float) > 0.0]   # no payload: its x means nothing
    if len(good) < 4:
        return None
    plt = _plt()
    x, y = good[x_col].to_numpy(float), good[y_col].to_numpy(float)
    nb = max(2, min(bins, int(math.sqrt(len(good) / 2))))
    xe = np.linspace(x.min(), x.max(), nb + 1)
    ye = np.linspace(y.min(), y.max(), nb + 1)
    xi = np.clip(np.searchsorted(xe, x, side="right") - 1, 0, nb - 1)
    yi = np.clip(np.searchsorted(ye, y, side="right") - 1, 0, nb - 1)
    from ..params import load_vehicle

    spec = load_vehicle()      # the plant's car: where its axles are on the payload's x axis
    axles = ((spec.cg_to_front_axle, "front axle"), (-spec.cg_to_rear_axle, "rear axle"))
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5), constrained_layout=True)
    for ax, (kind, title) in zip(axes.flat, PANELS):
        v = _values(good, kind)
        cell = np.full((nb, nb), np.nan)
        for i in range(nb):
            for j in range(nb):
                sel = (yi == i) & (xi == j) & np.isfinite(v)
                if sel.any():
                    cell[i, j] = np.median(v[sel])
        top = float(np.nanmax(cell)) if np.isfinite(cell).any() else 1.0
        paper = PAPER_WORST.get(kind)
        vmax = max(top, paper or 0.0) or 1.0
        mesh = ax.pcolormesh(xe, ye, np.ma.masked_invalid(cell), cmap="magma_r", vmin=0.0, vmax=vmax)
        # the cases as small dots below the numbers; each number on a light box of its own,
        # so neither a dot nor an axle's line runs through it
        ax.scatter(x, y, s=5, c="tab:cyan", edgecolors="none", alpha=0.7, zorder=2)
        for i in range(nb):
            for j in range(nb):
                if np.isfinite(cell[i, j]):
                    ax.text(0.5 * (xe[j] + xe[j + 1]), 0.5 * (ye[i] + ye[i + 1]), f"{cell[i, j]:.1f}",
                            ha="center", va="center", fontsize=8, zorder=4,
                            bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none",
                                  "alpha": 0.8})
        shown = [(pos, name) for pos, name in axles if xe[0] <= pos <= xe[-1]]
        for pos, _ in shown:
            ax.axvline(pos, color="tab:green", ls="--", lw=1.0, zorder=3)
        if shown:       # the axles' names above the panel, as ticks of a top axis
            top_axis = ax.secondary_xaxis("top")
            top_axis.set_xticks([p for p, _ in shown], [n for _, n in shown], fontsize=7,
                                color="tab:green")
            top_axis.tick_params(length=2, pad=1)
        bar = fig.colorbar(mesh, ax=ax)
        if paper:
            bar.ax.axhline(paper, color="tab:blue", lw=2)
            bar.set_label(f"blue line: the paper's worst, {paper:g}", fontsize=7, color="tab:blue")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(x_label, fontsize=8)
        ax.set_ylabel(y_label, fontsize=8)
    fig.suptitle(f"Median NRMS per cell over mu x payload position ({len(good)} cases with a payload; "
                 "dots: the cases)")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def cdfs(df, path: Path) -> Path | None:
    good = scored(df)
    if not len(good):
        return None
    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(15, 8), constrained_layout=True)
    groups = (("Fx", [f"nrms_Fx_{w}" for w in WHEELS], WHEELS),
              ("Fy", [f"nrms_Fy_{w}" for w in WHEELS], WHEELS),
              ("Fz", [f"nrms_Fz_{w}" for w in WHEELS], WHEELS),
              ("Vx", ["nrms_Vx", "nrms_Vx_baseline"], ("with slip", "baseline")),
              ("mass", ["mass_error_percent"], ("final",)),
              ("converge", ["mass_converge_s"], ("within 2 %",)))
    units = {"Fx": "Fx NRMS %", "Fy": "Fy NRMS %", "Fz": "Fz NRMS %", "Vx": "V_x NRMS %",
             "mass": "mass error %", "converge": "mass within 2 % after (s)"}
    for ax, (kind, columns, names) in zip(axes.flat, groups):
        lo, hi = math.inf, 0.0
        for col, name in zip(columns, names):
            q = next(q for q in QUANTITIES if q.column == col)
            v = excited_values(good, q)
            v = np.sort(v[~np.isnan(v)])       # (cells whose signal is not excited do not count)
            finite = v[np.isfinite(v)]
            if not len(finite):
                continue
            frac = np.arange(1, len(v) + 1) / len(v)
            ax.step(np.where(np.isfinite(v), v, finite.max()), frac, where="post", label=name)
            positive = finite[finite > 0]
            if len(positive):
                lo, hi = min(lo, positive.min()), max(hi, positive.max())
        paper = PAPER_WORST.get(kind)
        if kind == "converge":
            paper = 2.5
        if paper:
            ax.axvline(paper, color="red", ls="--", lw=1.2)
            ax.text(paper, 0.03, f" paper worst {paper:g}" if kind != "converge" else " paper ~2.5 s",
                    color="red", fontsize=8, rotation=90, va="bottom")
            lo, hi = min(lo, paper), max(hi, paper)
        if kind != "converge" and hi > 0 and lo < math.inf and hi / lo > 50:
            ax.set_xscale("log")
        ax.set_xlabel(units[kind])
        ax.set_ylabel("fraction of cases")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.suptitle(f"Distribution over {len(good)} scored cases (red: the paper's worst value, "
                 "Tables 2-4)")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


#: worst10.png: the quantities of each case, as a ratio to the paper's worst value of each
WORST_KINDS = (("Fx", "o", "tab:blue"), ("Fy", "s", "tab:orange"), ("Fz", "^", "tab:green"),
               ("Vx", "D", "tab:purple"), ("mass", "v", "tab:brown"))


def _case_label(i: int, r, params: list[str]) -> str:
    """Two lines naming a case of the ten worst: rank, label, seed and flags; its parameters."""
    ptext = ", ".join(f"{p[2:]}={r[p]:.3g}" if isinstance(r[p], float) else f"{p[2:]}={r[p]}"
                      for p in shown_params(r, params)
                      if not (isinstance(r[p], float) and math.isnan(r[p])))
    flags = [n for n, c in (("spin-out", "spin_out"), ("lift-off", "lift_off")) if c in r and bool(r[c])]
    head = f"#{i} {r['label']} seed {r['seed']}" + (f" ({', '.join(flags)})" if flags else "")
    ptext = ptext if len(ptext) <= 70 else ptext[:67] + "..."
    return f"{head}\n{ptext or '(the family defaults)'}"


def worst_figure(df, path: Path) -> Path | None:
    """The ten worst cases as a dot plot: per case (a row, worst at the top) each quantity's NRMS
    (the worst excited wheel for a force) / the paper's worst value of it, on a log axis with the
    paper's worst at 1; the worst quantity, which ranks the case, is the filled marker, with its
    value written beside it."""
    worst = worst_cases(df)
    if not len(worst):
        return None
    plt = _plt()
    params = varied_params(df)
    n = len(worst)
    fig, ax = plt.subplots(figsize=(13, 0.62 * n + 1.8), constrained_layout=True)
    y = np.arange(n)[::-1]                   # the worst case on top
    ratios = {kind: _values(worst, kind) / PAPER_WORST[kind] for kind, _, _ in WORST_KINDS}
    finite = np.concatenate([r[np.isfinite(r) & (r > 0)] for r in ratios.values()] + [np.array([1.0])])
    lo, hi = max(float(finite.min()) / 2.0, 1e-3), float(finite.max()) * 1.5
    for kind, marker, colour in WORST_KINDS:
        r = np.clip(ratios[kind], lo, hi)
        ax.scatter(r, y, marker=marker, s=46, facecolors="none", edgecolors=colour, linewidths=1.3,
                   label=f"{kind} (paper worst {PAPER_WORST[kind]:g})", zorder=3)
    for row_y, (_, r) in zip(y, worst.iterrows()):
        b = float(r["badness"])
        shown = min(max(b, lo), hi) if math.isfinite(b) else hi
        ax.plot([lo, shown], [row_y, row_y], color="0.75", lw=1.0, zorder=1)
        ax.scatter([shown], [row_y], s=70, color="black", zorder=4)
        ax.annotate(f"{r['worst_quantity']} = {r['worst_value']:.1f}  (x{b:.2f})", (shown, row_y),
                    xytext=(8, 0), textcoords="offset points", va="center", fontsize=8)
    ax.axvline(1.0, color="red", ls="--", lw=1.2, zorder=2)
    ax.text(1.0, n - 0.45, " the paper's worst", color="red", fontsize=8, va="bottom")
    ax.set_xscale("log")
    ax.set_xlim(lo, hi * 8.0)                # room for the value beside the worst marker
    ax.set_ylim(-0.7, n - 0.1)
    ax.set_yticks(y, [_case_label(i, r, params) for i, (_, r) in enumerate(worst.iterrows(), 1)],
                  fontsize=7.5)
    ax.set_xlabel("NRMS % / the paper's worst value of the quantity (log; forces: worst excited wheel)")
    ax.grid(axis="x", which="both", alpha=0.25)
    fig.legend(*ax.get_legend_handles_labels(), fontsize=8, loc="outside lower center", ncol=5)
    ax.set_title("The ten worst cases: each quantity / the paper's worst value of it (black: the "
                 "quantity that ranks the case)", fontsize=10)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def write_plots(df, folder: Path) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    out = [heatmaps(df, folder / "heatmaps.png"), cdfs(df, folder / "cdf.png"),
           worst_figure(df, folder / "worst10.png")]
    return [p for p in out if p is not None]
