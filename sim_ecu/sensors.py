"""Sensor models (paper eqs. 7-12), seeded.

gyro  = true body rate + N(0, gyro_var)                         (eqs. 7-9)
accel = true specific force at the IMU, body axes + N(0, accel_var)  (eqs. 10-12)
wheel speeds, motor torques and the steering-wheel angle are sampled as they are (the paper adds no
noise to them); their variances exist for robustness studies and default to 0.

Sign of a_z: we use the physical specific force, a_z = +9.81 m/s^2 at rest (ISO 8855, z up), as
an accelerometer on a real car reads. The paper's eq. 12 writes "- g cos(theta) cos(phi)", i.e. the
opposite sign of the gravity term; its eqs. 10-11 agree with ours.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import SimEcuError


@dataclass(frozen=True, kw_only=True)
class SensorNoise:
    """Noise variances (SI units squared). Defaults are the paper's (section 3)."""

    gyro_var: float = 0.01          # (rad/s)^2
    accel_var: float = 0.0003475    # (m/s^2)^2
    wheel_speed_var: float = 0.0    # (rad/s)^2
    torque_var: float = 0.0         # (N m)^2
    steer_var: float = 0.0          # rad^2, steering-wheel angle

    def __post_init__(self) -> None:
        for name in ("gyro_var", "accel_var", "wheel_speed_var", "torque_var", "steer_var"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise SimEcuError(f"sensor noise {name} = {value} must be a finite variance >= 0")


@dataclass(frozen=True)
class SensorReadings:
    """Readings at the samples; arrays of shape (n,) or (n, 4) for per-wheel signals."""

    gyro: np.ndarray          # (n, 3) rad/s: roll, pitch, yaw rate
    accel: np.ndarray         # (n, 3) m/s^2: specific force x, y, z
    wheel_speed: np.ndarray   # (n, 4) rad/s
    torque: np.ndarray        # (n, 4) N m
    steer_wheel_angle: np.ndarray  # (n,) rad


def measure(body_rates: np.ndarray, specific_force: np.ndarray, wheel_speed: np.ndarray,
            torque: np.ndarray, steer_wheel_angle: np.ndarray, *, seed: int,
            noise: SensorNoise = SensorNoise()) -> SensorReadings:
    """Apply the sensor models to truth arrays. One ``numpy.random.Generator`` per call, seeded."""
    rng = np.random.default_rng(seed)
    n = body_rates.shape[0]

    def noisy(values: np.ndarray, var: float) -> np.ndarray:
        if var == 0.0:
            return values.copy()
        return values + rng.normal(0.0, np.sqrt(var), size=values.shape)

    gyro = noisy(body_rates, noise.gyro_var)
    accel = noisy(specific_force, noise.accel_var)
    omega = noisy(wheel_speed, noise.wheel_speed_var)
    torque_m = noisy(torque, noise.torque_var)
    steer = noisy(steer_wheel_angle.reshape(n), noise.steer_var)
    return SensorReadings(gyro, accel, omega, torque_m, steer)
