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
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..errors import VehcanError


@dataclass(frozen=True, kw_only=True)
class AngleObserverConfig:
    """Model-error moment (N m, 1-sigma, white over a sample) added to the accelerometer's share of Q.

    The 1-DOF model misses roll/lateral and pitch/heave coupling and the unsprung masses' dynamics:
    a few percent of the driving moment. 150 N m is ~2 % of the roll moment at 8 m/s^2.
    """

    model_moment_std: float = 150.0   # N m

    def __post_init__(self) -> None:
        if not (0.0 < self.model_moment_std < 1e5):
            raise VehcanError(f"model_moment_std = {self.model_moment_std} must be in (0, 1e5) N m")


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
        self.x = np.zeros(2)                       # [angle rad, rate rad/s]
        self.P = np.diag([1e-4, 1e-3])
        self.valid = False
        self.resets = 0
        self._dt = -1.0
        self._gain_used = math.nan
        self._accel = 0.0

    def _discretise(self, dt: float) -> None:
        a = np.array([[0.0, 1.0], [-self.stiffness / self.inertia, -self.damping / self.inertia]])
        m = np.zeros((3, 3))
        m[:2, :2] = a
        m[1, 2] = 1.0 / self.inertia                 # input: a moment, N m
        e = expm(m * dt)
        self.F = e[:2, :2]
        self.B = e[:2, 2]
        # Q: the moment noise (accelerometer noise through the gain, plus model error) held over dt
        moment_var = self.gain**2 * self.accel_var + self.config.model_moment_std**2
        self.Q = np.outer(self.B, self.B) * moment_var
        self._dt = dt
        self._gain_used = self.gain

    def reset(self) -> None:
        self.x[:] = 0.0
        self.P = np.diag([1e-4, 1e-3])
        self.valid = False
        self.resets += 1

    @property
    def acceleration(self) -> float:
        """Model angular acceleration at the current state and last input, rad/s^2."""
        return self._accel

    def step(self, accel: float, rate: float, dt: float, *, accel_ok: bool = True,
             rate_ok: bool = True) -> tuple[float, float, float]:
        """Advance one sample; returns (angle rad, rate rad/s, angle std rad)."""
        dt = min(max(dt, 1e-4), 0.1)
        if not (accel_ok and math.isfinite(accel)):
            self.valid = False        # without the driving input the model cannot run
            return self.x[0], self.x[1], math.sqrt(self.P[0, 0])
        if dt != self._dt or abs(self.gain - self._gain_used) > 1e-3 * abs(self._gain_used):
            self._discretise(dt)
        moment = self.gain * accel
        # 1. predict
        x = self.F @ self.x + self.B * moment
        P = self.F @ self.P @ self.F.T + self.Q
        # 2. update with the gyro rate, H = [0, 1]
        if rate_ok and math.isfinite(rate):
            s = P[1, 1] + self.gyro_var
            k = P[:, 1] / s
            x = x + k * (rate - x[1])
            P = P - np.outer(k, P[1, :])
        P = 0.5 * (P + P.T)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(P)) and P[0, 0] > 0 and P[1, 1] > 0):
            self.reset()
            return self.x[0], self.x[1], math.sqrt(self.P[0, 0])
        self.x, self.P = x, P
        self._accel = (moment - self.damping * x[1] - self.stiffness * x[0]) / self.inertia
        self.valid = True
        return x[0], x[1], math.sqrt(P[0, 0])
