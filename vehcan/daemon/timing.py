"""The service loop's time: its period, the per-tick budgets and the tick's work budget that keeps
them (`TickBudget`), the deadline-based rate keeper, and rate-limited logging (`vehcan.daemon.loop`
uses them; its docstring says what the budgets bound).

After openpilot's ``common/realtime.py``: the rate keeper sleeps to the next deadline and reports
how late each tick starts, and a tick more than one period late re-bases the schedule instead of
bursting. The clocks and ``sleep`` are injected, so tests run them on a fake clock.
"""
from __future__ import annotations

import logging
import math
import time

log = logging.getLogger("vehcan")


def settle_heap() -> None:
    """Collect once and move every object made so far (modules, DBC, numba's compiled kernels) out
    of the garbage collector's reach, before the loop goes real time. After a first compile the
    heap holds ~200 000 objects and one full collection of them takes 0.2-0.5 s: a stall of the
    loop, and of every thread beside it (the demo's plant), at an unforeseeable moment. Frozen,
    a collection sees only what the loop itself allocates."""
    import gc

    gc.collect()
    gc.freeze()

PERIOD_S = 0.01
# Per tick, at most: s of work that receiving plans for, receiving and stepping together (checked
# every 16 frames, so it may release ~3 samples more; stepping may go on to the end of the period;
# publishing the tick's ~10 frames comes after, ~0.1 ms); frames received (~80 samples' worth of
# sensor frames at 6 a sample; a normal tick has 6-20, and the buffer keeps the rest); s spent
# receiving (a frame costs 5-20 us to receive and check); samples stepped (~0.1-0.3 ms each).
# Receiving stops early enough to step what it released, so a stall's backlog waits in the receive
# buffer and is stepped in full, ~8 ms a tick; samples are skipped (the older ones, counted) only
# when more come out than the tick can step: a burst of sensor frames alone (a log dumped onto the
# bus) beyond MAX_SAMPLES_PER_TICK, or steps slower than their running mean.
TICK_BUDGET_S = 0.008
MAX_FRAMES_PER_TICK = 500
RX_BUDGET_S = 0.005
MAX_SAMPLES_PER_TICK = 40
STEP_COST_S = 0.0003            # s a sample costs to step, until measured (a running mean after)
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


class TickBudget:
    """One tick's work budget on the budget clock (the loop thread's CPU time: what the tick does,
    not what other processes take while it runs). `begin` at the start of each tick. Receiving
    asks `receive_over` every 16 frames, with the samples it has released so far (still to step):
    it stops at ``rx_s`` of its own or when stepping them would take the tick past ``plan_s``.
    Stepping takes the `samples_that_fit` before ``limit_s`` (the period), asks `over` before each
    further sample and reports each one's cost to `stepped` (a running mean of ~16 samples)."""

    def __init__(self, clock=time.thread_time, *, plan_s: float = TICK_BUDGET_S,
                 limit_s: float = PERIOD_S, rx_s: float = RX_BUDGET_S,
                 step_cost_s: float = STEP_COST_S) -> None:
        self.clock = clock
        self.plan_s = plan_s
        self.limit_s = limit_s
        self.rx_s = rx_s
        self.step_cost_s = step_cost_s
        self.start = clock()

    def begin(self) -> None:
        self.start = self.clock()

    def used(self) -> float:
        """s of this tick's budget used so far."""
        return self.clock() - self.start

    def receive_over(self, samples: int) -> bool:
        used = self.used()
        return used > self.rx_s or used + samples * self.step_cost_s > self.plan_s

    def samples_that_fit(self) -> int:
        """How many samples the rest of the tick steps at the running mean cost (at least one)."""
        if self.step_cost_s <= 0.0:
            return MAX_SAMPLES_PER_TICK
        return max(1, int((self.limit_s - self.used()) / self.step_cost_s))

    def over(self) -> bool:
        return self.used() > self.limit_s

    def stepped(self, cost_s: float) -> None:
        self.step_cost_s += (max(cost_s, 0.0) - self.step_cost_s) / 16.0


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
