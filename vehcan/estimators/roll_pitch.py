"""Body roll and pitch angle observers (Figure 1, second module): 1-DOF roll-plane and pitch-plane
models, each a linear Kalman filter on [angle, rate] with the gyro rate as the measurement.

Roll (ISO: + lowers the right side), sprung mass m_s, roll arm h' = sprung CG over the roll axis:
    I_x phi'' + C_phi phi' + K_phi phi = m_s h' a_y,m
The measured lateral specific force already holds g sin(phi), which is exactly the destabilising
gravity moment m_s g h' phi of the roll model, so with the measured a_y the two cancel and the
stiffness is the plain elastic one. K_phi is the suspension (springs + bars) in series with the
tyres, because the angle that load transfer needs is the body's angle to the road.

Pitch (+ nose down): the body pitches under the moment of the tyres' longitudinal forces about the
CG, -h sum(F_x) (no anti-dive / anti-squat geometry assumed):
    I_y theta'' + C_theta theta' + K_theta theta = -h sum(F_x)
Driving it with the force observers' sum rather than with m a_x keeps the vehicle mass out of the
pitch angle, so that the mass estimator, which needs the angle to correct a_x, is not fed back its
own error.
Both are advanced with the exact zero-order-hold discretisation; the filters' Q comes from the
accelerometer noise through the input gain plus a model-error moment (documented in the config).
The discretisation (F and the moment input vector B) depends on dt only and is redone only when dt
changes (the last few dt, exactly as given, are kept: sample-time jitter gives a handful of
distinct values); Q = B B' (gain^2 accel_var + model_moment_std^2) is rescaled when the gain moves.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.linalg import expm

from ..errors import VehcanError
from .warmup import Warmup


@dataclass(frozen=True, kw_only=True)
class AngleObserverConfig:
    """Model-error moment (N m, 1-sigma, white over a sample) added to the accelerometer's share of Q.

    The 1-DOF model misses roll/lateral and pitch/heave coupling and the unsprung masses' dynamics:
    a few percent of the driving moment. 150 N m is ~2 % of the roll moment at 8 m/s^2.

    The filter's own 1-sigma counts only that white part; what a spec sheet leaves open is not
    white: the roll stiffness (springs and bars, +-10 % rate tolerance), the roll-centre height
    (+-20 mm on a ~0.5 m arm) scale the angle, and ride height sets a static offset. The
    published 1-sigma (`BodyPlanes`) adds them: ``*_model_error`` of the angle (proportional) and
    ``*_offset_std`` (absolute): 0.001 rad of roll is 0.8 mm of left/right ride height over the
    track, 0.002 rad of pitch 2.5 mm front/rear over the wheelbase, and the pitch model has no
    anti-dive / anti-squat geometry or aerodynamic moment, hence the larger pitch terms. (Measured
    on the plant's paper manoeuvres: the angle errors are 7-8 % (roll) and 6-13 % (pitch) of the
    angle's rms, with a pitch offset of up to 0.9 mrad.)
    """

    model_moment_std: float = 150.0   # N m
    roll_model_error: float = 0.08    # 1, of the roll angle
    pitch_model_error: float = 0.1    # 1, of the pitch angle
    roll_offset_std: float = 0.001    # rad
    pitch_offset_std: float = 0.002   # rad

    def __post_init__(self) -> None:
        if not (0.0 < self.model_moment_std < 1e5):
            raise VehcanError(f"model_moment_std = {self.model_moment_std} must be in (0, 1e5) N m")
        for name, hi in (("roll_model_error", 1.0), ("pitch_model_error", 1.0),
                         ("roll_offset_std", 0.1), ("pitch_offset_std", 0.1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= hi:
                raise VehcanError(f"{name} = {value!r} must be in [0, {hi}]")


class AngleObserver:
    """One 1-DOF plane: I ang'' + C ang' + K ang = gain * u, measured rate = ang' + noise.

    ``u`` is the driving input (an acceleration in m/s^2, or a force in N) and ``gain`` its moment
    arm (N m per unit of u); ``gain`` may change between steps (e.g. with the mass estimate).
    ``accel_var`` is the variance of u.
    """

    def __init__(self, *, inertia: float, damping: float, stiffness: float, input_gain: float,
                 accel_var: float, gyro_var: float,
                 config: AngleObserverConfig = AngleObserverConfig()) -> None:
        if not (inertia > 0 and stiffness > 0 and damping >= 0):
            raise VehcanError("angle observer needs inertia > 0, stiffness > 0, damping >= 0")
        self.inertia, self.damping, self.stiffness = float(inertia), float(damping), float(stiffness)
        self.gain = float(input_gain)
        self.accel_var = float(accel_var)
        self.gyro_var = float(gyro_var)
        self.config = config
        # state [angle rad, rate rad/s] and its covariance as plain floats (see `x`, `P`): numpy
        # on 2-vectors costs more per call than the arithmetic
        self._x0 = self._x1 = 0.0
        self._p00, self._p01, self._p10, self._p11 = 1e-4, 0.0, 0.0, 1e-3
        self.valid = False
        self.resets = 0
        self._dt = -1.0
        self._cache: dict[float, tuple] = {}       # dt -> (F, B, B B', F flat, B flat)
        self._gain_used = math.nan
        self._accel = 0.0

    def _discretise(self, dt: float) -> None:
        """F and B for this dt (matrix exponential, cached per exact dt), then Q for the gain."""
        cached = self._cache.get(dt)
        if cached is not None:
            self.F, self.B, self._bb, self._f, self._b = cached
            self._bb_f = tuple(float(v) for v in self._bb.ravel())
            self._dt = dt
            self._update_q()
            return
        a = np.array([[0.0, 1.0], [-self.stiffness / self.inertia, -self.damping / self.inertia]])
        m = np.zeros((3, 3))
        m[:2, :2] = a
        m[1, 2] = 1.0 / self.inertia                 # input: a moment, N m
        e = expm(m * dt)
        self.F = e[:2, :2]
        self.B = e[:2, 2]
        self._bb = np.outer(self.B, self.B)
        self._bb_f = tuple(float(v) for v in self._bb.ravel())     # b00, b01, b10, b11
        self._f = tuple(float(v) for v in self.F.ravel())     # f00, f01, f10, f11
        self._b = (float(self.B[0]), float(self.B[1]))
        if len(self._cache) >= 32:
            self._cache.clear()
        self._cache[dt] = (self.F, self.B, self._bb, self._f, self._b)
        self._dt = dt
        self._update_q()

    def set_noise(self, *, accel_var: float | None = None, gyro_var: float | None = None) -> None:
        """New noise variances (learnt, `vehcan.estimators.sensor_noise`): of the driving input
        ``accel_var`` and of the rate gyro ``gyro_var``; None keeps one."""
        if gyro_var is not None:
            self.gyro_var = float(gyro_var)
        if accel_var is not None:
            self.accel_var = float(accel_var)
            if self._dt > 0.0:                  # discretised already: Q follows now
                self._update_q()

    def _update_q(self) -> None:
        """Q: the moment noise (accelerometer noise through the gain, plus model error) held over
        dt, B B' times the moment variance; only the gain changes it for a given dt."""
        moment_var = self.gain**2 * self.accel_var + self.config.model_moment_std**2
        b00, b01, b10, b11 = self._bb_f
        self._q = (b00 * moment_var, b01 * moment_var, b10 * moment_var, b11 * moment_var)
        self._gain_used = self.gain

    @property
    def Q(self) -> np.ndarray:
        """Process noise (2, 2) of the current dt and gain."""
        return np.array(self._q).reshape(2, 2)

    @property
    def x(self) -> np.ndarray:
        """State (2,): [angle rad, rate rad/s] (a copy)."""
        return np.array([self._x0, self._x1])

    @property
    def P(self) -> np.ndarray:
        """Covariance (2, 2) of the state (a copy)."""
        return np.array([[self._p00, self._p01], [self._p10, self._p11]])

    def reset(self) -> None:
        self._x0 = self._x1 = 0.0
        self._p00, self._p01, self._p10, self._p11 = 1e-4, 0.0, 0.0, 1e-3
        self.valid = False
        self.resets += 1

    def restart(self, accel: float, rate: float) -> None:
        """Re-initialise after a gap in the inputs: the quasi-static angle for the driving input
        (gain * accel / stiffness) and the measured rate, with the initial covariance. The state
        held over the gap is stale; this starts where the body most likely is."""
        angle = self.gain * accel / self.stiffness if math.isfinite(accel) else 0.0
        self._x0, self._x1 = angle, (rate if math.isfinite(rate) else 0.0)
        self._p00, self._p01, self._p10, self._p11 = 1e-4, 0.0, 0.0, 1e-3
        self.valid = False

    @property
    def acceleration(self) -> float:
        """Model angular acceleration at the current state and last input, rad/s^2."""
        return self._accel

    def step(self, accel: float, rate: float, dt: float, *, accel_ok: bool = True,
             rate_ok: bool = True) -> tuple[float, float, float]:
        """Advance one sample; returns (angle rad, rate rad/s, angle std rad)."""
        # clamped, and to the nanosecond (sample-time differences carry ~1e-11 s of float
        # round-off, which would otherwise change dt, and the discretisation, every few samples)
        dt = round(min(max(dt, 1e-4), 0.1), 9)
        if not (accel_ok and math.isfinite(accel)):
            self.valid = False        # without the driving input the model cannot run
            return self._x0, self._x1, math.sqrt(self._p00)
        if dt != self._dt:
            self._discretise(dt)
        elif abs(self.gain - self._gain_used) > 1e-3 * abs(self._gain_used):
            self._update_q()
        moment = self.gain * accel
        f00, f01, f10, f11 = self._f
        b0, b1 = self._b
        q00, q01, q10, q11 = self._q
        x0, x1 = self._x0, self._x1
        p00, p01, p10, p11 = self._p00, self._p01, self._p10, self._p11
        # 1. predict: x = F x + B moment, P = F P F' + Q
        n0 = f00 * x0 + f01 * x1 + b0 * moment
        n1 = f10 * x0 + f11 * x1 + b1 * moment
        a00, a01 = f00 * p00 + f01 * p10, f00 * p01 + f01 * p11     # F P
        a10, a11 = f10 * p00 + f11 * p10, f10 * p01 + f11 * p11
        p00 = a00 * f00 + a01 * f01 + q00                             # (F P) F' + Q
        p01 = a00 * f10 + a01 * f11 + q01
        p10 = a10 * f00 + a11 * f01 + q10
        p11 = a10 * f10 + a11 * f11 + q11
        # 2. update with the gyro rate, H = [0, 1]
        if rate_ok and math.isfinite(rate):
            s = p11 + self.gyro_var
            k0, k1 = p01 / s, p11 / s
            innov = rate - n1
            n0, n1 = n0 + k0 * innov, n1 + k1 * innov
            p00, p01, p10, p11 = p00 - k0 * p10, p01 - k0 * p11, p10 - k1 * p10, p11 - k1 * p11
        p01 = p10 = 0.5 * (p01 + p10)
        if not (math.isfinite(n0) and math.isfinite(n1) and math.isfinite(p00)
                and math.isfinite(p01) and math.isfinite(p11) and p00 > 0 and p11 > 0):
            self.reset()
            return self._x0, self._x1, math.sqrt(self._p00)
        self._x0, self._x1 = n0, n1
        self._p00, self._p01, self._p10, self._p11 = p00, p01, p10, p11
        self._accel = (moment - self.damping * n1 - self.stiffness * n0) / self.inertia
        self.valid = True
        return n0, n1, math.sqrt(p00)


class BodyAngles(NamedTuple):
    """One step of `BodyPlanes`: the angles and the specific force rotated into the road frame."""

    roll: float               # rad
    roll_rate: float          # rad/s
    roll_std: float           # rad
    roll_valid: bool          # settled, and gyro-aided (without the gyro: used inside only)
    pitch: float              # rad
    pitch_std: float          # rad
    pitch_valid: bool
    pitch_accel: float        # rad/s^2, the pitch model's angular acceleration
    roll_sigma: float         # rad, published 1-sigma: the filter's and the model's (config)
    pitch_sigma: float        # rad
    ax_road: float            # m/s^2, the accelerometer's reading rotated by roll, then pitch
    ay_road: float
    az_road: float


class BodyPlanes:
    """The roll and the pitch plane of one vehicle, as the strategy runs them.

    Their gains follow the mass estimate: the roll moment arm carries the sprung mass (the
    estimate less the four unsprung masses); the pitch plane is driven by the sum of the wheel
    forces through the whole car's CG height, with the payload at the sprung CG,
    h_s - 4 m_u (h_s - R_l) / m, or by m a_x while a wheel's force is unknown. A plane whose driving
    input returns after a gap restarts from its quasi-static angle; its angle is published again
    after ``settle_samples``: the restart error decays with the body's own dynamics (~50 ms time
    constant in a lane change), 20 samples. While a car's rate gyro is lost the angles run on the
    model alone: used inside (the road-frame rotation), not published. A car without a roll
    (pitch) rate gyro by design (``roll_rate`` / ``pitch_rate`` in ``absent``: an ESC cluster)
    runs that plane on its model, driven by a_y (the wheel forces), and publishes it: the
    observer's 1-sigma, with no gyro update, grows to the model's own stationary spread and says so.
    Without an a_z sensor (``accel_z`` in ``absent``) the road-frame vertical specific force is taken as g
    (a level road, no heave) and the body's a_z as what rotates into it with the measured a_x, a_y:
    taking the body's a_z as g instead would leave out a_y sin(roll), 0.4 m/s^2 in a hard turn
    (measured: mass error 0.02 -> 0.17 %, worst-wheel Fz 1.81 -> 2.26 % on the paper's slalom).
    """

    settle_samples = 20

    def __init__(self, vehicle, *, accel_var: float, gyro_var: float, torque_var: float,
                 config: AngleObserverConfig = AngleObserverConfig(), absent=frozenset(),
                 gravity: float = 9.81) -> None:
        v = vehicle
        self._has_p, self._has_q, self._has_az = (name not in absent for name in
                                                  ("roll_rate", "pitch_rate", "accel_z"))
        self._g = gravity
        a_s = v.sprung_cg_to_front_axle
        h_ra = (v.roll_centre_height_front
                + (v.roll_centre_height_rear - v.roll_centre_height_front) * a_s / v.wheelbase)
        self._roll_arm = v.sprung_cg_height - h_ra
        self.roll = AngleObserver(inertia=v.roll_inertia, damping=sum(v.roll_damping()),
                                  stiffness=v.roll_stiffness_to_road(),
                                  input_gain=v.sprung_mass_nominal * self._roll_arm,
                                  accel_var=accel_var, gyro_var=gyro_var, config=config)
        # the pitch input's variance: four wheels' torque noise through the loaded radius
        self.pitch = AngleObserver(inertia=v.pitch_inertia, damping=v.pitch_damping(),
                                   stiffness=v.pitch_stiffness_to_road(), input_gain=-v.cg_height,
                                   accel_var=4.0 * torque_var / v.wheel_radius_loaded**2,
                                   gyro_var=gyro_var, config=config)
        self._unsprung_4 = 4.0 * v.unsprung_mass
        self._sprung_cg_height = v.sprung_cg_height
        self._unsprung_pitch_arm = 4.0 * v.unsprung_mass * (v.sprung_cg_height - v.wheel_radius_loaded)
        self._roll_driven = self._pitch_driven = True     # the observers start at their priors
        self._warm_roll, self._warm_pitch = Warmup(self.settle_samples), Warmup(self.settle_samples)
        self._model = (config.roll_model_error, config.roll_offset_std ** 2,
                       config.pitch_model_error, config.pitch_offset_std ** 2)

    def step(self, mass: float, accel, gyro, imu_ok: bool, gyro_ok: bool, fx_sum: float,
             all_fx_valid: bool, dt: float) -> BodyAngles:
        """One sample: ``mass`` kg (the estimate), ``accel`` (a_x, a_y, a_z) m/s^2 and ``gyro``
        (p, q, r) rad/s as measured, ``fx_sum`` N the wheel forces along the car (valid if
        ``all_fx_valid``)."""
        ax_m, ay_m, az_m = accel
        p_rate, q_rate, _ = gyro
        roll_obs, pitch_obs = self.roll, self.pitch
        roll_obs.gain = (mass - self._unsprung_4) * self._roll_arm
        pitch_obs.gain = -(self._sprung_cg_height - self._unsprung_pitch_arm / mass)
        p_aid, q_aid = gyro_ok and self._has_p, gyro_ok and self._has_q
        if imu_ok and not self._roll_driven:
            roll_obs.restart(ay_m, p_rate if p_aid else math.nan)
        self._roll_driven = imu_ok
        roll, roll_rate, roll_std = roll_obs.step(ay_m, p_rate, dt, accel_ok=imu_ok, rate_ok=p_aid)
        pitch_in, pitch_in_ok = (fx_sum, True) if all_fx_valid else (mass * ax_m, imu_ok)
        if pitch_in_ok and not self._pitch_driven:
            pitch_obs.restart(pitch_in, q_rate if q_aid else math.nan)
        self._pitch_driven = pitch_in_ok
        pitch, _, pitch_std = pitch_obs.step(pitch_in, q_rate, dt, accel_ok=pitch_in_ok,
                                             rate_ok=q_aid)
        # published: gyro-aided, or on the model by design (never while a fitted gyro is lost)
        roll_valid = self._warm_roll(roll_obs.valid and (p_aid or not self._has_p))
        pitch_valid = self._warm_pitch(pitch_obs.valid and (q_aid or not self._has_q))
        # road-frame specific force: rotate the body-axis reading by roll, then pitch
        cr_, sr_ = math.cos(roll), math.sin(roll)
        cp_, sp_ = math.cos(pitch), math.sin(pitch)
        er, vr, ep, vp = self._model
        roll_sigma = math.sqrt(roll_std * roll_std + (er * roll) ** 2 + vr)
        pitch_sigma = math.sqrt(pitch_std * pitch_std + (ep * pitch) ** 2 + vp)
        if not self._has_az:
            # no a_z sensor: the road-frame vertical specific force is g (a level road, no heave),
            # and the body a_z the one that rotates into it with the measured a_x, a_y
            z_tmp = (self._g + sp_ * ax_m) / cp_
            return BodyAngles(roll, roll_rate, roll_std, roll_valid, pitch, pitch_std,
                              pitch_valid, pitch_obs.acceleration, roll_sigma, pitch_sigma,
                              cp_ * ax_m + sp_ * z_tmp,
                              cr_ * ay_m - sr_ * (z_tmp - sr_ * ay_m) / cr_, self._g)
        z_tmp = sr_ * ay_m + cr_ * az_m
        return BodyAngles(roll, roll_rate, roll_std, roll_valid, pitch, pitch_std, pitch_valid,
                          pitch_obs.acceleration, roll_sigma, pitch_sigma, cp_ * ax_m + sp_ * z_tmp,
                          cr_ * ay_m - sr_ * az_m, -sp_ * ax_m + cp_ * z_tmp)
