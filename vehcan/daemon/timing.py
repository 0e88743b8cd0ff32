"""The service loop's time: its period and per-tick budgets, the deadline-based rate keeper, and
rate-limited logging (`vehcan.daemon.loop` uses them; its docstring says what the budgets bound).

After openpilot's ``common/realtime.py``: the rate keeper sleeps to the next deadline and reports
how late each tick starts, and a tick more than one period late re-bases the schedule instead of
bursting. The clocks and ``sleep`` are injected, so tests run them on a fake clock.
"""
from __future__ import annotations

import logging
import math
import time

log = logging.getLogger("vehcan")

PERIOD_S = 0.01
# Per tick, at most: frames received (~80 samples' worth of sensor frames at 6 a sample; a normal
# tick has 6-20, and the buffer keeps the rest), s spent receiving (checked every 16 frames; a
# frame costs 5-20 us to receive and check), samples stepped (~0.1-0.3 ms each, 4-12 ms in all).
# The backlog of a stall comes in with the bus's other traffic (truth, estimates, other ECUs: 2-3
# times the sensor frames), i.e. at most ~30 samples a tick, and is stepped in full; only a burst of
# sensor frames alone (a log dumped onto the bus) releases more, and its oldest are skipped.
MAX_FRAMES_PER_TICK = 500
RX_BUDGET_S = 0.005
MAX_SAMPLES_PER_TICK = 40
MAX_RX_ERRORS_PER_TICK = 8
REOPEN_AFTER_S = 1.0            # s of failing receives without a frame before the bus is reopened
MAX_REOPEN_BACKOFF_S = 30.0
MAX_BACKOFF_TICKS = 64
SAVE_INTERVAL_S = 10.0          # s between saves while the learned mass moves


class RateKeeper:
    """Deadline-based period keeper (after openpilot's): ``wait`` sleeps to the next deadline; a
    tick that starts more than one period late re-bases the schedule instead of bursting."""

    def __init__(self, period_s: float, clock=time.monotonic, sleep=time.sleep) -> None:
        self.period = period_s
        self.clock = clock
        self.sleep = sleep
        self.next = clock() + period_s
        self.late_ticks = 0
        self.max_lag_s = 0.0

    def wait(self) -> float:
        """Sleep until the next deadline; returns how late this tick starts (s, >= 0)."""
        now = self.clock()
        if now < self.next:
            self.sleep(self.next - now)
            now = self.clock()
        lag = max(0.0, now - self.next)
        if lag > 0.5 * self.period:
            self.late_ticks += 1
        self.max_lag_s = max(self.max_lag_s, lag)
        if lag > self.period:
            self.next = now + self.period          # re-base: no burst of catch-up ticks
        else:
            self.next += self.period
        return lag


class RateLimitedLog:
    """``log(key, msg, *args)`` logs at most once per ``interval_s`` per ``key``: bad data in the
    loop is counted and logged at a limited rate, never raised."""

    def __init__(self, interval_s: float = 1.0, clock=time.monotonic) -> None:
        self.interval = interval_s
        self.clock = clock
        self._last: dict[str, float] = {}

    def __call__(self, key: str, msg: str, *args, level=logging.WARNING) -> None:
        now = self.clock()
        if now - self._last.get(key, -math.inf) >= self.interval:
            self._last[key] = now
            log.log(level, msg, *args)
