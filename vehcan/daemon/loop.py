"""The estimator service loop.

Each tick (deadline based, 10 ms): drain the received frames; feed them to ingest (E2E check before
decode), which releases complete sensor samples in order; step the strategy once per sample; publish
the newest estimates and the status frame. A late tick is counted, never made up with a burst. With
inputs silent for more than TIMEOUT_PERIODS (9) periods the estimates go out with every validity bit
cleared.

The tick's work is bounded in time (`timing.TickBudget`, on the thread's CPU time), so the status
frame keeps its 10 ms rhythm whatever arrives: receiving stops when stepping what it released would
take the tick past ``TICK_BUDGET_S`` (the rest waits in the receive buffer), stepping ends with the
period; of more samples than fit, the newest are stepped, the older skipped and counted (the
strategy steps over the gap as over a silent bus). A bus that refuses frames (ENOBUFS, bus-off)
drops the tick's remaining frames and pauses sending for 1, 2, 4 ... 64 ticks. A receive error of
any kind is counted, logged (rate-limited) and never ends the loop; after ``REOPEN_AFTER_S``
without a frame the bus is reopened (if the service was given a way to), with backoff. The learned
mass is saved (see `state`) once the drive has taught it (`MassEstimator.learnt`), every
``SAVE_INTERVAL_S`` while it changes, and at shutdown; it is restored at start.

The systemd watchdog (`watchdog`) means "the loop is alive and its ticks are bounded", not "it
keeps its rate" nor "its inputs are alive": checked after every tick and inside a long one.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

from ..can.bus import SendError, send_frame
from ..can.codec import EFF_FLAG, Codec
from ..can.health import TIMEOUT_PERIODS
from ..can.ingest import INPUTS, Ingest
from ..can.publish import OUTPUTS, Publisher
from ..degradation import mask
from ..errors import VehcanError
from ..estimators.strategy import Strategy
from ..estimators.types import Estimates
from .notify import Notifier
from .state import MassState, StateStore
# the period, the per-tick budgets and the rate keeping (re-exported, as before the split)
from .timing import (MAX_BACKOFF_TICKS, MAX_FRAMES_PER_TICK, MAX_REOPEN_BACKOFF_S,
                     MAX_RX_ERRORS_PER_TICK, MAX_SAMPLES_PER_TICK, PERIOD_S, REOPEN_AFTER_S,
                     SAVE_INTERVAL_S, RateKeeper, RateLimitedLog, TickBudget, settle_heap)
from .watchdog import Watchdog

log = logging.getLogger("vehcan")

#: `Strategy.implausible` group -> the input message that carries it
_GROUP_MESSAGE = {"omega_front": "WheelSpeedsFront", "omega_rear": "WheelSpeedsRear",
                  "accel": "ImuAccel", "gyro": "ImuRates", "steer": "Steering"}

_MODULES = (("LongForce", "fx_valid"), ("RollPitch", "roll_valid"), ("VertForce", "fz_valid"),
            ("LatForce", "fy_valid"), ("Mass", "mass_valid"), ("Slip", "slip_valid"),
            ("Velocity", "vx_valid"))


@dataclass
class TickResult:
    samples: int
    frames_in: int
    frames_out: int


class Service:
    """One vehcan instance on a python-can bus. ``tick`` does one period's work (testable without
    sleeping); ``run`` loops it at 100 Hz until ``stop`` is called."""

    def __init__(self, bus, *, strategy: Strategy | None = None, codec: Codec | None = None,
                 clock=time.monotonic, sleep=time.sleep, notifier: Notifier | None = None,
                 state_store: StateStore | None = None, wall_clock=time.time,
                 reopen=None, budget_clock=time.thread_time, ingest=None) -> None:
        """``reopen``: a callable returning a fresh bus, used when receiving keeps failing (None:
        keep retrying the same bus). ``budget_clock``: the clock of the tick's work budget and of
        the watchdog's bound on it, the loop thread's CPU time: the tick's own work, not the time
        other processes had the CPU (tests pass a fake one). ``ingest``: what turns frames into
        samples (default: `Ingest` on ``codec``, vehcan's own bus; `MappedIngest`: a car's DBC)."""
        self.bus = bus
        self._reopen = reopen
        self.budget = TickBudget(budget_clock)
        self.codec = codec or Codec()
        self.ingest = ingest if ingest is not None else Ingest(self.codec)
        self.publisher = Publisher(self.codec)
        self.strategy = strategy or Strategy()
        self.clock = clock
        self.rate = RateKeeper(0.01, clock, sleep)
        self.own_ids = {self.codec.by_name[n].key for n in OUTPUTS}     # `frame_key`s
        self.latest = Estimates()
        self.latest_counter = 0
        self.latest_seq = 0
        self._last_sample_clock = clock()   # a silence counts from the start (a plant starting later)
        self._last_t = None
        self.send_failures = 0
        self.internal_errors = 0
        self.rx_errors = 0              # receive calls that raised (bad datagram, interface down)
        self.rx_budget_hits = 0         # ticks that stopped receiving at their frame or time budget
        self.samples_skipped = 0        # released samples not stepped (beyond the tick's budget)
        self.reopens = 0                # successful bus reopenings
        self._rx_failing_since: float | None = None
        self._next_reopen = -math.inf
        self._reopen_backoff_s = REOPEN_AFTER_S
        self._log = RateLimitedLog(clock=clock)
        self._stop = False
        self.ticks = 0
        self.notifier = notifier or Notifier()
        self.watchdog = Watchdog(self.notifier, self.status_text, clock=clock,
                                 budget_clock=budget_clock)
        self._backoff_ticks = 0            # ticks still to wait before sending again
        self._backoff_next = 1
        self.store = state_store
        self.wall_clock = wall_clock
        self._saved: dict | None = None
        self._last_save = clock()
        if state_store is not None:
            self._restore()

    # -- learned state -----------------------------------------------------------------------------
    def _restore(self) -> None:
        saved = self.store.load()
        if saved is None:
            return
        mc = self.strategy.mass.config
        why = saved.plausible(self.strategy.vehicle.mass_nominal, mc.max_extra, mc.max_less)
        if why:
            log.warning("ignoring saved state %s (%s): starting from the nominal mass", self.store.path, why)
            return
        age = self.wall_clock() - saved.saved_unix_s
        new_journey = not 0.0 <= age <= mc.restart_standstill_s
        try:
            self.strategy.restore_learned(saved.estimator, new_journey=new_journey,
                                          mass_kg=saved.mass_kg, std_kg=saved.std_kg)
        except VehcanError as exc:
            # (restore checks everything before it changes anything: the estimator is untouched)
            log.warning("ignoring saved state %s (%s): starting from the nominal mass", self.store.path, exc)
            return
        self._saved = learned = self.strategy.learned_state()
        log.info("restored mass %.0f kg saved %.0f s ago: re-estimating from it with a 1-sigma of "
                 "%.0f kg%s", learned["mass"], age, learned["std"],
                 " (a new journey)" if new_journey else "")

    def save_state(self) -> bool:
        """Persist the learned mass now (no-op without a state store)."""
        if self.store is None:
            return False
        learned = self.strategy.learned_state()
        state = MassState(mass_kg=float(learned["mass"]), std_kg=float(learned["std"]),
                          estimator=learned["estimator"],
                          mass_nominal_kg=float(self.strategy.vehicle.mass_nominal),
                          saved_unix_s=float(self.wall_clock()))
        self._last_save = self.clock()
        if self.store.save(state):
            self._saved = learned
            return True
        return False

    def _maybe_save(self, now: float) -> None:
        if self.store is None:
            return
        mass = self.strategy.mass
        m, std, learnt = mass.mass, mass.std, mass.learnt()[1]
        last = self._saved
        if last is None:
            changed = learnt or std < mass.config.prior_std
        else:
            changed = (learnt != last["learnt"] or abs(m - last["mass"]) > 0.5
                       or abs(std - last["std"]) > 0.1 * last["std"])
        if not changed:
            return
        learnt_now = learnt and not (last or {}).get("learnt", False)
        if learnt_now or now - self._last_save >= SAVE_INTERVAL_S:
            self.save_state()

    def status_text(self, now: float) -> str:
        """One line for systemd's STATUS=: input health, the loop's counters and the samples whose
        forces contradicted the body (`vehcan.estimators.supervisor`)."""
        inputs = self.ingest.inputs_ok(now)
        lost = [name for name, ok in inputs.items() if not ok]
        head = ("inputs ok" if not lost else
                f"inputs {len(inputs) - len(lost)}/{len(inputs)} ok, lost: {', '.join(lost)}")
        return (f"{head}; samples {self.strategy.steps}, skipped {self.samples_skipped}; late ticks "
                f"{self.rate.late_ticks}; rx errors {self.rx_errors}; send failures "
                f"{self.send_failures}; force disagreements {self.strategy.supervisor.disagreements}")

    def stop(self) -> None:
        self._stop = True

    def tick(self) -> TickResult:
        self.budget.begin()
        self.watchdog.tick_started()
        try:
            return self._tick(self.clock())
        finally:
            self.watchdog.tick_done()

    def _tick(self, now: float) -> TickResult:
        n_in, released = self._receive(now)
        samples = self._step(released, now)
        estimates = self.latest
        inputs_ok = self.ingest.inputs_ok(now)
        if now - self._last_sample_clock > TIMEOUT_PERIODS * PERIOD_S:
            estimates = Estimates()                         # silence: publish nothing as valid
            self._log("silence", "no complete sensor sample for %d periods", TIMEOUT_PERIODS)
        elif not any(inputs_ok.values()):
            # every input lost (a car's bus gone quiet: its inputs go stale within a few of
            # their cycles, before the sample timeout): nothing is measured, nothing is valid
            estimates = Estimates()
        elif not all(inputs_ok.values()):
            # An input in trouble is known before the sample that lacks it is released: what
            # depends on it goes out flagged from this tick on (the degradation table).
            estimates = mask(estimates, [name for name, ok in inputs_ok.items() if not ok])
        if self.strategy.implausible:
            # the status says an input is not usable also when its frames are fine but the
            # newest sample's readings failed the plausibility checks
            bad = {_GROUP_MESSAGE[g] for g in self.strategy.implausible}
            inputs_ok = {name: ok and name not in bad for name, ok in inputs_ok.items()}
        frames = self.publisher.frames(estimates, self._status(now, estimates, inputs_ok))
        sent = 0
        if self._backoff_ticks > 0:
            self._backoff_ticks -= 1
        else:
            for frame_id, data in frames:
                if not self._send(frame_id, data):
                    # the bus refuses: drop this tick's rest, wait 1, 2, 4 ... ticks, then retry
                    self._backoff_ticks = self._backoff_next
                    self._backoff_next = min(2 * self._backoff_next, MAX_BACKOFF_TICKS)
                    break
                sent += 1
            else:
                self._backoff_next = 1
        self._maybe_save(now)
        self.ticks += 1
        return TickResult(samples=samples, frames_in=n_in, frames_out=sent)

    def _receive(self, now: float) -> tuple[int, list]:
        """Drain this tick's share of the receive buffer into ingest: (frames taken, samples
        released, oldest first). Bounded by `MAX_FRAMES_PER_TICK`, the tick's budget (receiving's
        own and the time to step what it released) and `MAX_RX_ERRORS_PER_TICK` errors in a row;
        never raises."""
        released: list = []
        n_in = errors_in_row = 0
        while n_in < MAX_FRAMES_PER_TICK:
            if n_in & 15 == 15:
                self.watchdog.poll()
                if self.budget.receive_over(len(released)):
                    self.rx_budget_hits += 1
                    break
            try:
                msg = self.bus.recv(timeout=0.0)
            except Exception as exc:        # any backend, any error: count, log, go on
                self.rx_errors += 1
                errors_in_row += 1
                self._log("recv", "receive failed (%s: %s); the frame is lost, receiving goes on",
                          type(exc).__name__, exc)
                if self._rx_failing_since is None:
                    self._rx_failing_since = now
                if errors_in_row >= MAX_RX_ERRORS_PER_TICK:
                    break
                continue
            if msg is None:
                break
            errors_in_row = 0
            self._rx_failing_since = None
            n_in += 1
            try:
                key = msg.arbitration_id | EFF_FLAG if msg.is_extended_id else msg.arbitration_id
                if key in self.own_ids and not msg.is_error_frame:
                    continue                               # our own transmission echoed back
                released += self.ingest.feed(key, bytes(msg.data), now,
                                             is_error=msg.is_error_frame, stamp_s=msg.timestamp)
            except Exception:      # a bug must not stop the service: count, log, skip the frame
                self.internal_errors += 1
                self._log("internal", "internal error on a received frame (skipped)",
                          level=logging.ERROR)
                log.debug("internal error", exc_info=True)
        if n_in >= MAX_FRAMES_PER_TICK:
            self.rx_budget_hits += 1
        try:
            released += self.ingest.due(now)              # a tick-made sample (a car's bus)
        except Exception:          # a bug must not stop the service: count, log, go on
            self.internal_errors += 1
            self._log("internal", "internal error making the tick's sample (skipped)",
                      level=logging.ERROR)
        if (self._rx_failing_since is not None and now - self._rx_failing_since >= REOPEN_AFTER_S
                and now >= self._next_reopen):
            self._reopen_bus(now)
        return n_in, released

    def _step(self, released: list, now: float) -> int:
        """Step the strategy on the newest released samples that fit the tick's budget, at most
        `MAX_SAMPLES_PER_TICK`; the older ones are skipped and counted. Out of time before the
        newest (steps slower than their running mean), it skips on to the newest. Returns how
        many were stepped."""
        queue = released[-min(MAX_SAMPLES_PER_TICK, self.budget.samples_that_fit()):]
        stepped = tried = 0
        clock = self.budget.clock
        for i, sample in enumerate(queue):
            if 0 < i < len(queue) - 1 and self.budget.over():
                continue
            tried += 1
            start = clock()
            try:
                dt = PERIOD_S if self._last_t is None else sample.t - self._last_t
                self._last_t = sample.t
                self.latest = self.strategy.step(sample, dt)
                if math.isfinite(sample.newest_frame_s):
                    # a car's bus has no sample numbers: its newest frame's receive time, ms
                    ms = int(sample.newest_frame_s * 1000.0)
                    self.latest_counter, self.latest_seq = (ms >> 8) & 0x0F, ms & 0xFF
                else:
                    self.latest_counter = round(sample.t / PERIOD_S) & 0x0F
                    self.latest_seq = round(sample.t / PERIOD_S)
                self._last_sample_clock = now
                stepped += 1
            except Exception:
                self.internal_errors += 1
                self._log("internal-step", "internal error in the strategy (sample skipped)",
                          level=logging.ERROR)
                log.debug("internal error", exc_info=True)
            self.budget.stepped(clock() - start)
            self.watchdog.poll()
        if tried < len(released):
            self.samples_skipped += len(released) - tried
            self._log("skip", "%d samples released in one tick, more than its budget steps: the "
                      "newest stepped, %d older ones skipped", len(released), len(released) - tried)
        return stepped

    def _reopen_bus(self, now: float) -> None:
        """Receiving has failed for `REOPEN_AFTER_S` without a frame: open the bus anew (the
        interface went away and came back, a socket died), with backoff 1, 2, 4 ... 30 s."""
        if self._reopen is None:
            return
        self._next_reopen = now + self._reopen_backoff_s
        self._reopen_backoff_s = min(2 * self._reopen_backoff_s, MAX_REOPEN_BACKOFF_S)
        try:
            bus = self._reopen()
        except Exception as exc:           # noqa: BLE001 - logged; retried after the backoff
            self._log("reopen", "cannot reopen the bus (%s); next try in %.0f s", exc,
                      self._next_reopen - now)
            return
        old, self.bus = self.bus, bus
        try:
            old.shutdown()
        except Exception:                  # noqa: BLE001 - the old bus is broken anyway
            pass
        log.warning("bus reopened after %.1f s of failing receives", now - self._rx_failing_since)
        self.reopens += 1
        self._rx_failing_since = None
        self._reopen_backoff_s = REOPEN_AFTER_S

    def _status(self, now: float, e: Estimates, inputs_ok: dict[str, bool] | None = None) -> dict[str, float]:
        status = {"SampleKnown": 1.0 if self._last_t is not None else 0.0,
                  "SampleCounter": float(self.latest_counter),
                  "SampleSeq": float(self.latest_seq & 0xFF),
                  "LateTicks": float(self.rate.late_ticks % 256),
                  "MaxLagMs": float(min(255, round(self.rate.max_lag_s * 1000))),
                  "DroppedFrames": float((self.ingest.stats.rejected + self.ingest.stats.repeated) % 256),
                  "RxJunk": 1.0 if self.ingest.junk_recent(now) else 0.0}
        for name, ok in (inputs_ok if inputs_ok is not None else self.ingest.inputs_ok(now)).items():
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
        except Exception as exc:           # SendError, or anything a backend raises: same handling
            self.send_failures += 1
            why = exc if isinstance(exc, SendError) else f"{type(exc).__name__}: {exc}"
            self._log("send", "send failed (%s); frames dropped, retrying after a backoff", why)
            return False

    def run(self, max_ticks: int | None = None) -> None:
        settle_heap()
        log.info("vehcan running: %d input messages expected", len(INPUTS))
        self.notifier.notify("READY=1")
        self.watchdog.restart()
        try:
            while not self._stop and (max_ticks is None or self.ticks < max_ticks):
                self.rate.wait()
                try:
                    self.tick()
                except Exception:          # noqa: BLE001 - the loop never ends on a bug
                    self.internal_errors += 1
                    self.ticks += 1
                    self._log("internal-tick", "internal error in the loop (tick skipped)",
                              level=logging.ERROR)
                    log.debug("internal error", exc_info=True)
                self.watchdog.poll()
        finally:
            self.notifier.notify("STOPPING=1")
            self.save_state()
            self.notifier.close()
        log.info("vehcan stopped after %d ticks (%d late, %d send failures, %d receive errors, "
                 "%d samples skipped, %d internal errors, %d bus reopenings)", self.ticks,
                 self.rate.late_ticks, self.send_failures, self.rx_errors, self.samples_skipped,
                 self.internal_errors, self.reopens)
