"""The IMU's offsets, learnt where the driving makes them observable. A box beside
those of Figure 1: the strategy subtracts what it has learnt from the gyro's three rates and from
a_z before any module sees them.

Each offset is a running mean m of a reading whose true value averages to a known one. Its
uncertainty has a random part, the sensor noise averaged over the samples (var / n, n growing to
the window), and a bounded part e, the reference's own systematic error. What is applied is what
the data have shown: the part of m beyond the dead band e, shrunk towards the data sheet's prior
N(0, sigma_0^2) by the random part, b = sign(m) max(|m| - e, 0) sigma_0^2 / (sigma_0^2 + var / n);
so an offset within the reference's error is left alone, and the first samples of a journey apply
nearly nothing. The published 1-sigma counts both parts.

Observability, per channel:

* Roll and pitch rate, always (gyro valid): the body's angles are bounded, so the mean of their
  rates over a window T is at most (angle now - mean angle) / T: for a first-order mean, exactly
  EMA(angle') = (angle - EMA(angle)) / T. With a 0.05 rad roll (0.03 rad pitch) excursion that is
  0.8 (0.5) mrad/s at T = 60 s; the paper's gyro noise (0.1 rad/s) averages to 0.9 mrad/s over the
  same window. The angles' rates are not the body rates: phi' = p + r tan(theta) (for small phi),
  theta' = q cos(phi) - r sin(phi); in a turn the roll puts r phi on the pitch gyro (0.5 rad/s x
  0.05 rad = 0.025 rad/s, one sign in every turn). So the reading averaged is p + r theta and
  q - r phi with the observers' angles; the road's own grade and bank (unknown: ``slope_tolerance``)
  add |r| x slope to the bound. Converges in about a window; a sustained manoeuvre cannot fool it.
* Yaw rate: at a standstill (every wheel below ``standstill_omega`` for ``standstill_s``) the true
  rate is 0; rolling, the rear wheels (not steered: their speed is u - r y_i whatever the slip
  angle) give r = (w_RR - w_RL) R / t_r while both roll freely (|Fx| <= ``free_fx`` Fz, slip valid)
  and the lateral load transfer is small (|a_y| <= ``max_ay``). Its systematic bound is a left /
  right rolling-radius mismatch (``radius_mismatch``, tyre wear and inflation): eps u / t_r. Not
  observable while the rear wheels slip, in a hard turn, or with a rear wheel speed lost: the
  estimate is held, its 1-sigma stays.
* a_z, while the IMU is valid: the road-frame vertical specific force averages to g cos(slope),
  so mean(a_z,road) - g is the offset, to within ``gravity_tolerance`` (1 - cos of a 5.5 % grade is
  0.015 m/s^2; local gravity differs from the standard 9.81 by up to 0.03 m/s^2, which a Fz
  estimate scaled by it does not see either).
* a_x: not here. The aided V_x (`velocity_aided`) learns the a_x offset together with the grade
  whenever a wheel rolls freely; the two cannot be told apart without a speed reference.
* a_y: not observable, so not corrected. In straight driving a_y - u r = g sin(bank) + offset, and
  a road's crossfall (2.5 % on most carriageways, one way) is a real lateral force on the tyres:
  removing it would move Fy and the load transfer away from the truth. A static roll of the body
  under an off-centre payload tilts the IMU the same way and is equally indistinguishable.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import VehcanError


@dataclass(frozen=True, kw_only=True)
class ImuBiasConfig:
    """Tuning of the offset learning (documented in the module docstring)."""

    window_s: float = 60.0            # s, the running means' window (forgetting time constant)
    gyro_bias_std: float = 0.01       # rad/s, prior 1-sigma (consumer MEMS: 0.5 deg/s)
    accel_z_bias_std: float = 0.3     # m/s^2, prior 1-sigma
    roll_excursion: float = 0.05      # rad, |roll - its mean| in driving
    pitch_excursion: float = 0.03     # rad
    radius_mismatch: float = 0.002    # 1, left/right effective rolling-radius mismatch, 1-sigma
    gravity_tolerance: float = 0.03   # m/s^2, g cos(slope) and local gravity against 9.81
    slope_tolerance: float = 0.06     # rad, road grade and bank the roll / pitch kinematics miss
    standstill_omega: float = 0.05    # rad/s, every wheel below this ...
    standstill_s: float = 1.0         # s, ... for this long: at rest
    min_speed: float = 2.0            # m/s, the wheel-speed yaw reference below this: not used
    max_ay: float = 2.0               # m/s^2, lateral load transfer limit of that reference
    free_fx: float = 0.1              # 1, |Fx| / Fz of a freely rolling rear wheel
    every: int = 4                    # samples: one in this many is averaged (the offsets move
                                      # over minutes; a quarter of the samples costs a factor 2 in
                                      # the noise part of the 1-sigma and saves 3/4 of the work)
    enabled: bool = True              # False: learn nothing, correct nothing

    def __post_init__(self) -> None:
        for name, lo, hi in (("window_s", 1.0, 3600.0), ("gyro_bias_std", 1e-5, 1.0),
                             ("accel_z_bias_std", 1e-4, 5.0), ("roll_excursion", 1e-4, 0.5),
                             ("pitch_excursion", 1e-4, 0.5), ("radius_mismatch", 0.0, 0.05),
                             ("gravity_tolerance", 0.0, 0.5), ("slope_tolerance", 0.0, 0.3),
                             ("standstill_omega", 1e-3, 1.0),
                             ("standstill_s", 0.0, 60.0), ("min_speed", 0.1, 30.0),
                             ("max_ay", 0.1, 10.0), ("free_fx", 0.0, 1.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
                raise VehcanError(f"ImuBiasConfig.{name} = {value!r} is outside {lo}..{hi}")
        if isinstance(self.every, bool) or not isinstance(self.every, int) or not 1 <= self.every <= 100:
            raise VehcanError(f"ImuBiasConfig.every = {self.every!r} must be an integer in 1..100")
        if not isinstance(self.enabled, bool):
            raise VehcanError(f"ImuBiasConfig.enabled = {self.enabled!r} must be true or false")


class _Offset:
    """One channel: the running mean of a reading minus its reference, with its 1-sigma.

    Its uncertainty has a random part, the white noise over the n samples averaged (n grows to
    the window's n_max; a first-order mean over n_max samples has half the variance of a plain
    one of n_max, so var / n is on the safe side), and a bounded one: the reference's systematic
    bound (running mean of the per-sample bounds; it does not average out) plus, for a rate whose
    angle is bounded, that angle's excursion over the averaging time. The bounded part is a dead
    band (an offset within it is not told from the reference's own error, and is not applied),
    the random part shrinks the rest towards the prior's 0; the 1-sigma counts both."""

    __slots__ = ("noise_var", "prior_var", "n_max", "period", "excursion", "n", "mean", "sys",
                 "value", "std")

    def __init__(self, *, noise_var: float, prior_std: float, window_s: float, period: float,
                 excursion: float = 0.0) -> None:
        self.noise_var = noise_var
        self.prior_var = prior_std * prior_std
        self.period = period
        self.excursion = excursion
        self.n_max = window_s / period
        self.n = 0.0
        self.mean = 0.0
        self.sys = 0.0
        self.value, self.std = 0.0, prior_std

    def add(self, z: float, systematic: float) -> None:
        """One sample of reading - reference, ``systematic`` its bound (absolute, same unit)."""
        n = self.n = min(self.n + 1.0, self.n_max)
        self.mean += (z - self.mean) / n
        self.sys += (systematic - self.sys) / n
        bound = self.sys + self.excursion / (n * self.period)
        noise = self.noise_var / n
        shown = max(abs(self.mean) - bound, 0.0)
        prior = self.prior_var
        self.value = math.copysign(shown, self.mean) * prior / (prior + noise)
        var_m = noise + bound * bound
        self.std = math.sqrt(prior * var_m / (prior + var_m))


class ImuBias:
    """Offsets of the roll, pitch and yaw rates (rad/s) and of a_z (m/s^2); see the module doc."""

    @classmethod
    def for_vehicle(cls, vehicle, sensors, *, gravity: float, period: float,
                    config: ImuBiasConfig, absent=frozenset()) -> ImuBias:
        """The offsets of a `SensorConfig`'s IMU on a `VehicleConfig`, none learnt for a channel
        in ``absent`` (`vehcan.inputs` names: the car has no such sensor)."""
        return cls(track_rear=vehicle.track_rear, wheel_radius=vehicle.wheel_radius_dynamic,
                   gyro_var=sensors.gyro_var, accel_var=sensors.accel_var,
                   wheel_speed_var=sensors.wheel_speed_var, gravity=gravity, period=period,
                   config=config, absent=absent)

    def __init__(self, *, track_rear: float, wheel_radius: float, gyro_var: float,
                 accel_var: float, wheel_speed_var: float, gravity: float = 9.81,
                 period: float = 0.01, config: ImuBiasConfig = ImuBiasConfig(),
                 absent=frozenset()) -> None:
        for name, value in (("track_rear", track_rear), ("wheel_radius", wheel_radius),
                            ("gyro_var", gyro_var), ("accel_var", accel_var),
                            ("gravity", gravity), ("period", period)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise VehcanError(f"ImuBias: {name} = {value!r} must be positive")
        c = self.config = config
        period = period * c.every                 # the averaged samples' spacing
        self._k = 0
        self._g = float(gravity)
        self._r_over_t = wheel_radius / track_rear
        self._t_r = float(track_rear)
        w = c.window_s
        # the wheel-speed yaw rate's noise: two wheels' speed noise through R / t_r, and the gyro's
        yaw_var = gyro_var + 2.0 * wheel_speed_var * self._r_over_t ** 2
        self.roll = _Offset(noise_var=gyro_var, prior_std=c.gyro_bias_std, window_s=w, period=period,
                            excursion=c.roll_excursion)
        self.pitch = _Offset(noise_var=gyro_var, prior_std=c.gyro_bias_std, window_s=w,
                             period=period, excursion=c.pitch_excursion)
        self.yaw = _Offset(noise_var=yaw_var, prior_std=c.gyro_bias_std, window_s=w, period=period)
        self.accel_z = _Offset(noise_var=accel_var, prior_std=c.accel_z_bias_std, window_s=w,
                               period=period)
        self._still_s = 0.0
        self._r_lp = 0.0
        self._learn_p, self._learn_q = "roll_rate" not in absent, "pitch_rate" not in absent
        self._learn_r, self._learn_az = "yaw_rate" not in absent, "accel_z" not in absent

    def correct(self, accel, gyro) -> tuple[tuple, tuple]:
        """The readings less the offsets learnt so far: ((a_x, a_y, a_z), (p, q, r))."""
        if not self.config.enabled:
            return accel, gyro
        return ((accel[0], accel[1], accel[2] - self.accel_z.value),
                (gyro[0] - self.roll.value, gyro[1] - self.pitch.value, gyro[2] - self.yaw.value))

    def step(self, gyro, gyro_ok: bool, roll: float, pitch: float, az_road: float,
             accel_ok: bool, omega, omega_ok, fx, fx_valid, fz, ay_road: float, speed: float,
             dt: float) -> None:
        """One sample: ``gyro`` the raw rates (rad/s), ``roll`` and ``pitch`` the body's angles
        (rad), ``az_road`` the road-frame a_z of the corrected reading (m/s^2), ``omega`` the wheel
        speeds (rad/s) with their flags, ``fx`` and ``fz`` the tyre forces (N) with the Fx flags,
        ``speed`` the best V_x (m/s; the aided one, dead-reckoned while invalid)."""
        c = self.config
        self._k += 1
        if not c.enabled or self._k % c.every:
            return
        dt *= c.every
        fin = math.isfinite
        if accel_ok and fin(az_road) and self._learn_az:
            self.accel_z.add(az_road + self.accel_z.value - self._g, c.gravity_tolerance)
        still = all(omega_ok) and all(fin(w) and abs(w) < c.standstill_omega for w in omega)
        self._still_s = self._still_s + dt if still else 0.0
        if not (gyro_ok and fin(gyro[0]) and fin(gyro[1]) and fin(gyro[2])):
            return
        p, q, r = gyro
        if fin(roll) and fin(pitch):
            r_true = r - self.yaw.value
            # the slope bound on the yaw rate low-passed (0.5 s): the gyro's noise is not a turn
            self._r_lp += (r_true - self._r_lp) * min(dt / 0.5, 1.0)
            slope = abs(self._r_lp) * c.slope_tolerance
            if self._learn_p:
                self.roll.add(p + r_true * math.tan(pitch), slope)
            if self._learn_q:
                self.pitch.add(q * math.cos(roll) - r_true * math.sin(roll), slope)
        if not self._learn_r:
            return
        if self._still_s >= c.standstill_s:
            self.yaw.add(r, 0.0)          # at rest the true yaw rate is 0
            return
        free = c.free_fx
        if (omega_ok[2] and omega_ok[3] and fx_valid[2] and fx_valid[3]
                and abs(fx[2]) <= free * fz[2] and abs(fx[3]) <= free * fz[3]
                and fin(speed) and speed >= c.min_speed and fin(ay_road) and abs(ay_road) <= c.max_ay):
            r_wheels = (omega[3] - omega[2]) * self._r_over_t
            self.yaw.add(r - r_wheels, c.radius_mismatch * speed / self._t_r)

    def estimates(self) -> dict[str, tuple[float, float]]:
        """Name -> (applied offset, 1-sigma): roll_rate, pitch_rate, yaw_rate (rad/s), accel_z
        (m/s^2)."""
        return {name: (ch.value, ch.std) for name, ch in
                (("roll_rate", self.roll), ("pitch_rate", self.pitch), ("yaw_rate", self.yaw),
                 ("accel_z", self.accel_z))}
