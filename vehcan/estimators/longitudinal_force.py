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
exact for ramps and stable for any w_n dt. The four wheels' step is a numba kernel (`_observe`,
the same operations as the Python it replaced, bit for bit).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import VehcanError
from ..filters.jit import njit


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
        self._cache: dict[float, tuple] = {}
        self._phi = np.eye(2)
        self._last_torque = np.full(4, np.nan)
        self._last_omega = np.full(4, np.nan)
        self._t_in, self._w_in = np.zeros(4), np.zeros(4)      # input buffers of the kernel
        self._ok = np.ones(4, dtype=bool)

    def reset(self) -> None:
        self.omega_hat[:] = 0.0
        self.force[:] = 0.0
        self.valid[:] = False
        self.resets += 1

    def _discretise(self, dt: float) -> None:
        """Exact first-order-hold discretisation of z = [w_hat, Fx_hat] with inputs u = [T, w]:
        z1 = Phi z0 + G0 u0 + G1 (u1 - u0), from one matrix exponential (cached per exact dt:
        sample-time jitter gives a handful of distinct values)."""
        from scipy.linalg import expm

        cached = self._cache.get(dt)
        if cached is not None:
            self._phi, self._g0, self._g1 = cached
            self._cache_dt = dt
            return

        a = np.array([[-self.l1, -self.radius / self.inertia], [self.gamma, 0.0]])
        b = np.array([[1.0 / self.inertia, self.l1], [0.0, -self.gamma]])
        m = np.zeros((6, 6))
        m[:2, :2] = a * dt
        m[:2, 2:4] = b * dt
        m[2:4, 4:6] = np.eye(2)
        e = expm(m)
        self._phi = np.ascontiguousarray(e[:2, :2])
        self._g0 = np.ascontiguousarray(e[:2, 2:4])
        self._g1 = np.ascontiguousarray(e[:2, 4:6])
        if len(self._cache) >= 32:
            self._cache.clear()
        self._cache[dt] = (self._phi, self._g0, self._g1)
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
        t_in, w_in, ok = self._t_in, self._w_in, self._ok
        t_in[:] = torque
        w_in[:] = omega
        if valid is None:
            ok[:] = True
        else:
            ok[:] = valid
        self.resets += _observe(self._phi, self._g0, self._g1, t_in, w_in, ok, self.omega_hat,
                                self.force, self.valid, self._last_torque, self._last_omega)
        return self.force.copy()

    def wheel_acceleration(self) -> np.ndarray:
        """The observer's wheel acceleration, rad/s^2: dw_hat/dt = (T - r Fx_hat)/I + L1 (w - w_hat)
        at the last sample. It follows the measured speed (the correction term removes the lag of
        Fx_hat after a torque change) without differentiating it; the slip filter's eq. 3 uses it."""
        return ((self._last_torque - self.radius * self.force) / self.inertia
                + self.l1 * (self._last_omega - self.omega_hat))

    def wheel_acceleration_list(self) -> list[float]:
        """`wheel_acceleration` as a list of four floats (the same operations, per wheel)."""
        r, inertia, l1 = self.radius, self.inertia, self.l1
        return [(t - r * f) / inertia + l1 * (w - wh) for t, f, w, wh in
                zip(self._last_torque.tolist(), self.force.tolist(), self._last_omega.tolist(),
                    self.omega_hat.tolist())]


@njit
def _observe(phi, g0, g1, t_in, w_in, ok, w_hat, force, flag, last_t, last_w) -> int:
    """The four wheels' observer step z1 = Phi z0 + G0 u0 + G1 (u1 - u0) on the state arrays (in
    place); returns the count of resets (a non-finite step, impossible with finite inputs)."""
    p00, p01, p10, p11 = phi[0, 0], phi[0, 1], phi[1, 0], phi[1, 1]
    a00, a01, a10, a11 = g0[0, 0], g0[0, 1], g0[1, 0], g0[1, 1]
    b00, b01, b10, b11 = g1[0, 0], g1[0, 1], g1[1, 0], g1[1, 1]
    resets = 0
    for i in range(4):
        t_i, w_i = t_in[i], w_in[i]
        if not (ok[i] and math.isfinite(t_i) and math.isfinite(w_i)):
            flag[i] = False
            continue
        if not flag[i]:
            # (re)start: no previous sample to average with, begin at the measured speed
            w_hat[i] = w_i
            last_w[i] = w_i
            last_t[i] = t_i
        u0, u1 = last_t[i], last_w[i]
        du0, du1 = t_i - u0, w_i - u1
        last_t[i], last_w[i] = t_i, w_i
        z0, z1 = w_hat[i], force[i]
        w_new = p00 * z0 + p01 * z1 + a00 * u0 + a01 * u1 + b00 * du0 + b01 * du1
        f_new = p10 * z0 + p11 * z1 + a10 * u0 + a11 * u1 + b10 * du0 + b11 * du1
        if math.isfinite(w_new) and math.isfinite(f_new):
            w_hat[i], force[i] = w_new, f_new
            flag[i] = True
        else:  # cannot happen with finite inputs, but never let a NaN into the state
            w_hat[i], force[i], flag[i] = w_i, 0.0, False
            resets += 1
    return resets
