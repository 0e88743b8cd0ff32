"""What the demo shows while it runs (`LiveView`) and what it plots afterwards (`bus_trace`: the
estimates as they came over the bus, not an offline re-run)."""
from __future__ import annotations

import logging
import math

import numpy as np

from .recorder import Recorder
from .validate import Trace

WIDTH = 79          # fits an 80-column terminal without wrapping


class LiveView:
    """One status line. On a terminal it is redrawn in place twice a second (carriage return and
    erase-line, never wider than ``WIDTH``); into a pipe or a file it is a plain line every 2 s,
    without control characters. A log record (a warning of the service, on standard error)
    first ends the line in place, so the two never run into each other."""

    def __init__(self, stream) -> None:
        self.stream = stream
        try:
            self.tty = bool(stream.isatty())
        except (AttributeError, ValueError):
            self.tty = False
        self.interval_s = 0.5 if self.tty else 2.0
        self._open = False                  # a line is on the screen without its newline
        self._handler = _BreakLine(self)
        logging.getLogger().addHandler(self._handler)

    def show(self, rec: Recorder) -> None:
        line = status_line(rec)
        if line is None:
            return
        if self.tty:
            self.stream.write("\r\x1b[2K" + line)
            self._open = True
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def end_line(self) -> None:
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._open = False

    def close(self) -> None:
        self.end_line()
        logging.getLogger().removeHandler(self._handler)


class _BreakLine(logging.Handler):
    """Writes every record of WARNING and above on standard error, after ending the live line
    (as the root logger would without a handler of its own: Python's last-resort handler)."""

    def __init__(self, view: LiveView) -> None:
        super().__init__(logging.WARNING)
        self.view = view
        self.setFormatter(logging.Formatter("%(name)s: %(levelname)s %(message)s"))

    def emit(self, record: logging.LogRecord) -> None:
        import sys

        self.view.end_line()
        sys.stderr.write(self.format(record) + "\n")
        sys.stderr.flush()


def status_line(rec: Recorder) -> str | None:
    """The newest scored estimate beside its truth, at most ``WIDTH`` characters."""
    if not rec.rows:
        return None
    r = rec.rows[-1]
    truth = rec.truth.get(r.index, {})
    if "Fx_FL" not in truth:
        return None
    v = r.values

    def est(name: str, fmt: str) -> str:
        ok = v.get(f"{name}_Valid", 1)
        return format(v[name], fmt) if ok else "inval".rjust(len(format(0.0, fmt)))

    line = (f"t{r.index * 0.01:6.2f}s Vx {est('Vx', '5.2f')}/{truth['TrueVx']:5.2f} m/s "
            f"m {v['Mass']:4.0f}/{truth['TrueMass']:4.0f} kg "
            f"FyFL {est('Fy_FL', '5.0f')}/{truth['Fy_FL']:5.0f} N "
            f"age {min(r.age_s * 1000, 999.9):5.1f}ms")
    return line[:WIDTH]


def bus_trace(result, rec: Recorder) -> Trace:
    """The estimates vehcan published over the bus, one row per plant sample they used (NaN
    where none was scored or where the estimate was published invalid), as a `Trace`."""
    n = result.n
    arr4 = {k: np.full((n, 4), math.nan) for k in ("fx", "fy", "fz", "slip")}
    arr1 = {k: np.full(n, math.nan) for k in ("mass", "vx", "vx_baseline", "roll", "pitch")}
    wheels = ("FL", "FR", "RL", "RR")
    for row in rec.rows:
        k, v = row.index, row.values
        if not 0 <= k < n:
            continue
        for key, label in (("fx", "Fx"), ("fy", "Fy"), ("fz", "Fz")):
            for i, w in enumerate(wheels):
                name = f"{label}_{w}"
                if v.get(f"{name}_Valid"):
                    arr4[key][k, i] = v[name]
        for key, name in (("vx", "Vx"), ("vx_baseline", "VxBaseline"), ("mass", "Mass")):
            if v.get(f"{name}_Valid", 1):
                arr1[key][k] = v[name]
    return Trace(t=result.columns["t"], **arr4, **arr1)
