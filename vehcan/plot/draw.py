"""The drawing pieces the figures share: a value with its 1-sigma band where valid, invalid
spans shaded (labelled "invalid" once per axes), a flag raster, axis labels with units."""
from __future__ import annotations

import numpy as np

INVALID_COLOR = "0.85"          # the shade of the spans where an estimate is not valid
BAND_ALPHA = 0.25
WHEEL_COLORS = {"FL": "tab:blue", "FR": "tab:orange", "RL": "tab:green", "RR": "tab:red"}


def spans(t: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """(start s, end s) of each run of True in ``mask`` over the sample times ``t``, each run
    extended to the next sample (a sample stands for its period)."""
    mask = np.asarray(mask, bool)
    if not mask.any():
        return []
    step = float(np.median(np.diff(t))) if len(t) > 1 else 0.01
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(t[a]), float(t[b]) + step) for a, b in zip(starts, ends)]


def shade_invalid(ax, t: np.ndarray, valid: np.ndarray) -> None:
    """Grey spans where ``valid`` is False, "invalid" in the legend (once per axes)."""
    labelled = getattr(ax, "_vehcan_invalid", False)
    for a, b in spans(t, ~np.asarray(valid, bool)):
        ax.axvspan(a, b, color=INVALID_COLOR, lw=0, zorder=0,
                   label=None if labelled else "invalid")
        labelled = True
    ax._vehcan_invalid = labelled


def band(ax, t, value, std, valid, *, color: str, label: str, scale: float = 1.0) -> None:
    """``value`` (drawn where ``valid``) with its +-1-sigma band (``std``), times ``scale``."""
    valid = np.asarray(valid, bool)
    y = np.where(valid, np.asarray(value, float), np.nan) * scale
    ax.plot(t, y, color=color, lw=1.2, label=label)
    if std is not None:
        s = np.where(valid, np.asarray(std, float), np.nan) * scale
        ax.fill_between(t, y - s, y + s, color=color, alpha=BAND_ALPHA, lw=0,
                        label="1-sigma band" if label and not _has(ax, "1-sigma band") else None)


def _has(ax, label: str) -> bool:
    return label in ax.get_legend_handles_labels()[1]


def label(ax, quantity: str, unit: str) -> None:
    ax.set_ylabel(f"{quantity} [{unit}]" if unit and unit != "1" else f"{quantity} [-]")


def flag_raster(ax, t: np.ndarray, rows: list[tuple[str, np.ndarray]]) -> None:
    """One row per flag: green where set, red where not (top row first)."""
    ax.set_ylim(-0.5, len(rows) - 0.5)
    for i, (name, flags) in enumerate(rows):
        y = len(rows) - 1 - i
        ok, bad = spans(t, flags), spans(t, ~np.asarray(flags, bool))
        ax.broken_barh([(a, b - a) for a, b in ok], (y - 0.4, 0.8), color="tab:green", lw=0,
                       label="valid" if i == 0 else None)
        ax.broken_barh([(a, b - a) for a, b in bad], (y - 0.4, 0.8), color="tab:red", lw=0,
                       label="invalid" if not _has(ax, "invalid") and bad else None)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([name for name, _ in reversed(rows)], fontsize=7)


def finish(ax, *, legend: bool = True) -> None:
    ax.grid(True, lw=0.4, alpha=0.5)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="best", framealpha=0.8)
