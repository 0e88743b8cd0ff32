"""The figures of `vehcan plot`, one per topic, as a chassis engineer puts them in a report:

- overview: V_x against the wheel speeds, the mass, mu-hat, the inputs' health;
- forces: Fx, Fy, Fz of each wheel (rows: the force, columns: FL FR RL RR), kN, 1-sigma band;
- speed: V_x (band), its wheel-speed baseline, the four wheel speeds and a ground speed where
  the file has one; the slip ratios below;
- mass: the mass with its band and its 1-sigma in % of itself (convergence: < 1 %), mu-hat;
- inputs: each input's validity and each estimate's validity over time.
Invalid spans are shaded grey ("invalid" in the legend). Matplotlib's Agg backend, no display."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .data import Table
from .draw import WHEEL_COLORS, band, finish, flag_raster, label, shade_invalid

WHEELS = ("FL", "FR", "RL", "RR")
#: %: a mass 1-sigma below this share of the mass is converged (`MassConfig`'s threshold)
CONVERGED_PERCENT = 1.0


def draw(table: Table, paths: list[Path], *, title: str) -> list[Path]:
    """Write the overview and the topic figures to ``paths`` (`vehcan.plot.pages` order);
    the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams["svg.fonttype"] = "none"       # an SVG's text stays text, editable in a report

    from ..cli_common import atomic_path

    written = []
    for path, make in zip(paths, (overview, forces, speed, mass_and_mu, inputs)):
        fig = make(plt, table)
        fig.suptitle(f"{title}: {fig._vehcan_topic}", fontsize=11)
        fig.supxlabel("t [s]", fontsize=9)
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=path.suffix.lstrip(".").lower(), dpi=120)
        plt.close(fig)
        written.append(path)
    return written


def _figure(plt, topic: str, rows: int, cols: int, height: float, **kw):
    fig, axes = plt.subplots(rows, cols, figsize=(12, height), sharex=True, squeeze=False,
                             layout="constrained", **kw)
    fig._vehcan_topic = topic
    return fig, axes


def overview(plt, table: Table):
    fig, ax = _figure(plt, "overview", 4, 1, 11)
    _speed_panel(ax[0, 0], table)
    _mass_panel(ax[1, 0], table)
    _mu_panel(ax[2, 0], table)
    _input_panel(ax[3, 0], table)
    return fig


def forces(plt, table: Table):
    fig, ax = _figure(plt, "tyre forces per wheel (1-sigma band)", 3, 4, 9)
    for i, q in enumerate(("Fx", "Fy", "Fz")):
        for j, w in enumerate(WHEELS):
            a = ax[i, j]
            name = f"{q}_{w}"
            if table.has(name, f"{name}_valid"):
                shade_invalid(a, table.t, table[f"{name}_valid"])
                std = table[f"{name}_std"] if table.has(f"{name}_std") else None
                band(a, table.t, table[name], std, table[f"{name}_valid"],
                     color=WHEEL_COLORS[w], label=name, scale=1e-3)
            label(a, name, "kN")
            if i == 0:
                a.set_title(w, fontsize=9)
            finish(a, legend=(j == 0))
    return fig


def speed(plt, table: Table):
    fig, ax = _figure(plt, "longitudinal velocity and slip", 2, 1, 8)
    _speed_panel(ax[0, 0], table)
    a = ax[1, 0]
    for w in WHEELS:
        name = f"slip_{w}"
        if table.has(name, f"{name}_valid"):
            band(a, table.t, table[name], table[f"{name}_std"] if table.has(f"{name}_std")
                 else None, table[f"{name}_valid"], color=WHEEL_COLORS[w], label=name)
    label(a, "slip ratio", "1")
    finish(a)
    return fig


def mass_and_mu(plt, table: Table):
    fig, ax = _figure(plt, "mass, its convergence, road friction", 3, 1, 9)
    _mass_panel(ax[0, 0], table)
    a = ax[1, 0]
    if table.has("mass", "mass_std"):
        share = 100.0 * table["mass_std"] / np.where(table["mass"] > 0, table["mass"], np.nan)
        a.plot(table.t, share, color="tab:purple", lw=1.2, label="mass 1-sigma / mass")
        a.axhline(CONVERGED_PERCENT, color="k", ls="--", lw=0.8,
                  label=f"converged below {CONVERGED_PERCENT:g} %")
        a.set_yscale("log")
    label(a, "mass 1-sigma", "%")
    finish(a)
    _mu_panel(ax[2, 0], table)
    return fig


def inputs(plt, table: Table):
    names = [n for n in ([f"torque_{w}_valid" for w in WHEELS] + [f"omega_{w}_valid" for w in WHEELS]
                         + ["steer_valid", "accel_valid", "gyro_valid"]) if table.has(n)]
    estimates = [n for n in ([f"{q}_{w}_valid" for q in ("Fx", "Fy", "Fz", "slip") for w in WHEELS]
                             + ["mass_valid", "Vx_valid", "roll_valid", "pitch_valid",
                                "mu_valid"]) if table.has(n)]
    fig, ax = _figure(plt, "input health and estimate validity", 2, 1, 10,
                      height_ratios=[max(1, len(names)), max(1, len(estimates))])
    for a, group, what in ((ax[0, 0], names, "inputs"), (ax[1, 0], estimates, "estimates")):
        if group:
            flag_raster(a, table.t, [(n.removesuffix("_valid"), table[n]) for n in group])
        a.set_ylabel(what)
        finish(a)
    return fig


def _speed_panel(a, table: Table) -> None:
    t = table.t
    if table.has("Vx", "Vx_valid"):
        shade_invalid(a, t, table["Vx_valid"])
    for w in WHEELS:
        if table.has(f"v_wheel_{w}"):
            ok = table[f"omega_{w}_valid"] if table.has(f"omega_{w}_valid") else np.ones(len(t), bool)
            a.plot(t, np.where(ok, table[f"v_wheel_{w}"], np.nan), color=WHEEL_COLORS[w],
                   lw=0.6, alpha=0.8, label=f"wheel {w} (omega r)")
    if table.has("Vx_baseline", "Vx_baseline_valid"):
        a.plot(t, np.where(table["Vx_baseline_valid"], table["Vx_baseline"], np.nan),
               color="0.4", ls=":", lw=1.0, label="Vx baseline (wheel speeds)")
    ground = table.ground_speed()
    if ground:
        a.plot(t, table[ground], color="k", lw=1.0, ls="--", label=f"ground speed ({ground})")
    if table.has("Vx", "Vx_valid"):
        band(a, t, table["Vx"], table["Vx_std"] if table.has("Vx_std") else None,
             table["Vx_valid"], color="navy", label="Vx (estimate)")
    label(a, "speed", table.units.get("Vx", "m/s"))
    finish(a)


def _mass_panel(a, table: Table) -> None:
    if not table.has("mass", "mass_valid"):
        return label(a, "mass", "kg")
    t = table.t
    shade_invalid(a, t, table["mass_valid"])
    band(a, t, table["mass"], table["mass_std"] if table.has("mass_std") else None,
         table["mass_valid"], color="tab:purple", label="mass")
    if table.has("mass_converged") and table["mass_converged"].any():
        first = float(t[np.argmax(table["mass_converged"])])
        a.axvline(first, color="tab:purple", ls="--", lw=0.8, label=f"converged at {first:.1f} s")
    label(a, "mass", table.units.get("mass", "kg"))
    finish(a)


def _mu_panel(a, table: Table) -> None:
    if table.has("mu", "mu_valid"):
        shade_invalid(a, table.t, table["mu_valid"])
        band(a, table.t, table["mu"], table["mu_std"] if table.has("mu_std") else None,
             table["mu_valid"], color="tab:brown", label="mu-hat")
        if not table["mu_valid"].any():
            a.set_ylim(0.0, 1.2)              # not yet known: the range mu-hat would take
    label(a, "road friction mu", "1")
    finish(a)


def _input_panel(a, table: Table) -> None:
    rows = [(n.removesuffix("_valid"), table[n]) for n in
            ([f"torque_{w}_valid" for w in WHEELS] + [f"omega_{w}_valid" for w in WHEELS]
             + ["steer_valid", "accel_valid", "gyro_valid"]) if table.has(n)]
    if rows:
        flag_raster(a, table.t, rows)
    a.set_ylabel("input health")
    finish(a)
