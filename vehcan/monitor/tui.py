"""The terminal view of `vehcan monitor` (rich): what vehcan publishes, decoded, in 80x24.

Per wheel F_x, F_y, F_z and slip with their 1-sigma ('--': the validity bit is clear, '?': the
1-sigma at its signal's top, i.e. unknown or beyond); the vehicle's V_x, mass (and whether it
converged), mu and body angles; vehcan's input and module health, its loop timing; the frame
rates of the last second. Built from a `MonitorState`; nothing here reads the bus.
"""
from __future__ import annotations

import math

from rich import box
from rich.console import Group
from rich.table import Table
from rich.text import Text

from ..can.publish import OUTPUTS
from .plain import INPUTS, MODULES
from .state import MonitorState

WHEELS = ("FL", "FR", "RL", "RR")
#: (label, message, signal, 1-sigma message, 1-sigma signal, format) per wheel column
_WHEEL_COLUMNS = (("Fx N", "EstFx", "Fx", "EstForceStd", "Fx_{w}_Std", ".0f"),
                  ("Fy N", "EstFy", "Fy", "EstForceStd", "Fy_{w}_Std", ".0f"),
                  ("Fz N", "EstFz", "Fz", "EstLoadSpeedStd", "Fz_{w}_Std", ".0f"),
                  ("slip", "EstSlip", "Slip", "EstSlipStd", "Slip_{w}_Std", ".4f"))


def _sigma(state: MonitorState, message: str, signal: str, fmt: str) -> str:
    value = state.value(message, signal)
    if not math.isfinite(value):
        return ""
    top = state.codec.by_name[message].ranges[signal][1]
    return "±?" if top is not None and value >= top else f"±{value:{fmt}}"


def _estimate(state: MonitorState, message: str, signal: str, fmt: str,
              std: tuple[str, str] | None = None) -> Text:
    """'value +-sigma', or a dim '--' when its validity bit is clear (or nothing came yet)."""
    value = state.valid(message, signal)
    if not math.isfinite(value):
        return Text("--", style="dim red")
    text = f"{value:{fmt}}"
    if std is not None:
        text += " " + _sigma(state, std[0], std[1], fmt)
    return Text(text)


def _flag(ok: bool, name: str) -> Text:
    return Text(f"{name} ", style="green") if ok else Text(f"{name}! ", style="bold red")


def wheels(state: MonitorState) -> Table:
    table = Table(box=box.SIMPLE_HEAD, pad_edge=False, padding=(0, 1), expand=False)
    table.add_column("wheel")
    for label, *_ in _WHEEL_COLUMNS:
        table.add_column(label, justify="right", min_width=13)
    for w in WHEELS:
        cells = [_estimate(state, msg, f"{sig}_{w}", fmt, (std_msg, std_sig.format(w=w)))
                 for _, msg, sig, std_msg, std_sig, fmt in _WHEEL_COLUMNS]
        table.add_row(w, *cells)
    return table


def vehicle(state: MonitorState) -> Table:
    grid = Table.grid(padding=(0, 2))
    for _ in range(4):
        grid.add_column()
    conv = state.value("EstMassVelocity", "Mass_Converged") == 1
    mass = _estimate(state, "EstMassVelocity", "Mass", ".0f")
    if math.isfinite(state.valid("EstMassVelocity", "Mass")):
        std = state.value("EstBody", "MassStd")
        mass.append((f" ±{std:.0f}" if math.isfinite(std) else " ±?") + " kg "
                    + ("converged" if conv else "learning"), style="green" if conv else "yellow")
    grid.add_row("V_x m/s", _estimate(state, "EstMassVelocity", "Vx", ".2f",
                                      ("EstLoadSpeedStd", "Vx_Std")),
                 "baseline", _estimate(state, "EstMassVelocity", "VxBaseline", ".2f"))
    grid.add_row("mass", mass, "mu", _mu(state, "Mu", "MuStd"))
    grid.add_row("mu front", _mu(state, "MuFront", "MuFrontStd"),
                 "mu rear", _mu(state, "MuRear", "MuRearStd"))
    grid.add_row("roll rad", _estimate(state, "EstBody", "Roll", ".4f",
                                       ("EstLoadSpeedStd", "Roll_Std")),
                 "pitch rad", _estimate(state, "EstBody", "Pitch", ".4f",
                                        ("EstLoadSpeedStd", "Pitch_Std")))
    return grid


def _mu(state: MonitorState, signal: str, std: str) -> Text:
    if not math.isfinite(state.valid("EstFriction", signal)):
        return Text("not known", style="dim")
    return _estimate(state, "EstFriction", signal, ".2f", ("EstFriction", std))


def health(state: MonitorState) -> Text:
    status = state.values.get("VehcanStatus", {})
    text = Text("inputs  ")
    lost = set(state.bad("In", INPUTS))
    for name, short in INPUTS.items():
        text.append_text(_flag(name not in lost, short))
    text.append("\nmodules ")
    bad = set(state.bad("Mod", MODULES))
    for name, short in MODULES.items():
        text.append_text(_flag(name not in bad, short))
    if status.get("RxJunk") == 1:
        text.append(" junk frames", style="bold red")
    lag = status.get("MaxLagMs", math.nan)
    text.append(f"\nloop    late ticks {state.late_ticks}  lag {_int(lag)} ms  input frames "
                f"dropped {state.dropped}  sample {'known' if status.get('SampleKnown') else '-'}"
                f"\ne2e     crc {state.crc_failures}  counter jumps {state.counter_jumps}  "
                f"error frames {state.error_frames}")
    return text


def _int(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.0f}"


def rates(state: MonitorState) -> Text:
    """vehcan's status frames (its ticks) and the spread of its other outputs, per second; the
    outputs off their 100 Hz by more than 10 % by name."""
    out = {name: state.rate(name) for name in OUTPUTS}
    status = out.pop("VehcanStatus")
    text = Text("frames/s status ")
    text.append(f"{status:.0f}", style=None if 90 <= status <= 110 else "bold yellow")
    text.append(f"  outputs {min(out.values()):.0f}-{max(out.values()):.0f}  inputs {state.rate('inputs'):.0f}  other {state.rate('other'):.0f}  all "
                f"{state.rate('all'):.0f}")
    off = [f"{name} {r:.0f}" for name, r in out.items() if not 90 <= r <= 110]
    if off and status:
        text.append("\n         off rate: " + ", ".join(off)[:60], style="yellow")
    return text


def header(state: MonitorState, source: str) -> Text:
    silent = state.silent_s()
    t = 0.0 if state.now_s is None or state.start_s is None else state.now_s - state.start_s
    text = Text(f"vehcan monitor  {source[:24]}  t {t:7.1f} s  ", style="bold")
    if silent is None:
        text.append("publishing", style="bold green")
    elif math.isinf(silent):
        text.append("no vehcan frames yet", style="bold yellow")
    else:
        text.append(f"silent for {silent:.1f} s", style="bold red")
    return text


def render(state: MonitorState, source: str) -> Group:
    """The whole view: at most 23 lines of at most 80 columns."""
    return Group(header(state, source), wheels(state), vehicle(state), Text(""),
                 health(state), rates(state))


class LiveView:
    """The view on a terminal: rich's ``Live``, redrawn at most `REDRAW_HZ` times a second from
    the monitor's loop (no thread of rich's reads the state while it changes)."""

    REDRAW_HZ = 4.0

    def __init__(self, source: str, console=None) -> None:
        from rich.live import Live

        self.source = source
        self._live = Live(Text("vehcan monitor: waiting for frames"), console=console,
                          auto_refresh=False, transient=False, redirect_stdout=False,
                          redirect_stderr=False)
        self._next = 0.0

    def __enter__(self) -> LiveView:
        self._live.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self._live.__exit__(*exc)

    def line(self, state: MonitorState, t_s: float | None = None) -> None:
        self._live.update(render(state, self.source), refresh=True)

    def tick(self, state: MonitorState, wall_s: float) -> None:
        if wall_s >= self._next:
            self._next = wall_s + 1.0 / self.REDRAW_HZ
            self._live.update(render(state, self.source), refresh=True)
