"""From received frames to SensorSamples: E2E check first, then decode, then assembly by counter.

All sensor ECUs sample on the same 100 Hz tick and stamp that sample's frames with the same alive
counter value, so a sample is complete when all six input messages with one counter value are in.
The sample time is reconstructed from the counters (+1 = one 10 ms period), not from arrival
times, so a stalled receiver still gives the estimator the true dt. A sample that stays
incomplete (a frame lost or rejected) is released once a frame two periods newer arrives, with the
missing signal groups flagged invalid.

A frame is checked in this order, each step before any work on its content: error frame, unknown
ID, DLC and CRC, alive counter, then (after decode) physical plausibility — a value outside its
DBC range or a 'not available' code (`Codec.implausible`). A message whose health is not
``usable`` (see `MessageHealth`) contributes nothing to a sample: its group is flagged invalid.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..estimators.types import SensorSample
from .codec import Codec
from .health import MessageHealth

INPUTS = ("WheelSpeedsFront", "WheelSpeedsRear", "MotorTorques", "ImuAccel", "ImuRates", "Steering")
PERIOD_S = 0.01


@dataclass
class _Pending:
    counter: int
    index: int
    values: dict[str, dict[str, float]] = field(default_factory=dict)


@dataclass
class IngestStats:
    frames: int = 0
    unknown_ids: int = 0
    rejected: int = 0          # DLC, CRC or implausible value
    implausible: int = 0
    repeated: int = 0
    incomplete_samples: int = 0
    late: int = 0              # frames that arrived after their sample was released
    error_frames: int = 0


class Ingest:
    def __init__(self, codec: Codec | None = None) -> None:
        self.codec = codec or Codec()
        self.health = {name: MessageHealth(period_s=self.codec.by_name[name].cycle_s) for name in INPUTS}
        self._ids = {self.codec.by_name[name].frame_id: name for name in INPUTS}
        self._pending: dict[int, _Pending] = {}
        self._last_counter: int | None = None
        self._last_stamp = 0.0
        self._index = -1
        self.stats = IngestStats()
        self.last_junk_s = -math.inf   # when the last unknown-ID or error frame arrived
        self._released = -1            # index of the newest sample released

    def _index_of(self, counter: int, stamp_s: float) -> int:
        """Sample index for a counter value. The counter gives the step mod 16; the frame's bus
        timestamp says which of ..., step - 16, step, step + 16, ... it is: the one nearest to the
        time elapsed since the newest sample began, in periods. So a gap of any length (a silent
        bus) keeps the numbering, and an older sample's frame arriving late (elapsed ~ 0, step
        ~ 15) is placed before the newest. With no usable timestamps (elapsed 0) this is the
        nearest index congruent to the counter."""
        if self._last_counter is None:
            self._last_counter = counter
            self._last_stamp = stamp_s
            self._index = 0
            return 0
        step = (counter - self._last_counter) & 0x0F
        elapsed = (stamp_s - self._last_stamp) / PERIOD_S
        if not math.isfinite(elapsed):
            elapsed = 0.0
        delta = step + 16 * round((elapsed - step) / 16.0)
        if delta <= 0:
            return self._index + delta      # this sample or an older one
        self._last_counter = counter
        self._last_stamp = stamp_s
        self._index += delta
        return self._index

    def feed(self, frame_id: int, data: bytes, t_s: float, *, is_error: bool = False,
             stamp_s: float | None = None) -> list[SensorSample]:
        """One received frame; returns the samples completed by it (oldest first). ``t_s``: the
        receiver's monotonic time (health timeouts); ``stamp_s``: the frame's bus timestamp (any
        clock; driver or kernel receive time, which a stalled receiver does not distort), used
        only to number samples across gaps. Defaults to ``t_s``."""
        self.stats.frames += 1
        if is_error:
            self.stats.error_frames += 1
            self.last_junk_s = t_s
            return []
        name = self._ids.get(frame_id)
        if name is None:
            self.stats.unknown_ids += 1
            if frame_id not in self.codec.by_id:      # another ECU's known frame is not junk
                self.last_junk_s = t_s
            return []
        spec, reason = self.codec.check(frame_id, bytes(data))
        health = self.health[name]
        if reason:
            health.reject(reason)
            self.stats.rejected += 1
            return []
        counter = self.codec.counter(data)
        stamp = t_s if stamp_s is None else stamp_s
        if not health.accept(counter, t_s, stamp):
            self.stats.repeated += 1
            return []
        values = self.codec.decode(spec, data)
        if self.codec.implausible(spec, data, values):
            health.reject("range")
            self.stats.rejected += 1
            self.stats.implausible += 1
            return []
        index = self._index_of(counter, stamp)
        if index <= self._released:
            self.stats.late += 1           # its sample has gone out already (flagged incomplete)
            return []
        pending = self._pending.get(index)
        if pending is None:
            pending = self._pending[index] = _Pending(counter=counter, index=index)
        pending.values[name] = values
        out = []
        for idx in sorted(self._pending):
            p = self._pending[idx]
            if len(p.values) == len(INPUTS) or idx <= self._index - 2:
                if len(p.values) < len(INPUTS):
                    self.stats.incomplete_samples += 1
                    for missing in INPUTS:
                        if missing not in p.values:
                            self.health[missing].miss()
                for got in [n for n in p.values if not self.health[n].usable]:
                    del p.values[got]             # recovering: not trusted yet
                out.append(self._sample(p))
                self._released = idx
                del self._pending[idx]
            else:
                break
        return out

    @property
    def input_ids(self) -> tuple[int, ...]:
        return tuple(self._ids)

    def inputs_ok(self, now_s: float) -> dict[str, bool]:
        return {name: h.ok(now_s) for name, h in self.health.items()}

    def junk_recent(self, now_s: float) -> bool:
        """Unknown-ID or error frames arrived within the last 10 periods."""
        return now_s - self.last_junk_s <= 10 * PERIOD_S

    @staticmethod
    def _sample(p: _Pending) -> SensorSample:
        v = p.values
        nan4 = np.full(4, math.nan)
        front, rear = v.get("WheelSpeedsFront"), v.get("WheelSpeedsRear")
        omega = nan4.copy()
        omega_valid = np.zeros(4, bool)
        if front:
            omega[:2] = front["WheelSpeed_FL"], front["WheelSpeed_FR"]
            omega_valid[:2] = True
        if rear:
            omega[2:] = rear["WheelSpeed_RL"], rear["WheelSpeed_RR"]
            omega_valid[2:] = True
        tq = v.get("MotorTorques")
        torque = np.array([tq[f"MotorTorque_{w}"] for w in ("FL", "FR", "RL", "RR")]) if tq else nan4
        acc = v.get("ImuAccel")
        accel = np.array([acc["AccelX"], acc["AccelY"], acc["AccelZ"]]) if acc else np.full(3, math.nan)
        rates = v.get("ImuRates")
        gyro = np.array([rates["RateX"], rates["RateY"], rates["RateZ"]]) if rates else np.full(3, math.nan)
        steer = v.get("Steering")
        return SensorSample(
            t=p.index * PERIOD_S, torque=torque, omega=omega,
            steer_wheel_angle=steer["SteeringWheelAngle"] if steer else math.nan,
            accel=accel, gyro=gyro, torque_valid=np.full(4, tq is not None), omega_valid=omega_valid,
            steer_valid=steer is not None, accel_valid=acc is not None, gyro_valid=rates is not None)
