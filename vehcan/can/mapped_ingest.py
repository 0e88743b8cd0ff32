"""From a car's own frames to SensorSamples, through a signal map (`vehcan.can.signal_map`).

Unlike vehcan's own bus (`vehcan.can.ingest`: every input message stamped with the same alive
counter, a sample complete when all six are in), a production bus carries its messages at their
own rates and phases: wheel speeds at 50 Hz, the ESC cluster at 100 Hz, the steering angle at
100 Hz in another ECU's time. So the sample is made by the 100 Hz tick, not by the frames:

* Each frame passes its message's checks (DLC; the vehcan CRC and counter where the map says so;
  an identifier repeated with the wrong length is junk), then every mapped signal in it is
  converted to SI and stored with the frame's receive time. A signal at its DBC's 'not available'
  code or outside its range (the DBC's, or the map's ``range``) is stored as missing, and
  counted per signal (`range_rejections`).
* Each tick (`due`), the sample takes every input's newest value: held (a message at the tick's
  rate or faster), or, for a slower one, carried on along the slope of its last two frames for
  up to one of its cycles (first-order extrapolation: a held 50 Hz wheel speed would step every
  other tick, a speed jump the wheel dynamics read as a few m/s^2 of wheel acceleration). The
  slope is taken over the nominal cycle (the ECU sends on its schedule; receive times are
  quantised to our ticks) and only between consecutive frames; interpolation is not used, as it
  would delay every slow input by a cycle against the IMU. An input older than its ``stale_s``,
  never seen, declared absent, or from a message whose health is not ``usable`` (counter or
  CRC trouble) is flagged invalid, and so is its group where the strategy takes the group as
  one (the accelerometer's three axes, the gyro's three rates). The sample time is the tick's:
  the strategy's dt is the true spacing of the samples made. No sample is made while every
  input is stale (a silent bus), nor at a tick that has received no frame since the last one.

The estimators see each value as if sampled at the tick. Per-input sample times are not passed
into the modules.
"""
from __future__ import annotations

import math

import numpy as np

from ..estimators.types import SensorSample
from .codec import not_available_field
from .e2e import frame_crc
from .health import MessageHealth
from .ingest import IngestStats
from .signal_map import GROUPS, MODELLED_WHEN_ABSENT, SignalMap
from .signal_ranges import dbc_range

PERIOD_S = 0.01
_WHEELS = ("FL", "FR", "RL", "RR")


class MappedIngest:
    """`Ingest`'s interface on a car's own DBC: ``feed`` frames (returns no samples), ``due``
    once per tick (returns the tick's sample), ``inputs_ok`` per vehcan input group."""

    def __init__(self, signal_map: SignalMap, database=None) -> None:
        self.map = signal_map
        database = database if database is not None else signal_map.database
        self.db = database
        self.stats = IngestStats()
        self.last_junk_s = -math.inf
        self._frames = {}           # frame_key -> (message, health, protection, data_id, signals)
        slot = {m.name: [] for m in signal_map.messages}
        for i, entry in enumerate(signal_map.inputs):
            slot[entry.message].append((i, entry))
        self._names = {entry.name: i for i, entry in enumerate(signal_map.inputs)}
        self._value = [math.nan] * len(signal_map.inputs)
        self._seen = [-math.inf] * len(signal_map.inputs)
        self._prev = [math.nan] * len(signal_map.inputs)       # the frame before, for the slope
        self._prev_seen = [-math.inf] * len(signal_map.inputs)
        # the frames' own bus timestamps: whether two frames are consecutive (receive times are
        # the daemon's tick, quantised to 10 ms)
        self._stamp = [-math.inf] * len(signal_map.inputs)
        self._prev_stamp = [-math.inf] * len(signal_map.inputs)
        # per input: readings decoded, and those rejected by the range (`range_rejections`)
        self._read = [0] * len(signal_map.inputs)
        self._out_of_range = [0] * len(signal_map.inputs)
        self._stale = [entry.stale_s for entry in signal_map.inputs]
        self._cycle = [entry.cycle_s for entry in signal_map.inputs]
        self._extrapolate = [entry.policy == "extrapolate" for entry in signal_map.inputs]
        self._health_of = {}
        for m in signal_map.messages:
            msg = database.get_message_by_name(m.name)
            signals = []
            for i, entry in slot[m.name]:
                sig = msg.get_signal_by_name(entry.signal)
                lo, hi = entry.range if entry.range is not None else dbc_range(sig)
                signals.append((i, sig, not_available_field(sig), (1 << sig.length) - 1, lo, hi,
                                entry.factor, entry.offset, entry.sign_signal))
            health = MessageHealth(period_s=m.cycle_s,
                                   modulus=m.brand.modulus if m.brand is not None else 16)
            self._frames[m.key] = (msg, health, m.protection, m.data_id, m.length, tuple(signals),
                                   m.brand)
            self._health_of[m.name] = health
        self._input_message = [entry.message for entry in signal_map.inputs]
        # an input the car lacks by design and the strategy models (a_z, roll and pitch rate of
        # a production ESC cluster) does not count against its group; any other absent one does
        modelled = signal_map.absent & MODELLED_WHEN_ABSENT
        self._group_inputs = {g: tuple(self._names.get(n) for n in signal_map.group_inputs(g)
                                       if n not in modelled) for g in GROUPS}
        self._modelled = modelled
        kind = signal_map.drivetrain.kind if signal_map.drivetrain is not None else "in_wheel"
        self._drivetrain = None
        if kind != "in_wheel":        # axle motors and brakes: composed into wheel torques
            from ..estimators.drivetrain import Drivetrain

            self._drivetrain = Drivetrain(signal_map.drivetrain)
        self._ever = False
        self._last_due = -math.inf        # the previous tick: a frame seen after it is fresh
        self._last_stamp = -math.inf      # the bus time of the last sample's newest frame
        self._last_t = -math.inf          # the last sample's time

    @property
    def input_ids(self) -> tuple[int, ...]:
        return tuple(self._frames)

    @property
    def health(self) -> dict[str, MessageHealth]:
        return dict(self._health_of)

    def feed(self, frame_id: int, data: bytes, t_s: float, *, is_error: bool = False,
             stamp_s: float | None = None) -> list[SensorSample]:
        """One received frame (``frame_id`` its `frame_key`, ``t_s`` the receiver's monotonic
        time); stores its inputs. Samples come from ``due``, so this returns none."""
        stats = self.stats
        stats.frames += 1
        if is_error:
            stats.error_frames += 1
            self.last_junk_s = t_s
            return []
        entry = self._frames.get(frame_id)
        if entry is None:
            stats.unknown_ids += 1
            return []
        msg, health, protection, data_id, length, signals, brand = entry
        if len(data) != length:
            health.reject("dlc")
            stats.rejected += 1
            return []
        stamp = t_s if stamp_s is None else stamp_s
        if protection == "vehcan":
            if data[0] != frame_crc(data, data_id):
                health.reject("crc")
                stats.rejected += 1
                return []
            counter = data[1] & 0x0F
        elif brand is not None:
            checksum_ok, counter = brand.verify(data)
            if not checksum_ok:
                health.reject("crc")
                stats.rejected += 1
                return []
            if counter is None:        # a checksum but no counter: every frame is the next one
                counter = ((health.last_counter if health.last_counter is not None else 0) + 1) \
                    % health.modulus
        else:
            # no counter on the wire: every frame counts as the next one (timeouts still apply;
            # no bus timestamp either: a gap in it would read as lost frames of a counter that
            # is not there)
            counter = ((health.last_counter if health.last_counter is not None else 15) + 1) & 0x0F
        if not health.accept(counter, t_s, stamp if protection != "none" else t_s):
            stats.repeated += 1
            return []
        try:
            raw = msg.decode(data, decode_choices=False, scaling=False)
        except Exception:       # noqa: BLE001 - cantools raises several types for a bad payload
            health.reject("range")
            stats.rejected += 1
            return []
        values, seen, prev, prev_seen = self._value, self._seen, self._prev, self._prev_seen
        stamps, prev_stamps = self._stamp, self._prev_stamp
        for i, sig, na_code, mask, lo, hi, factor, offset, sign in signals:
            prev[i], prev_seen[i], prev_stamps[i] = values[i], seen[i], stamps[i]
            stamps[i] = stamp
            code = raw[sig.name]
            if na_code >= 0 and (int(code) & mask) == na_code:
                values[i] = math.nan              # 'not available': missing, not a reading
                continue
            physical = sig.conversion.raw_to_scaled(code, decode_choices=False)
            self._read[i] += 1
            if not (lo <= physical <= hi) or not math.isfinite(physical):
                values[i] = math.nan
                stats.implausible += 1
                self._out_of_range[i] += 1
                continue
            if sign is not None and raw[sign]:
                physical = -physical
            values[i] = factor * physical + offset
            seen[i] = t_s
        self._ever = True
        return []

    def range_rejections(self) -> dict[str, tuple[int, int]]:
        """Per mapped signal ``MESSAGE.SIGNAL``: (readings rejected by its range, readings)."""
        return {f"{e.message}.{e.signal}": (self._out_of_range[i], self._read[i])
                for i, e in enumerate(self.map.inputs)}

    def _fresh(self, i: int | None, now_s: float) -> bool:
        if i is None:
            return False        # declared absent
        return (now_s - self._seen[i] <= self._stale[i] and math.isfinite(self._value[i])
                and self._health_of[self._input_message[i]].usable)

    def inputs_ok(self, now_s: float) -> dict[str, bool]:
        """Per vehcan input group: every input of it mapped, fresh and from a healthy message."""
        fresh = self._fresh
        return {g: all(fresh(i, now_s) for i in idx) for g, idx in self._group_inputs.items()}

    def junk_recent(self, now_s: float) -> bool:
        """Error frames arrived within the last 10 periods (other ECUs' frames are not junk on
        a car's bus: only the mapped messages are read)."""
        return now_s - self.last_junk_s <= 10 * PERIOD_S

    def _pressures(self, read) -> list[tuple[float, bool]]:
        """Each wheel's brake pressure (bar) with its flag, from what the car measures."""
        kind = self.map.drivetrain.brake_pressures
        if kind == "wheel":
            return [read(f"brake_pressure_{w}") for w in _WHEELS]
        if kind == "axle":
            front, rear = read("brake_pressure_front"), read("brake_pressure_rear")
            return [front, front, rear, rear]
        return [read("brake_pressure")] * 4

    def due(self, now_s: float) -> list[SensorSample]:
        """The tick's sample at ``now_s``; none before the first mapped frame, none while every
        input is stale (a silent bus makes no sample, as on vehcan's own bus, so the service's
        silence handling applies: every output invalid after its timeout, and each module
        restarts from fresh data when the frames return), and none when no frame has arrived
        since the last sample (the frames came just after this tick's drain: the next tick's
        sample has them, and the strategy's dt spans both ticks instead of seeing one sample
        twice and then a double step). Two when a message brought two frames since the last
        sample (the older frame's sample first, at its bus time)."""
        if not self._ever:
            return []
        fresh, names, value = self._fresh, self._names, self._value
        if not any(fresh(i, now_s) for i in range(len(value))):
            return []
        seen, last = self._seen, self._last_due
        n = len(value)
        if not any(seen[i] > last for i in range(n)):
            return []                 # no frame since the last sample: nothing to step on
        self._last_due = now_s
        newest = max(self._stamp)
        out = []
        # Two frames of a message since the last sample (they came either side of the previous
        # tick's drain): the older one gets its own sample first, at its bus time, so that the
        # strategy sees every frame of the fastest messages once (one sample per tick would
        # overwrite it and step the wheel dynamics over twice the period).
        doubled = {i for i in range(n) if self._prev_seen[i] > last}
        cut = max((self._prev_stamp[i] for i in doubled), default=-math.inf)
        if (doubled and math.isfinite(self._last_t) and cut > self._last_stamp + 0.002
                and newest - cut < 2.5 * PERIOD_S):
            t_mid = now_s - (newest - cut)
            if t_mid > self._last_t:
                def older(i: int) -> tuple[float, float]:
                    # the input as it was at the cut: its older frame, or the value the last
                    # sample had when its one new frame came after the cut
                    if i in doubled or (seen[i] > last and self._stamp[i] > cut + 0.0005):
                        return self._prev[i], self._prev_seen[i] if i in doubled else -math.inf
                    return value[i], seen[i]
                out.append(self._sample(now_s, t_mid, older, last, newest - cut, cut))
        out.append(self._sample(now_s, now_s, lambda i: (value[i], seen[i]), last, 0.0, newest))
        self._last_stamp, self._last_t = newest, now_s
        return out

    def _sample(self, now_s: float, t: float, pick, last: float, back_s: float,
                stamp: float) -> SensorSample:
        """One sample at time ``t`` (``back_s`` before the tick in bus time), each input's value
        and receive time from ``pick(i)``; fresh (``imu_fresh``) where received after ``last``."""
        fresh, names = self._fresh, self._names

        def read(name: str) -> tuple[float, bool]:
            i = names.get(name)
            if not fresh(i, now_s):
                return math.nan, False
            v, seen_i = pick(i)
            if not math.isfinite(v):
                return math.nan, False
            if self._extrapolate[i] and seen_i == self._seen[i]:
                cycle, v0 = self._cycle[i], self._prev[i]
                # consecutive frames: by the bus timestamps (the receive times are quantised to
                # our ticks), or by the receive times when the stamps say otherwise (a receiver
                # that stamps late); a lost frame shows as 2 cycles on both
                if math.isfinite(v0) and (self._stamp[i] - self._prev_stamp[i] <= 1.5 * cycle
                                          or self._seen[i] - self._prev_seen[i] < 1.5 * cycle):
                    v += (v - v0) * min(max(now_s - back_s - seen_i, 0.0), cycle) / cycle
            return v, True

        omega = [read(f"wheel_speed_{w}") for w in _WHEELS]
        brake = (0.0,) * 4
        if self._drivetrain is None:
            torque = [read(f"drive_torque_{w}") for w in _WHEELS]
        else:
            motor = [read(f"motor_torque_{axle}") for axle in ("front", "rear")]
            pressure = self._pressures(read)
            values, flags, brake = self._drivetrain.wheel_torques(
                [v for v, _ in motor], [ok for _, ok in motor], [v for v, _ in pressure],
                [ok for _, ok in pressure], [v for v, _ in omega])
            torque = list(zip(values, flags))
        accel = [read(n) for n in ("accel_x", "accel_y", "accel_z")]
        gyro = [read(n) for n in ("roll_rate", "pitch_rate", "yaw_rate")]

        def fresh_of(name: str) -> bool:
            i = names.get(name)
            return i is not None and pick(i)[1] > last
        imu_fresh = [fresh_of(n) for n in ("accel_x", "accel_y", "accel_z", "roll_rate",
                                           "pitch_rate", "yaw_rate")]
        modelled = self._modelled
        accel_ok = all(ok for n, (_, ok) in zip(("accel_x", "accel_y", "accel_z"), accel)
                       if n not in modelled)
        gyro_ok = all(ok for n, (_, ok) in zip(("roll_rate", "pitch_rate", "yaw_rate"), gyro)
                      if n not in modelled)
        steer, steer_ok = read("steering_wheel_angle")
        return SensorSample(
            t=t, torque=np.array([v for v, _ in torque]), omega=np.array([v for v, _ in omega]),
            steer_wheel_angle=steer, accel=np.array([v for v, _ in accel]),
            gyro=np.array([v for v, _ in gyro]),
            torque_valid=np.array([ok for _, ok in torque]),
            omega_valid=np.array([ok for _, ok in omega]), steer_valid=steer_ok,
            accel_valid=accel_ok, gyro_valid=gyro_ok, brake_torque=np.array(brake),
            imu_fresh=np.array(imu_fresh), newest_frame_s=stamp)
