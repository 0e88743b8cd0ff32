"""The estimator service loop.

Each tick (deadline based, 10 ms): drain every received frame; feed them to ingest (E2E check before
decode), which releases complete sensor samples in order; step the strategy once per sample; publish
the newest estimates and the status frame. A late tick is counted, never made up with a burst. With
inputs silent for more than 10 periods the estimates go out with every validity bit cleared.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

from ..can.bus import SendError, send_frame
from ..can.codec import Codec
from ..can.ingest import INPUTS, Ingest
from ..can.publish import OUTPUTS, Publisher
from ..estimators.strategy import Strategy
from ..estimators.types import Estimates
from .notify import Notifier

log = logging.getLogger("vehcan")

_MODULES = (("LongForce", "fx_valid"), ("RollPitch", "roll_valid"), ("VertForce", "fz_valid"),
            ("LatForce", "fy_valid"), ("Mass", "mass_valid"), ("Slip", "slip_valid"),
            ("Velocity", "vx_valid"))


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
    def __init__(self, interval_s: float = 1.0, clock=time.monotonic) -> None:
        self.interval = interval_s
        self.clock = clock
        self._last: dict[str, float] = {}

    def __call__(self, key: str, msg: str, *args, level=logging.WARNING) -> None:
        now = self.clock()
        if now - self._last.get(key, -math.inf) >= self.interval:
            self._last[key] = now
            log.log(level, msg, *args)


@dataclass
class TickResult:
    samples: int
    frames_in: int
    frames_out: int


class Service:
    """One vehcan instance on a python-can bus. ``tick`` does one period's work (testable without
    sleeping); ``run`` loops it at 100 Hz until ``stop`` is called."""

    def __init__(self, bus, *, strategy: Strategy | None = None, codec: Codec | None = None,
                 clock=time.monotonic, sleep=time.sleep, notifier: Notifier | None = None) -> None:
        self.bus = bus
        self.codec = codec or Codec()
        self.ingest = Ingest(self.codec)
        self.publisher = Publisher(self.codec)
        self.strategy = strategy or Strategy()
        self.clock = clock
        self.rate = RateKeeper(0.01, clock, sleep)
        self.own_ids = {self.codec.by_name[n].frame_id for n in OUTPUTS}
        self.latest = Estimates()
        self.latest_counter = 0
        self.latest_seq = 0
        self._last_sample_clock = -math.inf
        self._last_t = None
        self.send_failures = 0
        self._log = RateLimitedLog(clock=clock)
        self._stop = False
        self.ticks = 0
        self.notifier = notifier or Notifier()
        self._last_watchdog = -math.inf
        self._late_at_last_watchdog = 0

    def healthy(self, now: float) -> bool:
        """On time (no late tick since the last watchdog ping) and every input message alive."""
        on_time = self.rate.late_ticks == self._late_at_last_watchdog
        return on_time and all(self.ingest.inputs_ok(now).values())

    def _watchdog(self, now: float) -> None:
        period = self.notifier.watchdog_s
        if period is None or now - self._last_watchdog < period:
            return
        if self.healthy(now):
            self.notifier.notify("WATCHDOG=1")
        self._last_watchdog = now
        self._late_at_last_watchdog = self.rate.late_ticks

    def stop(self) -> None:
        self._stop = True

    def tick(self) -> TickResult:
        now = self.clock()
        n_in = samples = 0
        while True:
            msg = self.bus.recv(timeout=0.0)
            if msg is None:
                break
            n_in += 1
            if msg.arbitration_id in self.own_ids and not msg.is_error_frame:
                continue                                   # our own transmission echoed back
            for sample in self.ingest.feed(msg.arbitration_id, bytes(msg.data), now,
                                           is_error=msg.is_error_frame):
                dt = 0.01 if self._last_t is None else sample.t - self._last_t
                self._last_t = sample.t
                self.latest = self.strategy.step(sample, dt)
                self.latest_counter = round(sample.t / 0.01) & 0x0F
                self.latest_seq = round(sample.t / 0.01)
                self._last_sample_clock = now
                samples += 1
        estimates = self.latest
        if now - self._last_sample_clock > 10 * 0.01:
            estimates = Estimates()                         # silence: publish nothing as valid
            self._log("silence", "no complete sensor sample for more than 100 ms")
        frames = self.publisher.frames(estimates, self._status(now, estimates))
        sent = 0
        for frame_id, data in frames:
            if self._send(frame_id, data):
                sent += 1
        self.ticks += 1
        return TickResult(samples=samples, frames_in=n_in, frames_out=sent)

    def _status(self, now: float, e: Estimates) -> dict[str, float]:
        status = {"SampleCounter": float(self.latest_counter),
                  "SampleSeq": float(self.latest_seq & 0xFF),
                  "LateTicks": float(self.rate.late_ticks % 256),
                  "MaxLagMs": float(min(255, round(self.rate.max_lag_s * 1000))),
                  "DroppedFrames": float((self.ingest.stats.rejected + self.ingest.stats.repeated) % 256)}
        for name, ok in self.ingest.inputs_ok(now).items():
            status[f"In_{name}_Ok"] = 1.0 if ok else 0.0
        for module, attr in _MODULES:
            flag = getattr(e, attr)
            status[f"Mod_{module}_Ok"] = 1.0 if (bool(flag) if isinstance(flag, bool) else bool(flag.all())) else 0.0
        self.rate.max_lag_s = 0.0
        return status

    def _send(self, frame_id: int, data: bytes) -> bool:
        try:
            send_frame(self.bus, frame_id, data)
            return True
        except SendError as exc:
            self.send_failures += 1
            self._log("send", "send failed (%s); frames dropped, retrying next tick", exc)
            return False

    def run(self, max_ticks: int | None = None) -> None:
        log.info("vehcan running: %d input messages expected", len(INPUTS))
        self.notifier.notify("READY=1")
        try:
            while not self._stop and (max_ticks is None or self.ticks < max_ticks):
                self.rate.wait()
                self.tick()
                self._watchdog(self.clock())
        finally:
            self.notifier.notify("STOPPING=1")
            self.notifier.close()
        log.info("vehcan stopped after %d ticks (%d late)", self.ticks, self.rate.late_ticks)
