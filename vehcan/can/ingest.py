"""From received frames to SensorSamples: E2E check first, then decode, then assembly by counter.

All sensor ECUs sample on the same 100 Hz tick and stamp that sample's frames with the same alive
counter value, so a sample is complete when all six input messages with one counter value are in.
The sample time is reconstructed from the counters (+1 = one 10 ms period), not from arrival
times, so a stalled receiver still gives the estimator the true dt. A sample that stays
incomplete (a frame lost or rejected) is released once a frame two periods newer arrives, with the
missing signal groups flagged invalid.

Across a gap the counter alone is ambiguous (it wraps every 16 periods), and the bus timestamps
say how long the gap was only if the frames were sent when they were sampled. After a sender
that stalled (a busy process, a gateway's buffer), the missed samples come late in one burst: the
first of them is stamped a whole gap after its predecessor although it is the very next sample.
So the frames that open a gap longer than the counter's step are held until the next sample's
first frame arrives: within half a period of them (a burst), they are the counter's step on;
a period later (the bus was silent and is live again), the gap is what the timestamps say.

A frame is checked in this order, each step before any work on its content: error frame, unknown
ID, DLC and CRC, alive counter, then (after decode) physical plausibility — a value outside its
DBC range or a 'not available' code (`Codec.decode_checked`). A message whose health is not
``usable`` (see `MessageHealth`) contributes nothing to a sample: its group is flagged invalid.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..estimators.types import SensorSample
from .codec import Codec, CodecError
from .e2e import frame_crc
from .health import MessageHealth
from .signal_map import GROUPS, native_order
from ..data import NATIVE_INPUTS

decode_checked = Codec.decode_checked

INPUTS = GROUPS      # the six input messages of vehcan's own bus, one per input group
PERIOD_S = 0.01
BURST_S = 0.5 * PERIOD_S     # the next sample within this of a gap's first frame: a late burst


#: the signal order each input message must have in the DBC (the sample is built by position):
#: vehcan's own bus as a signal map, dbc/vehcan_inputs.toml
_ORDER = native_order(NATIVE_INPUTS)
_N_INPUTS = len(INPUTS)
_NAN2, _NAN3, _NAN4 = [math.nan] * 2, [math.nan] * 3, [math.nan] * 4
_TRUE4, _FALSE4 = np.ones(4, bool), np.zeros(4, bool)
_VALID_WHEELS = {(f, r): np.array([f, f, r, r]) for f in (False, True) for r in (False, True)}
for _a in (_TRUE4, _FALSE4, *_VALID_WHEELS.values()):
    _a.flags.writeable = False       # shared by every sample: nobody may write into them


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
        self._ids = {self.codec.by_name[name].key: name for name in INPUTS}
        for name, order in _ORDER.items():
            if self.codec.by_name[name].signals != order:
                raise CodecError(f"{name}: the DBC's signals are {self.codec.by_name[name].signals}; "
                                 f"vehcan's ingest expects {order}")
        self._inputs = {self.codec.by_name[n].key: (n, self.codec.by_name[n], self.health[n])
                        for n in INPUTS}
        self._pending: dict[int, dict[str, list[float]]] = {}
        self._last_counter: int | None = None
        self._last_stamp = 0.0
        self._index = -1
        self.stats = IngestStats()
        self.last_junk_s = -math.inf   # when the last unknown-ID or error frame arrived
        self._released = -1            # index of the newest sample released
        # the frames that opened an ambiguous gap, held until the next sample says what it was:
        # (frame key, payload, receive time, bus stamp) in arrival order
        self._held: list[tuple[int, bytes, float, float]] = []
        self._held_counter = 0
        self._forced_step: int | None = None   # the resolved gap, for the first held frame
        self.late_bursts = 0                   # gaps resolved as a sender's late burst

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
        delta = self._delta(counter, stamp_s)
        if self._forced_step is not None and delta > 0:
            delta, self._forced_step = self._forced_step, None
        if delta <= 0:
            return self._index + delta      # this sample or an older one
        self._last_counter = counter
        self._last_stamp = stamp_s
        self._index += delta
        return self._index

    def _delta(self, counter: int, stamp_s: float) -> int:
        """Periods from the newest sample to a frame's: the counter's step plus the whole wraps
        the time elapsed since the newest sample began says were lost."""
        step = (counter - self._last_counter) & 0x0F
        elapsed = (stamp_s - self._last_stamp) / PERIOD_S
        if not math.isfinite(elapsed) or elapsed < -8.0:
            elapsed = 0.0      # no usable timestamps, or the clock stepped back: the counter rules
        return step + 16 * round((elapsed - step) / 16.0)

    def _opens_gap(self, counter: int, stamp_s: float) -> bool:
        """A frame of a new sample whose timestamp says whole counter wraps were lost."""
        if self._last_counter is None:
            return False
        delta = self._delta(counter, stamp_s)
        return delta > 0 and delta != (counter - self._last_counter) & 0x0F

    def _resolve(self, stamp_s: float) -> list[SensorSample]:
        """The held frames, numbered now that a frame of the next sample came at ``stamp_s``."""
        held, self._held = self._held, []
        first = held[0]
        burst = stamp_s - first[3] < BURST_S
        if burst:
            self.late_bursts += 1
            self._forced_step = (self._held_counter - self._last_counter) & 0x0F
        out: list[SensorSample] = []
        for frame_id, data, t_s, stamp in held:
            out += self._accept(frame_id, data, t_s, stamp, on_time=burst)
        self._forced_step = None
        return out

    def feed(self, frame_id: int, data: bytes, t_s: float, *, is_error: bool = False,
             stamp_s: float | None = None) -> list[SensorSample]:
        """One received frame; returns the samples completed by it (oldest first). ``frame_id``:
        its `frame_key` (the identifier, with `EFF_FLAG` set for a 29-bit one: an extended frame
        never matches a standard message of the DBC, and counts as junk). ``t_s``: the
        receiver's monotonic time (health timeouts); ``stamp_s``: the frame's bus timestamp (any
        clock; driver or kernel receive time, which a stalled receiver does not distort), used
        only to number samples across gaps. Defaults to ``t_s``."""
        stats = self.stats
        stats.frames += 1
        if is_error:
            stats.error_frames += 1
            self.last_junk_s = t_s
            return []
        entry = self._inputs.get(frame_id)
        if entry is None:
            stats.unknown_ids += 1
            if frame_id not in self.codec.by_id:      # another ECU's known frame is not junk
                self.last_junk_s = t_s
            return []
        name, spec, health = entry
        if len(data) != spec.length or data[0] != frame_crc(data, spec.data_id):
            health.reject("dlc" if len(data) != spec.length else "crc")
            stats.rejected += 1
            return []
        counter = data[1] & 0x0F
        stamp = t_s if stamp_s is None else stamp_s
        if self._held:
            newer = 0 < (counter - self._held_counter) & 0x0F < 8
            if not newer:
                self._held.append((frame_id, data, t_s, stamp))
                return []
            return self._resolve(stamp) + self._accept(frame_id, data, t_s, stamp)
        if self._opens_gap(counter, stamp):
            self._held, self._held_counter = [(frame_id, data, t_s, stamp)], counter
            return []
        return self._accept(frame_id, data, t_s, stamp)

    def _accept(self, frame_id: int, data: bytes, t_s: float, stamp: float, *,
                on_time: bool = False) -> list[SensorSample]:
        """A frame that passed its DLC and CRC checks, into its sample. ``on_time``: the frame is
        its counter's step on from the newest sample, whatever the timestamps say (a late burst)."""
        stats = self.stats
        name, spec, health = self._inputs[frame_id]
        counter = data[1] & 0x0F
        if not health.accept(counter, t_s, stamp, on_time=on_time):
            stats.repeated += 1
            return []
        values = decode_checked(spec, data)
        if values is None:
            health.reject("range")
            stats.rejected += 1
            stats.implausible += 1
            return []
        index = self._index_of(counter, stamp)
        if index <= self._released:
            stats.late += 1                # its sample has gone out already (flagged incomplete)
            return []
        pending = self._pending.get(index)
        if pending is None:
            pending = self._pending[index] = {}
        pending[name] = values
        if len(pending) < _N_INPUTS and min(self._pending) > self._index - 2:
            return []                      # nothing to release yet (the common case)
        out = []
        for idx in sorted(self._pending):
            p = self._pending[idx]
            if len(p) == _N_INPUTS or idx <= self._index - 2:
                if len(p) < _N_INPUTS:
                    stats.incomplete_samples += 1
                    for missing in INPUTS:
                        if missing not in p:
                            self.health[missing].miss()
                for got in [n for n in p if not self.health[n].usable]:
                    del p[got]                    # recovering: not trusted yet
                out.append(self._sample(idx, p))
                self._released = idx
                del self._pending[idx]
            else:
                break
        return out

    def due(self, now_s: float) -> list[SensorSample]:
        """Samples the tick itself completes: none here (they are complete when their frames
        are; `vehcan.can.mapped_ingest` makes its samples on the tick)."""
        return []

    @property
    def input_ids(self) -> tuple[int, ...]:
        """The `frame_key` of every input message."""
        return tuple(self._ids)

    def inputs_ok(self, now_s: float) -> dict[str, bool]:
        return {name: h.ok(now_s) for name, h in self.health.items()}

    def junk_recent(self, now_s: float) -> bool:
        """Unknown-ID or error frames arrived within the last 10 periods."""
        return now_s - self.last_junk_s <= 10 * PERIOD_S

    @staticmethod
    def _sample(index: int, v: dict[str, list[float]]) -> SensorSample:
        """The SensorSample of one sample index from its messages' values (each in the order of
        its DBC signals: FL FR / RL RR, FL..RR, X Y Z, angle: checked in __init__)."""
        front, rear = v.get("WheelSpeedsFront"), v.get("WheelSpeedsRear")
        tq, acc, rates, steer = v.get("MotorTorques"), v.get("ImuAccel"), v.get("ImuRates"), v.get("Steering")
        return SensorSample(
            t=index * PERIOD_S,
            torque=np.array(tq if tq else _NAN4),
            omega=np.array((front if front else _NAN2) + (rear if rear else _NAN2)),
            steer_wheel_angle=steer[0] if steer else math.nan,
            accel=np.array(acc if acc else _NAN3), gyro=np.array(rates if rates else _NAN3),
            torque_valid=_TRUE4 if tq else _FALSE4,
            omega_valid=_VALID_WHEELS[front is not None, rear is not None],
            steer_valid=steer is not None, accel_valid=acc is not None, gyro_valid=rates is not None)
