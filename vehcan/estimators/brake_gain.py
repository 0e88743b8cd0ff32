"""The friction brakes' gain, learnt online: a box beside those of Figure 1.

A car whose brakes are known only as a pressure gives the wheel torque through a spec brake
gain k (N m/bar, `vehcan.estimators.drivetrain`) that pad friction moves by 10-20 % with
temperature, humidity and wear. Every braking force the estimator derives is off by as much. The
true gain is the spec's times a scale s, and s is observable whenever the car brakes and its mass
is known: the tyres' contact forces and the air's drag are what the accelerometer measures,

    sum_i F_x,i cos(delta_i) = m a_x + 1/2 rho C_d A u |u|      (a_x: specific force, road frame)

so with the wheel forces computed at the current scale s^ (brake torque s^ B_i, B_i at the
spec's gain), the force balance's residual e = sum F_x,i cos(delta_i) - m a_x - drag is
(s - s^) sum B_i / R_l, and s is measured as s^ + e / (sum B_i / R_l). No grade enters: a_x is
the specific force, the contact forces' sum. What it needs: a converged mass (`mass`; before that
s is not observable and stays at its prior), a braking force sum B_i / R_l of at least
``min_brake_force`` (1 kN: 0.06 g of the mid-size car) held steady (changing by less than
``max_brake_rate``) for ``settle_s``: at a brake onset the body pitches and the force observers
lag the accelerometer, and the residual read then as a gain was up to 18 % off (measured),
straight driving (|a_y| <= ``max_ay``, so that lateral forces do not enter the sum through the
steer), valid wheel forces.

One sample's measurement carries the accelerometer's noise m sigma_a, the mass's 1-sigma times
a_x, and a model part (``model_error`` of the braking force: drag and rolling-resistance spec,
the force observers' 20 Hz lag at a brake onset) correlated over ``correlation_s``; a scalar
Kalman filter averages them, with the gain drifting as a random walk of ``drift_per_s``
(brakes heat and cool over tens of seconds), never less known than the spec's tolerance. A mass
error goes one for one into the scale and does not average out: the variance never falls below
(mass 1-sigma / mass)^2. Measured (0.34 g steady braking, noise-free mass): 1-sigma 2.6 % after
1 s of braking, 1.2 % after 5 s; with a mass 2 % off, the scale is 2 % off and so is its 1-sigma.
`BrakeGain.std` is its 1-sigma (not on the bus, not persisted: relearnt each journey).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import VehcanError


@dataclass(frozen=True, kw_only=True)
class BrakeGainConfig:
    """Tuning of the brake-gain learning (documented in the module docstring)."""

    min_brake_force: float = 1000.0   # N, sum of the brakes' forces below this: nothing learnt
    max_ay: float = 1.5               # m/s^2, straight braking only
    model_error: float = 0.05         # 1, of the braking force, one sample's model error
    correlation_s: float = 0.2        # s, over which that model error is correlated
    drift_per_s: float = 0.005        # 1/sqrt(s), random walk of the scale
    max_scale_error: float = 0.5      # 1, |s - 1| beyond this is a fault, not a gain: held
    settle_s: float = 0.3             # s of braking before learning: the body's pitch and the
                                      # force observers settle after the onset
    max_brake_rate: float = 2.0       # 1/s, |d B / dt| / B above this: the brake is moving

    def __post_init__(self) -> None:
        for name, lo, hi in (("min_brake_force", 1.0, 1e5), ("max_ay", 0.1, 10.0),
                             ("model_error", 1e-4, 1.0), ("correlation_s", 0.0, 10.0),
                             ("drift_per_s", 0.0, 1.0), ("max_scale_error", 0.01, 1.0),
                             ("settle_s", 0.0, 5.0), ("max_brake_rate", 0.01, 100.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
                raise VehcanError(f"BrakeGainConfig.{name} = {value!r} is outside {lo}..{hi}")


class BrakeGain:
    """The brake gain's scale s (true / spec) and its variance; prior 1 +- ``tolerance``."""

    def __init__(self, *, tolerance: float, accel_var: float, loaded_radius: float,
                 drag_area: float, air_density: float, period: float = 0.01,
                 config: BrakeGainConfig = BrakeGainConfig()) -> None:
        self.config = config
        self.scale = 1.0
        self.var = self._prior_var = max(tolerance, 1e-6) ** 2
        self._accel_var = accel_var
        self._r = loaded_radius
        self._half_rho_cda = 0.5 * air_density * drag_area
        self._q = config.drift_per_s ** 2 * period
        self._n_corr = max(config.correlation_s / period, 1.0)
        self._period = period
        self._braking_s = 0.0
        self._last_b = 0.0
        self.updates = 0

    @property
    def std(self) -> float:
        return math.sqrt(self.var)

    def step(self, *, forces, cos_delta, brake, mass: float, mass_std: float,
             mass_converged: bool, ax: float, ay: float, speed: float, ok: bool) -> None:
        """One sample: ``forces`` (4,) N the wheel forces at the current scale, ``cos_delta``
        (front left, front right), ``brake`` (4,) N m the brakes' torques at the spec's gain,
        the mass (kg) with its 1-sigma and converged flag, the road-frame specific forces ax,
        ay (m/s^2), the speed (m/s); ``ok``: every one of them valid."""
        self.var = min(self.var + self._q, self._prior_var)   # never less known than the spec
        c = self.config
        b_force = sum(brake) / self._r
        last, self._last_b = self._last_b, b_force
        steady = (math.isfinite(b_force) and b_force >= c.min_brake_force
                  and abs(b_force - last) <= c.max_brake_rate * self._period * b_force)
        self._braking_s = self._braking_s + self._period if steady else 0.0
        if not (ok and mass_converged and abs(ay) <= c.max_ay and self._braking_s >= c.settle_s):
            return
        contact = (forces[0] * cos_delta[0] + forces[1] * cos_delta[1] + forces[2] + forces[3])
        residual = contact - mass * ax - self._half_rho_cda * speed * abs(speed)
        if not math.isfinite(residual):
            return
        z = self.scale + residual / b_force
        r = ((mass * mass * self._accel_var + ax * ax * mass_std * mass_std) / (b_force * b_force)
             + c.model_error ** 2) * self._n_corr
        gain = self.var / (self.var + r)
        new = self.scale + gain * (z - self.scale)
        if abs(new - 1.0) > c.max_scale_error:
            return                      # not a brake gain: a wrong pressure signal or spec
        self.scale = new
        # what does not average out over a braking: the mass's error, one for one in the scale
        self.var = max(self.var * (1.0 - gain), (mass_std / mass) ** 2)
        self.updates += 1


class FrictionBrakes:
    """What the strategy does about friction brakes known as a pressure: the wheel torques at
    the learnt gain (`corrected`), no mass learning while they brake by more than 1 % of
    m g R_l in all (``braking``: their torque is as uncertain as the gain, and 10 % of the brake
    force is 10 % of the mass), and the gain learnt from the force balance (`BrakeGain`)."""

    def __init__(self, gain: BrakeGain, *, mass_nominal: float, gravity: float,
                 loaded_radius: float) -> None:
        self.gain = gain
        self._floor = 0.01 * mass_nominal * gravity * loaded_radius

    @classmethod
    def for_vehicle(cls, vehicle, sensors, drivetrain, *, air_density: float, gravity: float,
                    config: BrakeGainConfig) -> FrictionBrakes | None:
        """The brakes of a `VehicleConfig` with a `DrivetrainConfig` (None: in-wheel motors,
        whose torque is measured whole)."""
        if drivetrain.kind == "in_wheel":
            return None
        v = vehicle
        gain = BrakeGain(tolerance=drivetrain.brake_gain_tolerance, accel_var=sensors.accel_var,
                         loaded_radius=v.wheel_radius_loaded, drag_area=v.drag_area,
                         air_density=air_density, config=config)
        return cls(gain, mass_nominal=v.mass_nominal, gravity=gravity,
                   loaded_radius=v.wheel_radius_loaded)

    def learn(self, forces, cos_delta, brake, mass, body, speed: float, ok: bool) -> None:
        """`BrakeGain.step` with the mass estimator ``mass`` (what the data taught it,
        `MassEstimator.learnt`) and the `BodyAngles` ``body``."""
        std, converged = mass.learnt()
        self.gain.step(forces=forces, cos_delta=cos_delta, brake=brake, mass=mass.mass,
                       mass_std=std, mass_converged=converged, ax=body.ax_road, ay=body.ay_road,
                       speed=speed, ok=ok)

    def corrected(self, torque, brake) -> tuple:
        """The wheel torques (composed at the spec's brake gain) at the learnt one."""
        extra = self.gain.scale - 1.0
        if extra == 0.0 or not any(brake):
            return tuple(torque)
        return tuple(t - extra * b for t, b in zip(torque, brake))

    def braking(self, brake) -> bool:
        """The brakes act by more than the floor (either way round: reversing too)."""
        return sum(abs(b) for b in brake) > self._floor
