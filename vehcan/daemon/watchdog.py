"""systemd's watchdog for the service loop: WATCHDOG=1 while the loop is alive and its ticks are
bounded, with the STATUS= line (`vehcan.daemon.loop` says when it checks).

Every ``notifier.watchdog_s`` (half of WatchdogSec) of the loop's clock, WATCHDOG=1 goes out if,
since the previous check, the loop completed a tick or is working inside one, and no tick's own
work went beyond ``TICK_WORK_BOUND_S``. Work is measured on the budget clock, the loop thread's CPU
time, which does not run while other processes have the CPU. The loop checks (`poll`) after every
tick and inside a long one (every 16 frames received, every sample stepped), so a ping never waits
for a tick, or a backlog, to end. STATUS= goes out with each check when its text changed.

Why not "the loop keeps its rate": on a loaded machine ticks stretch however little each does,
and a restart cannot give the CPU back; it would lose the learned state and the receive buffer and
start again on the same machine. A hang is ours, and a restart is its cure: no tick completes (a
call that blocks, a deadlock) or a tick works far beyond its budget (a loop that does not end).
Input health is not the watchdog's business either: a lost sensor is in the status frame and in
STATUS=, and must not make systemd restart the service again and again.
"""
from __future__ import annotations

import time
from collections.abc import Callable

from .notify import Notifier

TICK_WORK_BOUND_S = 0.05    # s of its own work a tick may take (5 periods, ~6 times its budget)


class Watchdog:
    """Pings for one loop: `tick_started` / `tick_done` around each tick, `poll` as often as the
    loop likes (it returns at once while no check is due). ``status_text(now)`` gives the STATUS=
    line; ``clock`` is the loop's clock, ``budget_clock`` the thread's CPU time (tests pass
    fakes)."""

    def __init__(self, notifier: Notifier, status_text: Callable[[float], str], *,
                 clock=time.monotonic, budget_clock=time.thread_time,
                 bound_s: float = TICK_WORK_BOUND_S) -> None:
        self.notifier = notifier
        self.status_text = status_text
        self.clock = clock
        self.budget_clock = budget_clock
        self.bound_s = bound_s
        self.ticks_over_bound = 0           # ticks whose work went beyond bound_s (ever)
        self._tick_start: float | None = None    # work clock at the start of the tick under way
        self._last_text = ""
        self.restart()

    def restart(self, now: float | None = None) -> None:
        """Start a new interval at ``now`` (the loop's clock; default: now)."""
        self._since = self.clock() if now is None else now
        self._ticks = 0                     # ticks completed in this interval
        self._worst_s = 0.0                 # the most work one of them took, s

    def tick_started(self) -> None:
        self._tick_start = self.budget_clock()

    def tick_done(self) -> None:
        if self._tick_start is None:
            return
        work = self.budget_clock() - self._tick_start
        self._tick_start = None
        self._ticks += 1
        self._worst_s = max(self._worst_s, work)
        if work > self.bound_s:
            self.ticks_over_bound += 1

    def alive(self) -> bool:
        """A tick completed in this interval or one is under way, and none has worked (or is
        working) beyond the bound."""
        working = self._tick_start is not None
        current = self.budget_clock() - self._tick_start if working else 0.0
        return (self._ticks > 0 or working) and max(self._worst_s, current) <= self.bound_s

    def poll(self, now: float | None = None) -> None:
        """Once per ``watchdog_s``: WATCHDOG=1 if `alive`, STATUS= if its text changed."""
        interval = self.notifier.watchdog_s
        if interval is None:
            return
        now = self.clock() if now is None else now
        if now - self._since < interval:
            return
        if self.alive():
            self.notifier.notify("WATCHDOG=1")
        text = self.status_text(now)
        if text != self._last_text:
            self.notifier.notify(f"STATUS={text}")
            self._last_text = text
        self.restart(now)
