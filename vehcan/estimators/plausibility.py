"""Input plausibility: readings that pass the bus checks (CRC, counter, DBC range) but cannot be
true of a car on a road. The box in front of Figure 1: every module downstream treats an
implausible input exactly like a lost one (the degradation table), and restarts from fresh data
when it is plausible again.

The bus checks only see one frame at a time. A sender that is broken or forged can put in-range
numbers on the bus that no car produces: every signal at its DBC maximum, wheels at 300 km/h with
no acceleration, an accelerometer mounted upside down. The checks here use physics and the spec
sheet only (no tyre or road data), with bounds wide enough that no real driving trips them:

* **Single readings** against what a road car can do: horizontal specific force (tyres on a road
  give ~1.2 g at most, a kerb strike a little more), vertical specific force (airborne over a
  crest ~0, a pothole ~3 g), body rates (a car spinning on ice turns at ~2 rad/s), the steering
  wheel (the road wheels turn ~40 deg at full lock), wheel speed (the car's top speed).
* **Gravity on a_z**: the vertical specific force, low-passed over ``gravity_tau_s``, is g times
  the cosine of grade and roll, i.e. within [``gravity_low``, ``gravity_high``] g on any road; an
  accelerometer with a wrong sign or axis fails it within a few samples.
* **Steering rate**: a steering wheel turns at most ``max_steer_rate`` (a steering robot's
  2300 deg/s; the vocabulary's fastest step steer: 22 rad/s); a reading further from the last
  plausible one than that allows is implausible until it is reachable again (random in-range
  angles, E2E-valid: V_x and F_y were valid off by 2-3 sigma in 2.3-2.6 % of their samples).
* **Wheel dynamics**: a wheel's speed can change only as fast as its torque and the road let it:
  I |dw/dt| <= |T| + mu_max F_z,max r, with mu_max = 1.5 and the heaviest car's axle load on one
  wheel. A jump beyond that (a forged or corrupted speed) makes that wheel implausible until its
  speed is reachable from the last plausible one again.
* **Wheel speeds against the accelerometer**: the median wheel ground speed must follow the
  integral of a_x. A reference speed integrates a_x and is pulled towards the wheels with time
  constant ``speed_tau_s`` (so an accelerometer bias of b m/s^2 leaves an offset of only b tau);
  when the two differ by more than ``speed_tolerance`` + ``speed_tolerance_rel`` |v|, the wheel
  speeds do not describe the car's motion (forged speeds, or every wheel spinning or locked at
  once): the speed-derived outputs (V_x, slip, lateral force, mass learning, and the longitudinal
  forces, which rest on the wheels' w_dot) go invalid until they agree again. The tolerance widens by ``speed_drift`` per second of disagreement, and after
  ``speed_resync_s`` the reference restarts from the wheels (then nothing is left to tell which of
  the two is wrong). A disagreement ends only after ``speed_agree_s`` (10 samples) of agreement:
  a single agreeing sample inside it neither resets the resync timer nor the widened tolerance
  (before, wheels and a_x that agreed one sample in a few kept the wheels flagged for the rest of
  a drive). A single plausible wheel is checked as four are (before, one was not checked at
  all, and one random in-range wheel speed that passed the wheel-dynamics check became V_x,
  valid, at -45 m/s). While no wheel speed arrives the reference dead-reckons on a_x, so the
  wheels come back to the speed the car has by then (before, a 2-3 s loss while accelerating
  left the reference behind and the wheels flagged). Without a plausible accelerometer there is
  nothing to check the wheels against: the reference follows them and this check passes; but
  wheels that contradicted it when it went (every sensor frame zeroed at once, E2E-valid: the
  wheels at 0 at 15 m/s, a_z at 0) stay unbelieved until it returns and agrees, or for
  ``speed_resync_s`` (before, the reference took the wheels' 0 as soon as a_z failed its
  gravity check, and V_x went out valid at 0).
* **A frozen IMU** (E2E-valid frames whose payload no longer changes): on a car faster than
  ``frozen_speed``, a_y and the yaw rate bind each other (a_y = u r + the side-slip rate), so an
  accelerometer whose three axes read bit-identical values for ``frozen_s`` while u r moved by
  more than ``frozen_witness`` (or a gyro whose three read so while a_y moved by as much) has
  stopped measuring: a 1.5 m/s^2 change of u r is one of 150 LSB of a_y on vehcan's bus, 15 on
  a coarse one, and no real sensor's noise stays that still. The group is implausible until its
  readings change. The witness is what keeps the check off a steady drive: a straight highway
  holds a coarse yaw rate (a 1 deg/s LSB) at one code for seconds, and so it may. (Where both
  freeze at once nothing moves to tell it; a slalom with the accelerometer frozen at 6 s:
  Fz beyond 3 sigma in 13.8 % of its valid samples before, 1.9 % with a 0.5 s window.)
* **A standing car** (every wheel and the reference speed slower than ``rest_speed``): gravity is
  all its accelerometer feels, so |a_x| and |a_y| are g times the sine of the road's slope and
  bank (``rest_max_horizontal_accel``, 4 m/s^2, 24 deg, steeper than a car parks on), and its yaw
  rate, low-passed as a_z is, is the gyro's offset and noise (``rest_max_yaw_rate``). An IMU's
  power-on frames (a real Kona EV's
  ESP12: +-10.23 m/s^2 and +-40.95 deg/s while parked, in range and CRC-correct) fail it. Four
  wheels locked at speed are not a standstill: the reference, integrating a_x, still moves.

What it says when it cannot check (a lost input): nothing; the lost input is already invalid.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

from ..errors import VehcanError


@dataclass(frozen=True, kw_only=True)
class PlausibilityConfig:
    """Bounds of a road car's motion ([tuning.plausibility]). Generous on purpose: a bound that a
    real drive can reach would invalidate good estimates."""

    max_horizontal_accel: float = 20.0   # m/s^2, |a_x|, |a_y| (2 g)
    min_vertical_accel: float = -2.0     # m/s^2, a_z single reading: the body cannot fall faster
                                         # than g (the springs push it up), so below 0 only by noise
                                         # and a droop stop's knock
    max_vertical_accel: float = 40.0     # m/s^2, a_z single reading (4 g)
    gravity_tau_s: float = 0.2           # s, low-pass of a_z for the gravity check
    gravity_low: float = 0.5             # g, the low-passed a_z must lie between these
    gravity_high: float = 1.5            # g
    max_roll_pitch_rate: float = 3.0     # rad/s
    max_yaw_rate: float = 4.0            # rad/s
    max_road_wheel_angle: float = 0.75   # rad (43 deg): steering wheel within ratio * this
    max_steer_rate: float = 40.0         # rad/s (2300 deg/s) of the steering wheel: above a
                                         # steering robot's (the fastest test: ~22 rad/s)
    steer_tolerance: float = 0.05        # rad, noise and quantisation in that check
    max_speed: float = 75.0              # m/s (270 km/h): above a passenger car's top speed
    max_friction: float = 1.5            # 1, road friction bound in the wheel-dynamics check
    wheel_speed_tolerance: float = 0.05  # rad/s, noise and quantisation in that check
    speed_tau_s: float = 1.0             # s, pull of the reference speed towards the wheels
    speed_tolerance: float = 1.5         # m/s, wheels vs reference (yaw across the track ~0.4,
                                         # tyre slip, radius spread)
    speed_tolerance_rel: float = 0.15    # 1, the same per m/s of speed (slip of every wheel)
    speed_drift: float = 1.0             # m/s per s of disagreement the tolerance widens by
    speed_resync_s: float = 10.0         # s of disagreement after which the reference restarts
    speed_agree_s: float = 0.1           # s of agreement that ends a disagreement
    rest_speed: float = 0.05             # m/s, every wheel and the reference slower: the car stands
    rest_max_horizontal_accel: float = 4.0  # m/s^2, |a_x|, |a_y| of a standing car (g sin 24 deg)
    rest_max_yaw_rate: float = 0.3       # rad/s, |r| low-passed over gravity_tau_s of a standing
                                         # car: a gyro offset (<= 0.05) and 4 sigma of the
                                         # paper's gyro noise x 20 (sigma 0.45 raw, 0.07 low-passed)
    frozen_s: float = 0.2                # s of bit-identical IMU readings on a moving car ...
    frozen_witness: float = 1.5          # m/s^2 ... while the other sensor's witness moved by more
    frozen_speed: float = 5.0            # m/s, the reference speed above which that is checked

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "min_vertical_accel":
                ok = isinstance(value, (int, float)) and -50.0 <= value < 9.81 * self.gravity_low
            else:
                ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
                      and math.isfinite(value) and value > 0)
            if not ok:
                raise VehcanError(f"PlausibilityConfig.{f.name} = {value!r} is not allowed")
        if not self.gravity_low < 1.0 < self.gravity_high:
            raise VehcanError("PlausibilityConfig needs gravity_low < 1 < gravity_high")


class Screened(NamedTuple):
    """`InputPlausibility.screen`: which readings of a sample may be used."""

    torque_ok: tuple          # (4,) present
    omega_ok: tuple           # (4,) present and plausible
    steer_ok: bool
    imu_ok: bool              # the accelerometer
    gyro_ok: bool
    speeds_ok: bool           # False while the wheel speeds contradict a_x
    implausible: frozenset    # the groups found implausible (`implausible_groups`)
    accel: tuple              # (a_x, a_y, a_z) m/s^2, a_z = g where the car has no such sensor
    gyro: tuple               # (p, q, r) rad/s, 0 for a rate the car has no gyro for


_NONE: frozenset = frozenset()


class InputPlausibility:
    """The checks of the module docstring, one sample at a time.

    Parameters: ``wheel_radius`` m (dynamic rolling radius), ``wheel_inertia`` kg m^2,
    ``loaded_radius`` m, ``steering_ratio`` 1, ``max_mass`` kg (the heaviest the car can be),
    ``gravity`` m/s^2. Counters of implausible samples per group: ``implausible``.
    """

    @classmethod
    def for_vehicle(cls, vehicle, *, max_mass: float, gravity: float,
                    config: PlausibilityConfig, absent=frozenset()) -> InputPlausibility:
        """The checks for a `VehicleConfig` carrying up to ``max_mass`` kg, without the IMU
        channels in ``absent`` (`vehcan.inputs` names)."""
        return cls(wheel_radius=vehicle.wheel_radius_dynamic, wheel_inertia=vehicle.wheel_inertia,
                   loaded_radius=vehicle.wheel_radius_loaded,
                   steering_ratio=vehicle.steering_ratio, max_mass=max_mass, gravity=gravity,
                   config=config, absent=absent)

    def __init__(self, *, wheel_radius: float, wheel_inertia: float, loaded_radius: float,
                 steering_ratio: float, max_mass: float, gravity: float = 9.81,
                 config: PlausibilityConfig = PlausibilityConfig(), absent=frozenset()) -> None:
        c = config
        self.config = c
        fill = tuple(name in absent for name in ("accel_z", "roll_rate", "pitch_rate"))
        self._fill = fill if any(fill) else ()
        self._r = float(wheel_radius)
        self._inertia = float(wheel_inertia)
        self._g = float(gravity)
        self._max_steer = float(steering_ratio) * c.max_road_wheel_angle
        self._max_omega = c.max_speed / self._r
        # the largest tyre moment a wheel can feel: a whole axle of the heaviest car on it
        self._tyre_moment = c.max_friction * 0.5 * max_mass * gravity * loaded_radius
        self._az_lp: float | None = None        # None: restart from the next reading
        self._omega = [math.nan] * 4            # last plausible wheel speed, rad/s
        self._omega_age = [0.0] * 4             # s since then
        self._steer_last, self._steer_age = math.nan, 0.0   # last plausible steering angle, rad
        self._v_ref: float | None = None        # reference speed, m/s (None: not started)
        self._disagree_s = 0.0
        self._agree_s = 0.0                     # s of agreement inside a disagreement
        self._r_lp: float | None = None         # low-passed yaw rate, rad/s (None: restart)
        # per IMU group: the reading, s it has not changed, its witness's least and largest value
        self._same = {"accel": [None, 0.0, 0.0, 0.0], "gyro": [None, 0.0, 0.0, 0.0]}
        self.implausible = {"accel": 0, "gyro": 0, "steer": 0, "wheels": 0, "speeds": 0}

    def screen(self, torque, omega, steer: float, accel, gyro, torque_valid, omega_valid,
               steer_valid: bool, accel_valid: bool, gyro_valid: bool, dt: float) -> Screened:
        """One sample as it came, flags and all: what is present (flagged valid and finite) and,
        of that, plausible (`step`); a reading that is not is treated as lost from here on. A
        channel the car lacks by design (``absent``: a_z, roll or pitch rate) is filled in first,
        a_z with g (a level road; `BodyPlanes` makes it consistent), a rate with 0 (unused)."""
        fin = math.isfinite
        if self._fill:
            no_az, no_p, no_q = self._fill
            accel = (accel[0], accel[1], self._g if no_az else accel[2])
            gyro = (0.0 if no_p else gyro[0], 0.0 if no_q else gyro[1], gyro[2])
        w0, w1, w2, w3 = omega
        v0, v1, v2, v3 = omega_valid
        present = (bool(v0) and fin(w0), bool(v1) and fin(w1), bool(v2) and fin(w2),
                   bool(v3) and fin(w3))
        t0, t1, t2, t3 = torque
        v0, v1, v2, v3 = torque_valid
        torque_ok = (bool(v0) and fin(t0), bool(v1) and fin(t1), bool(v2) and fin(t2),
                     bool(v3) and fin(t3))
        accel_in = bool(accel_valid) and fin(accel[0]) and fin(accel[1]) and fin(accel[2])
        gyro_in = bool(gyro_valid) and fin(gyro[0]) and fin(gyro[1]) and fin(gyro[2])
        steer_in = bool(steer_valid and fin(steer))
        omega_ok, steer_ok, imu_ok, gyro_ok, speeds_ok = self.step(
            omega, torque, torque_ok, present, steer, steer_in, accel, accel_in, gyro, gyro_in, dt)
        groups = _NONE
        if (omega_ok != present or steer_ok != steer_in or imu_ok != accel_in
                or gyro_ok != gyro_in or not speeds_ok):
            groups = implausible_groups(present, omega_ok, steer_in, steer_ok, accel_in, imu_ok,
                                        gyro_in, gyro_ok, speeds_ok)
        return Screened(torque_ok, omega_ok, steer_ok, imu_ok, gyro_ok, speeds_ok, groups, accel, gyro)

    def step(self, omega, torque, torque_ok, omega_ok, steer: float, steer_ok: bool, accel,
             accel_ok: bool, gyro, gyro_ok: bool, dt: float
             ) -> tuple[tuple[bool, bool, bool, bool], bool, bool, bool, bool]:
        """Per-wheel lists of four (rad/s, N m, flags), floats and flags of one sample that the
        caller already found present and finite (``*_ok``). Returns (omega_ok (4,), steer_ok,
        accel_ok, gyro_ok, speeds_ok): the given flags, cleared where a reading is implausible;
        ``speeds_ok`` False while the wheel speeds contradict the accelerometer."""
        c = self.config
        imp = self.implausible
        if accel_ok:
            ax, ay, az = accel
            lim = c.max_horizontal_accel
            accel_ok = (abs(ax) <= lim and abs(ay) <= lim
                        and c.min_vertical_accel <= az <= c.max_vertical_accel)
            lp = self._az_lp
            if accel_ok:                        # (an impossible reading does not enter the filter)
                lp = az if lp is None else lp + min(dt / c.gravity_tau_s, 1.0) * (az - lp)
                self._az_lp = lp
                accel_ok = c.gravity_low * self._g <= lp <= c.gravity_high * self._g
            if not accel_ok:
                imp["accel"] += 1
        else:
            self._az_lp = None                  # restarts from the data when it returns
        if gyro_ok:
            p, q, r = gyro
            gyro_ok = (abs(p) <= c.max_roll_pitch_rate and abs(q) <= c.max_roll_pitch_rate
                       and abs(r) <= c.max_yaw_rate)
            if gyro_ok:
                lp = self._r_lp
                self._r_lp = r if lp is None else lp + min(dt / c.gravity_tau_s, 1.0) * (r - lp)
            else:
                imp["gyro"] += 1
        else:
            self._r_lp = None
        self._steer_age += dt
        if steer_ok:
            last = self._steer_last
            steer_ok = abs(steer) <= self._max_steer and (
                not math.isfinite(last)
                or abs(steer - last) <= c.max_steer_rate * self._steer_age + c.steer_tolerance)
            if steer_ok:
                self._steer_last, self._steer_age = steer, 0.0
            else:
                imp["steer"] += 1
        wheels = [False, False, False, False]
        for i in range(4):
            self._omega_age[i] += dt
            if not omega_ok[i]:
                continue
            w = omega[i]
            ok = abs(w) <= self._max_omega
            last = self._omega[i]
            if ok and math.isfinite(last):
                moment = abs(torque[i]) if torque_ok[i] else self._tyre_moment
                reach = self._omega_age[i] * (moment + self._tyre_moment) / self._inertia
                ok = abs(w - last) <= reach + c.wheel_speed_tolerance
            if ok:
                self._omega[i], self._omega_age[i] = w, 0.0
            else:
                imp["wheels"] += 1
            wheels[i] = ok
        if (accel_ok or gyro_ok) and self._standing(omega, wheels):
            if accel_ok and not (abs(accel[0]) <= c.rest_max_horizontal_accel
                                 and abs(accel[1]) <= c.rest_max_horizontal_accel):
                accel_ok = False
                imp["accel"] += 1
            if gyro_ok and not abs(self._r_lp) <= c.rest_max_yaw_rate:
                gyro_ok = False
                imp["gyro"] += 1
        speeds_ok = self._speeds_agree(omega, wheels, accel[0] if accel_ok else math.nan, dt)
        if not speeds_ok:
            imp["speeds"] += 1
        u = self._v_ref if self._v_ref is not None and abs(self._v_ref) > c.frozen_speed else math.nan
        frozen_accel = accel_ok and gyro_ok and self._frozen("accel", accel, u * gyro[2], dt)
        if gyro_ok and accel_ok and self._frozen("gyro", gyro, accel[1], dt):
            gyro_ok = False
            imp["gyro"] += 1
        if frozen_accel:
            accel_ok = False
            imp["accel"] += 1
        return (wheels[0], wheels[1], wheels[2], wheels[3]), steer_ok, accel_ok, gyro_ok, speeds_ok

    def _frozen(self, group: str, reading, witness: float, dt: float) -> bool:
        """Whether ``reading`` (a tuple) has been bit-identical for ``frozen_s`` while its
        ``witness`` (m/s^2; NaN: the car is not moving) moved by more than ``frozen_witness``."""
        same = self._same[group]
        if reading != same[0] or not math.isfinite(witness):
            same[:] = reading, 0.0, witness, witness
            return False
        same[1] += dt
        same[2], same[3] = min(same[2], witness), max(same[3], witness)
        c = self.config
        return same[1] >= c.frozen_s - 1e-9 and same[3] - same[2] > c.frozen_witness

    def _standing(self, omega, wheels: list) -> bool:
        """Every wheel plausible and at rest, and the reference speed too (module docstring)."""
        lim = self.config.rest_speed
        return (all(wheels) and self._v_ref is not None and abs(self._v_ref) < lim
                and all(abs(w) * self._r < lim for w in omega))

    def _speeds_agree(self, omega, wheels: list, ax: float, dt: float) -> bool:
        """The wheel-speeds-against-accelerometer check of the module docstring."""
        c = self.config
        speeds = sorted(omega[i] * self._r for i in range(4) if wheels[i])
        n = len(speeds)
        if n == 0:
            # no wheel to say what the car does: the reference dead-reckons on a_x so that the
            # wheels, when they return, meet the speed the car has by then
            if self._v_ref is not None and math.isfinite(ax):
                self._v_ref += ax * dt
            return self._disagree_s == 0.0
        v_w = speeds[n // 2] if n % 2 else 0.5 * (speeds[n // 2 - 1] + speeds[n // 2])
        if self._v_ref is not None and not math.isfinite(ax) and self._disagree_s > 0.0:
            # the accelerometer lost while the wheels contradict it: they stay unbelieved (the
            # reference holds) until it returns and agrees, or the resync time has passed
            self._disagree_s += dt
            self._agree_s = 0.0
            if self._disagree_s <= c.speed_resync_s:
                return False
        if self._v_ref is None or not math.isfinite(ax):
            self._v_ref = v_w           # nothing to check against: follow the wheels
            self._disagree_s = 0.0
            return True
        v_ref = self._v_ref + ax * dt
        error = v_w - v_ref
        tolerance = (c.speed_tolerance + c.speed_tolerance_rel * abs(v_w)
                     + c.speed_drift * self._disagree_s)
        if abs(error) <= tolerance:
            self._v_ref = v_ref + min(dt / c.speed_tau_s, 1.0) * error
            if self._disagree_s > 0.0:           # inside a disagreement: it must last to end it
                self._agree_s += dt
                if self._agree_s < c.speed_agree_s - 1e-9:
                    self._disagree_s += dt       # the resync timer runs on through it
                    return False
            self._disagree_s = self._agree_s = 0.0
            return True
        self._agree_s = 0.0
        self._disagree_s += dt
        self._v_ref = v_w if self._disagree_s > c.speed_resync_s else v_ref
        if self._disagree_s > c.speed_resync_s:
            self._disagree_s = self._agree_s = 0.0
        return False


def implausible_groups(present, omega_ok, steer_in, steer_ok, accel_in, accel_ok, gyro_in,
                       gyro_ok, speeds_ok) -> frozenset[str]:
    """The input groups an `InputPlausibility.step` found implausible, from its flags and what was
    present ('omega_front', 'omega_rear', 'accel', 'gyro', 'steer'; both wheel groups while the
    speeds contradict a_x): `Strategy.implausible`, the rare path."""
    out = set()
    if not speeds_ok or omega_ok[0:2] != present[0:2]:
        out.add("omega_front")
    if not speeds_ok or omega_ok[2:4] != present[2:4]:
        out.add("omega_rear")
    if steer_ok != steer_in:
        out.add("steer")
    if accel_ok != accel_in:
        out.add("accel")
    if gyro_ok != gyro_in:
        out.add("gyro")
    return frozenset(out)
