"""The one-line summary of what vehcan publishes, for pipes and the journal: `vehcan monitor
--plain` prints one a second, `vehcan run` logs one every 10 s (`vehcan.daemon.status_line`).

A line is at most `WIDTH` (80) columns of printable ASCII: no control characters, no escape
codes, no characters a C locale cannot print. Its fields, in order (docs/monitor.md):

    t 12s est 7/7 Vx 16.42 m 1612+-12 conv mu ? in 6/6 late 0 rx 1000/s pub 100Hz

When a line would be wider, the fields that say least about what is wrong are shortened or
left out first (`_SHORTEN`). Nothing here imports rich or a bus: the daemon uses it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

WIDTH = 80

#: vehcan's modules (VehcanStatus Mod_<name>_Ok) and their short names in a line
MODULES = {"LongForce": "Fx", "LatForce": "Fy", "VertForce": "Fz", "RollPitch": "rp",
           "Slip": "sl", "Mass": "m", "Velocity": "Vx"}
#: vehcan's input messages (VehcanStatus In_<name>_Ok) and their short names in a line
INPUTS = {"WheelSpeedsFront": "wsF", "WheelSpeedsRear": "wsR", "MotorTorques": "trq",
          "ImuAccel": "acc", "ImuRates": "gyr", "Steering": "str"}


@dataclass(frozen=True, kw_only=True)
class Summary:
    """What one line says. Units: s, m/s, kg, frames/s, Hz; NaN or None: not known."""

    t_s: float | None = None              # s since the view began (None: no time field)
    silent_s: float | None = None         # s since vehcan's last status frame, when it is silent
    modules_bad: tuple[str, ...] = ()     # `MODULES` keys whose outputs are invalid
    modules_total: int = len(MODULES)
    vx: float = math.nan                  # m/s, NaN when invalid
    mass: float = math.nan                # kg, NaN when invalid
    mass_std: float = math.nan            # kg
    mass_converged: bool = False
    mu: float = math.nan                  # 1, NaN when not known
    inputs_lost: tuple[str, ...] = ()     # `INPUTS` keys that are not usable
    inputs_total: int = len(INPUTS)
    late_ticks: int = 0                   # the loop's late ticks (so far)
    max_lag_ms: float | None = None       # the worst tick lag since the last line
    dropped: int = 0                      # input frames vehcan dropped (CRC, DLC, repeats)
    e2e_errors: int = 0                   # frames of vehcan's that failed CRC or counter
    rx_per_s: float | None = None         # frames/s received
    pub_hz: float | None = None           # vehcan's status frames (ticks) per second


def _num(x: float, fmt: str) -> str:
    return "--" if not math.isfinite(x) else format(x, fmt)


def _count(label: str, bad: tuple[str, ...], total: int, short: dict[str, str]) -> list[str]:
    """'in 4/6 -acc-gyr': how many are fine, and which are not (named unless none is fine)."""
    head = f"{label} {total - len(bad)}/{total}"
    if not bad or len(bad) >= total:
        return [head, head]
    return [head + " -" + "-".join(short.get(n, n[:3]) for n in bad), head]


def _int(n: float) -> str:
    return str(int(n)) if math.isfinite(n) and abs(n) < 1e9 else "?"


def _fields(s: Summary) -> dict[str, list[str]]:
    """Each field's [text, shorter text ('' drops it)], in the line's order."""
    out: dict[str, list[str]] = {}
    if s.t_s is not None:
        # whole seconds as such (a line a second), a line between them (a log's end) to 0.1 s
        t = _int(s.t_s) if math.isfinite(s.t_s) and s.t_s == int(s.t_s) else f"{s.t_s:.1f}"
        out["t"] = [f"t {t}s", ""]
    if s.silent_s is not None:
        out["silent"] = ["vehcan silent" if not math.isfinite(s.silent_s)
                         else f"vehcan silent {s.silent_s:.1f}s", "vehcan silent"]
    else:
        out["est"] = _count("est", s.modules_bad, s.modules_total, MODULES)
        out["vx"] = [f"Vx {_num(s.vx, '.2f')}", ""]
        if math.isfinite(s.mass):
            std = f"+-{_num(s.mass_std, '.0f')}" if math.isfinite(s.mass_std) else ""
            head = f"m {s.mass:.0f}"
            out["mass"] = [f"{head}{std} {'conv' if s.mass_converged else 'lrn'}", head]
        else:
            out["mass"] = ["m --", "m --"]
        out["mu"] = [f"mu {s.mu:.2f}" if math.isfinite(s.mu) else "mu ?", ""]
        out["in"] = _count("in", s.inputs_lost, s.inputs_total, INPUTS)
        out["late"] = [f"late {_int(s.late_ticks)}", ""]
        if s.max_lag_ms is not None and s.max_lag_ms > 0:
            out["lag"] = [f"lag {_int(s.max_lag_ms)}ms", ""]
        if s.dropped:
            out["drop"] = [f"drop {_int(s.dropped)}", ""]
    if s.e2e_errors:
        out["e2e"] = [f"e2e {_int(s.e2e_errors)}", ""]
    if s.rx_per_s is not None:
        out["rx"] = [f"rx {_num(s.rx_per_s, '.0f')}/s", ""]
    if s.pub_hz is not None:
        out["pub"] = [f"pub {_num(s.pub_hz, '.0f')}Hz", ""]
    return out


#: what goes first when a line is too wide: the field's shorter text (or none) in this order;
#: what is wrong (the lost inputs, the invalid modules, the silence) is kept longest
_SHORTEN = ("lag", "rx", "pub", "mu", "mass", "t", "drop", "e2e", "est", "late", "in", "vx",
            "silent")


def format_line(s: Summary) -> str:
    """The summary as one line of at most `WIDTH` printable ASCII characters."""
    fields = _fields(s)

    def joined() -> str:
        return " ".join(text for text, _ in fields.values() if text)

    for key in _SHORTEN:
        if len(joined()) <= WIDTH:
            break
        if key in fields:
            fields[key][0] = fields[key][1]
    return printable(joined())[:WIDTH]


def printable(text: str) -> str:
    """``text`` with anything but printable ASCII replaced by '?' (a line for any terminal)."""
    return "".join(c if " " <= c <= "~" else "?" for c in text)
