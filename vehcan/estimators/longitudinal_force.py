"""Longitudinal tyre force per wheel from the wheel's rotational dynamics (Figure 1, first module).

Model (per wheel):  I dw/dt = T - r Fx,   Fx a random walk.
Observer (Cho et al. 2010, as used by Rezaeian et al. 2015):

    dw_hat/dt  = (T - r Fx_hat) / I + L1 e
    dFx_hat/dt = -gamma e,                    e = w - w_hat

With V = e^2 / 2 + r / (2 I gamma) * Fx_err^2 the cross terms cancel and dV/dt = -L1 e^2 <= 0, for
any L1, gamma > 0: the observer is Lyapunov stable without a tyre model. The error dynamics are
s^2 + L1 s + gamma r / I, so a natural frequency w_n and damping zeta give
L1 = 2 zeta w_n and gamma = w_n^2 I / r. Only measured torque and wheel speed enter; the wheel speed
is never differentiated.

Discretisation: the observer is fast relative to the 100 Hz sampling (w_n dt ~ 0.63), so holding
T and w constant over a sample (at either end or at the mean) biases the estimate by ~I dw/dt / r
times a first-order term: 5 N at 50 rad/s^2. The observer is therefore advanced with an exact
first-order hold (T and w linear between samples, as they are to within the sample), which is
exact for ramps and stable for any w_n dt.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import VehcanError


@dataclass(frozen=True, kw_only=True)
class ForceObserverConfig:
    """Tuning of the observer.

    Bandwidth: the force has steps wherever the motor torque steps (launch, brake onset), and the
    observer's lag is the whole error there, so w_n is set as high as the sampling and the wheel-
    speed noise allow: 20 Hz is 0.4 x Nyquist at 100 Hz (the first-order-hold discretisation is
    exact, so no stability margin is lost), and with 0.01 rad/s wheel-speed noise plus 2 N m torque
    noise the offline NRMS moves by < 0.05 points. zeta = 1: no overshoot on torque steps."""

    natural_frequency_hz: float = 20.0   # Hz
    damping_ratio: float = 1.0           # 1

    def __post_init__(self) -> None:
        if not (0.1 <= self.natural_frequency_hz <= 40.0):
            raise VehcanError(f"natural_frequency_hz = {self.natural_frequency_hz} is outside 0.1..40 Hz")
        if not (0.3 <= self.damping_ratio <= 3.0):
            raise VehcanError(f"damping_ratio = {self.damping_ratio} is outside 0.3..3")


class LongitudinalForceObserver:
    """Four independent wheel observers. Arrays are (4,), order FL FR RL RR.

    Parameters
    ----------
    wheel_radius : m, the lever arm of the tyre force on the wheel
    wheel_inertia : kg m^2, spin inertia of wheel + motor rotor
    """

    def __init__(self, *, wheel_radius: float, wheel_inertia: float,
                 config: ForceObserverConfig = ForceObserverConfig()) -> None:
        if not (wheel_radius > 0 and wheel_inertia > 0):
            raise VehcanError("wheel_radius and wheel_inertia must be positive")
        self.radius = float(wheel_radius)
        self.inertia = float(wheel_inertia)
        self.config = config
        wn = 2.0 * math.pi * config.natural_frequency_hz
        self.l1 = 2.0 * config.damping_ratio * wn
        self.gamma = wn * wn * self.inertia / self.radius
        self.omega_hat = np.zeros(4)
        self.force = np.zeros(4)         # N
        self.valid = np.zeros(4, dtype=bool)
        self.resets = 0
        self._cache_dt = -1.0
        self._phi = np.eye(2)
        self._last_torque = np.full(4, np.nan)
        self._last_omega = np.full(4, np.nan)

    def reset(self) -> None:
        self.omega_hat[:] = 0.0
        self.force[:] = 0.0
        self.valid[:] = False
        self.resets += 1

    def _discretise(self, dt: float) -> None:
        """Exact first-order-hold discretisation of z = [w_hat, Fx_hat] with inputs u = [T, w]:
        z1 = Phi z0 + G0 u0 + G1 (u1 - u0), from one matrix exponential."""
        from scipy.linalg import expm

        a = np.array([[-self.l1, -self.radius / self.inertia], [self.gamma, 0.0]])
        b = np.array([[1.0 / self.inertia, self.l1], [0.0, -self.gamma]])
        m = np.zeros((6, 6))
        m[:2, :2] = a * dt
        m[:2, 2:4] = b * dt
        m[2:4, 4:6] = np.eye(2)
        e = expm(m)
        self._phi = e[:2, :2]
        self._g0 = e[:2, 2:4]
        self._g1 = e[:2, 4:6]
        self._cache_dt = dt

    def step(self, torque: np.ndarray, omega: np.ndarray, dt: float,
             valid: np.ndarray | None = None) -> np.ndarray:
        """Advance one sample. ``torque`` N m, ``omega`` rad/s, ``dt`` s; returns Fx_hat (4,) N.

        A wheel whose inputs are missing or non-finite holds its estimate and is flagged invalid;
        when its inputs return it restarts from the measured speed (a fresh, converging estimate).
        """
        if not (0.0 < dt <= 0.1):
            dt = min(max(dt, 1e-4), 0.1)
        if dt != self._cache_dt:
            self._discretise(dt)
        torque = np.asarray(torque, float)
        omega = np.asarray(omega, float)
        ok = np.isfinite(torque) & np.isfinite(omega)
        if valid is not None:
            ok &= np.asarray(valid, bool)
        for i in range(4):
            if not ok[i]:
                self.valid[i] = False
                continue
            if not self.valid[i]:
                # (re)start: no previous sample to average with, begin at the measured speed
                self.omega_hat[i] = omega[i]
                self._last_omega[i] = omega[i]
                self._last_torque[i] = torque[i]
            u0 = (self._last_torque[i], self._last_omega[i])
            du = (torque[i] - u0[0], omega[i] - u0[1])
            self._last_torque[i], self._last_omega[i] = torque[i], omega[i]
            z0, z1 = self.omega_hat[i], self.force[i]
            g0, g1, ph = self._g0, self._g1, self._phi
            w_new = (ph[0, 0] * z0 + ph[0, 1] * z1 + g0[0, 0] * u0[0] + g0[0, 1] * u0[1]
                     + g1[0, 0] * du[0] + g1[0, 1] * du[1])
            f_new = (ph[1, 0] * z0 + ph[1, 1] * z1 + g0[1, 0] * u0[0] + g0[1, 1] * u0[1]
                     + g1[1, 0] * du[0] + g1[1, 1] * du[1])
            if math.isfinite(w_new) and math.isfinite(f_new):
                self.omega_hat[i], self.force[i] = w_new, f_new
                self.valid[i] = True
            else:  # cannot happen with finite inputs, but never let a NaN into the state
                self.omega_hat[i], self.force[i], self.valid[i] = omega[i], 0.0, False
                self.resets += 1
        return self.force.copy()

    def wheel_acceleration(self) -> np.ndarray:
        """The observer's wheel acceleration, rad/s^2: dw_hat/dt = (T - r Fx_hat)/I + L1 (w - w_hat)
        at the last sample. It follows the measured speed (the correction term removes the lag of
        Fx_hat after a torque change) without differentiating it; the slip filter's eq. 3 uses it."""
        return ((self._last_torque - self.radius * self.force) / self.inertia
                + self.l1 * (self._last_omega - self.omega_hat))
