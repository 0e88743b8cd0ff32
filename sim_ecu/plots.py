"""PNG figures like the paper's Figures 4-8: estimate vs actual per wheel, mass, both velocities."""
from __future__ import annotations

from pathlib import Path


from .errors import SimEcuError
from .params import WHEELS


def _save(plt, fig, title: str, path: Path) -> Path:
    fig.suptitle(title)
    fig.text(0.99, 0.005, GAPS_NOTE, ha="right", va="bottom", fontsize=7, color="0.35")
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


#: what a gap in an estimate's line is, said on every figure
GAPS_NOTE = "gaps in an estimate: published invalid (or no estimate for that sample)"


def plot_run(result, trace, folder: Path, *, source: str = "offline") -> list[Path]:
    """Estimate against the plant's truth, one figure per quantity. ``source`` says where the
    estimates came from ("offline": the strategy run on the samples; "over the bus": what the
    service published), in each figure's title."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise SimEcuError("--plots needs matplotlib: pip install 'vehcan[plot]'") from None
    folder.mkdir(parents=True, exist_ok=True)
    c = result.columns
    t = c["t"]
    written = []
    for label, key in (("Fx", "fx"), ("Fy", "fy"), ("Fz", "fz")):
        fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
        for i, (ax, w) in enumerate(zip(axes.flat, WHEELS)):
            ax.plot(t, c[f"{label}_{w}"], "k-", lw=1.2, label=f"{label}{w} actual")
            ax.plot(t, getattr(trace, key)[:, i], "r--", lw=1.0, label=f"{label}{w} estimated")
            ax.set_title(w)
            ax.set_ylabel("N")
            ax.grid(alpha=0.3)
        for ax in axes[1]:
            ax.set_xlabel("t (s)")
        axes[0, 0].legend(loc="best", fontsize=8)
        written.append(_save(plt, fig, f"{result.manoeuvre}: {label} per wheel, estimate ({source}) vs actual", folder / f"{result.manoeuvre}_{label}.png"))
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a1.plot(t, c["mass"], "k-", label="m actual")
    a1.plot(t, trace.mass, "r--", label="m estimated")
    a1.set_ylabel("kg")
    a1.legend()
    a1.grid(alpha=0.3)
    a2.plot(t, 100 * (trace.mass - c["mass"]) / c["mass"], "r-")
    a2.axhline(2, color="grey", lw=0.8, ls=":")
    a2.axhline(-2, color="grey", lw=0.8, ls=":")
    a2.set_ylabel("error (%)")
    a2.set_xlabel("t (s)")
    a2.grid(alpha=0.3)
    written.append(_save(plt, fig, f"{result.manoeuvre}: mass estimate ({source})", folder / f"{result.manoeuvre}_mass.png"))
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, c["u"], "k-", label="u actual")
    ax.plot(t, trace.vx_baseline, "b:", label="V_x without slip estimation (baseline)")
    ax.plot(t, trace.vx, "r--", label="V_x with slip estimation")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("m/s")
    ax.grid(alpha=0.3)
    ax.legend()
    written.append(_save(plt, fig, f"{result.manoeuvre}: longitudinal velocity ({source})", folder / f"{result.manoeuvre}_Vx.png"))
    return written
