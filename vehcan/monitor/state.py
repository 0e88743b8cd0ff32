"""What vehcan publishes, as a listener on the bus sees it: every Est* and VehcanStatus frame of
the DBC checked (DLC, CRC, alive counter: dbc/E2E.md) and decoded into the latest values of each
message, with the frame rates of the last second. `MonitorState.summary` is the plain line's
content (`vehcan.monitor.plain`), the TUI reads the rest (`vehcan.monitor.tui`).

Time is passed in (s, any clock: a log's timestamps, or the monitor's monotonic clock on a live
bus); nothing here reads a clock or touches a bus.
"""
from __future__ import annotations

import math
from collections import deque

from ..can.codec import Codec
from ..can.publish import OUTPUTS
from .plain import INPUTS, MODULES, Summary

#: s: vehcan is silent when its status frame (every 10 ms) has not come for this long
SILENT_AFTER_S = 0.1
#: s: the window of the frame rates
RATE_WINDOW_S = 1.0


class _Rate:
    """Events in the last `RATE_WINDOW_S`, per second."""

    def __init__(self) -> None:
        self._times: deque[float] = deque()

    def add(self, t_s: float) -> None:
        self._times.append(t_s)

    def per_s(self, now_s: float) -> float:
        times = self._times
        while times and times[0] <= now_s - RATE_WINDOW_S:
            times.popleft()
        return len(times) / RATE_WINDOW_S


class _Wrapping:
    """A counter a frame carries mod 256 (LateTicks, DroppedFrames), unwrapped: its increase
    since the first frame seen (the monitor cannot know what came before it)."""

    def __init__(self) -> None:
        self.last: int | None = None
        self.total = 0

    def update(self, value: float) -> None:
        v = int(value) & 0xFF
        if self.last is not None:
            self.total += (v - self.last) & 0xFF
        self.last = v


class MonitorState:
    """Feed it every frame (`feed`); read `values`, `valid`, `rate` and `summary`."""

    def __init__(self, codec: Codec | None = None, *, start_s: float | None = None) -> None:
        self.codec = codec or Codec()
        self.start_s = start_s                       # None: the first frame's time
        self._outputs = {self.codec.by_name[n].key: n for n in OUTPUTS}
        self._inputs = {self.codec.by_name[n].key for n in INPUTS if n in self.codec.by_name}
        self.values: dict[str, dict[str, float]] = {}     # message -> its latest decoded values
        self.seen_s: dict[str, float] = {}                 # message -> time of its latest frame
        self.frames = 0
        self.crc_failures = 0                    # vehcan's frames dropped: bad DLC or CRC
        self.counter_jumps = 0                   # vehcan's frames whose counter did not step by 1
        self.error_frames = 0
        self._counter: dict[str, int] = {}
        self._rates = {name: _Rate() for name in (*OUTPUTS, "inputs", "other", "all")}
        self._late = _Wrapping()
        self._dropped = _Wrapping()
        self._max_lag_ms = 0.0
        self.now_s: float | None = None

    # -- input -------------------------------------------------------------------------------
    def feed(self, t_s: float, key: int, data: bytes, is_error: bool = False) -> None:
        """One frame received at ``t_s`` (s); ``key``: its `vehcan.can.codec.frame_key`."""
        if self.start_s is None:
            self.start_s = t_s
        self.now_s = t_s if self.now_s is None else max(self.now_s, t_s)
        self.frames += 1
        self._rates["all"].add(t_s)
        if is_error:
            self.error_frames += 1
            self._rates["other"].add(t_s)
            return
        name = self._outputs.get(key)
        if name is None:
            self._rates["inputs" if key in self._inputs else "other"].add(t_s)
            return
        spec, reason = self.codec.check(key, data)
        if reason:
            self.crc_failures += 1
            return
        counter = self.codec.counter(data)
        last = self._counter.get(name)
        if last is not None and (counter - last) & 0x0F != 1:
            self.counter_jumps += 1
        self._counter[name] = counter
        values = self.codec.decode(spec, data)
        self.values[name] = values
        self.seen_s[name] = t_s
        self._rates[name].add(t_s)
        if name == "VehcanStatus":
            self._late.update(values["LateTicks"])
            self._dropped.update(values["DroppedFrames"])
            self._max_lag_ms = max(self._max_lag_ms, values["MaxLagMs"])

    def advance(self, now_s: float) -> None:
        """The time is now ``now_s`` (s), with or without a frame."""
        if self.start_s is None:
            self.start_s = now_s
        self.now_s = now_s if self.now_s is None else max(self.now_s, now_s)

    # -- output ------------------------------------------------------------------------------
    def value(self, message: str, signal: str) -> float:
        """The latest value of a signal, NaN if its message has not come."""
        return self.values.get(message, {}).get(signal, math.nan)

    def valid(self, message: str, signal: str) -> float:
        """The latest value of a signal whose ``<signal>_Valid`` bit is set, else NaN."""
        values = self.values.get(message, {})
        return values.get(signal, math.nan) if values.get(f"{signal}_Valid") == 1 else math.nan

    def rate(self, name: str) -> float:
        """Frames/s over the last second: an output message's name, 'inputs' (vehcan's sensor
        frames), 'other' (any other frame, error frames included) or 'all'."""
        return self._rates[name].per_s(self.now_s if self.now_s is not None else 0.0)

    def silent_s(self) -> float | None:
        """s since vehcan's last status frame if that is more than `SILENT_AFTER_S` (inf: none
        ever came); None while it publishes."""
        seen = self.seen_s.get("VehcanStatus")
        now = self.now_s
        if seen is None:
            return math.inf
        return now - seen if now is not None and now - seen > SILENT_AFTER_S else None

    @property
    def late_ticks(self) -> int:
        """vehcan's late ticks since the first status frame seen."""
        return self._late.total

    @property
    def dropped(self) -> int:
        """Input frames vehcan dropped (its DroppedFrames) since the first status frame seen."""
        return self._dropped.total

    def bad(self, prefix: str, names) -> tuple[str, ...]:
        """The names whose VehcanStatus ``<prefix>_<name>_Ok`` bit is clear."""
        status = self.values.get("VehcanStatus", {})
        return tuple(n for n in names if status.get(f"{prefix}_{n}_Ok", 1) != 1)

    def summary(self, *, t_s: float | None = None, reset_lag: bool = True) -> Summary:
        """The plain line's content now; ``t_s``: the time it says (default: now, s since the
        start). ``reset_lag``: the worst lag starts anew (one line a second: each says the
        worst since the previous)."""
        now = self.now_s
        lag, self._max_lag_ms = self._max_lag_ms, (0.0 if reset_lag else self._max_lag_ms)
        if t_s is None and now is not None and self.start_s is not None:
            t_s = now - self.start_s
        return Summary(
            t_s=t_s,
            silent_s=self.silent_s(),
            modules_bad=self.bad("Mod", MODULES), inputs_lost=self.bad("In", INPUTS),
            vx=self.valid("EstMassVelocity", "Vx"),
            mass=self.valid("EstMassVelocity", "Mass"), mass_std=self.value("EstBody", "MassStd"),
            mass_converged=self.value("EstMassVelocity", "Mass_Converged") == 1,
            mu=self.valid("EstFriction", "Mu"),
            late_ticks=self.late_ticks, max_lag_ms=lag, dropped=self.dropped,
            e2e_errors=self.crc_failures + self.counter_jumps,
            rx_per_s=self.rate("all"), pub_hz=self.rate("VehcanStatus"))
