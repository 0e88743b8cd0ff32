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
exact for ramps and stable for any w_n dt. The four wheels' step is a kernel (`_observe`, plain
Python or compiled, `vehcan.filters.jit`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import VehcanError
from ..filters.jit import helper, kernel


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

    @classmethod
    def for_vehicle(cls, vehicle, sensors, config: ForceObserverConfig) -> LongitudinalForceObserver:
        """The observer of a `VehicleConfig`'s wheels (its loaded radius and wheel inertia)."""
        return cls(wheel_radius=vehicle.wheel_radius_loaded, wheel_inertia=vehicle.wheel_inertia,
                   config=config)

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
        # state per wheel (tuples of 4 floats / bools, see `_observe`; arrays via the properties)
        self._w_hat = (0.0, 0.0, 0.0, 0.0)            # rad/s
        self._force = (0.0, 0.0, 0.0, 0.0)            # N
        self._valid = (False, False, False, False)
        self._last_t = (math.nan,) * 4                 # N m, the last sample's torque
        self._last_w = (math.nan,) * 4                 # rad/s, the last sample's speed
        self.resets = 0
        self._cache_dt = -1.0
        self._cache: dict[float, tuple] = {}
        self._phi = np.eye(2)
        self._coef = ()                                # Phi, G0, G1 as a flat tuple of floats
        self._kernel = kernel(_observe)

    @property
    def omega_hat(self) -> np.ndarray:
        """(4,) rad/s, the observers' wheel speeds."""
        return np.array(self._w_hat)

    @property
    def force(self) -> np.ndarray:
        """(4,) N, the estimates (a copy)."""
        return np.array(self._force)

    @property
    def valid(self) -> np.ndarray:
        """(4,) bool, per wheel."""
        return np.array(self._valid, dtype=bool)

    @property
    def valid_values(self) -> tuple[bool, bool, bool, bool]:
        """`valid` as a tuple of four bools (no array)."""
        return self._valid

    def reset(self) -> None:
        self._w_hat = self._force = (0.0, 0.0, 0.0, 0.0)
        self._valid = (False, False, False, False)
        self.resets += 1

    def _discretise(self, dt: float) -> None:
        """Exact first-order-hold discretisation of z = [w_hat, Fx_hat] with inputs u = [T, w]:
        z1 = Phi z0 + G0 u0 + G1 (u1 - u0), from one matrix exponential (cached per exact dt:
        sample-time jitter gives a handful of distinct values)."""
        from scipy.linalg import expm

        cached = self._cache.get(dt)
        if cached is not None:
            self._phi, self._g0, self._g1, self._coef = cached
            self._cache_dt = dt
            return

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
        self._coef = tuple(np.concatenate([self._phi.ravel(), self._g0.ravel(),
                                           self._g1.ravel()]).tolist())
        if len(self._cache) >= 32:
            self._cache.clear()
        self._cache[dt] = (self._phi, self._g0, self._g1, self._coef)
        self._cache_dt = dt

    def step(self, torque: np.ndarray, omega: np.ndarray, dt: float,
             valid: np.ndarray | None = None) -> np.ndarray:
        """Advance one sample. ``torque`` N m, ``omega`` rad/s, ``dt`` s; returns Fx_hat (4,) N.

        A wheel whose inputs are missing or non-finite holds its estimate and is flagged invalid;
        when its inputs return it restarts from the measured speed (a fresh, converging estimate).
        """
        t_in = tuple(np.asarray(torque, float).tolist())
        w_in = tuple(np.asarray(omega, float).tolist())
        if len(t_in) != 4 or len(w_in) != 4:
            raise VehcanError("torque and omega must have 4 values (FL FR RL RR)")
        if valid is None:
            ok = (True, True, True, True)
        elif type(valid) is list and len(valid) == 4:
            ok = tuple(map(bool, valid))
        else:
            ok = tuple(np.asarray(valid, bool).reshape(4).tolist())
        return np.array(self.step_values(t_in, w_in, dt, ok))

    def step_values(self, torque: tuple[float, ...], omega: tuple[float, ...], dt: float,
                    valid: tuple[bool, ...]) -> tuple[float, float, float, float]:
        """`step` on tuples (or lists) of four Python floats / bools, already checked by the
        caller (the strategy's path: no arrays). Returns Fx_hat as a tuple of four floats, N."""
        if not (0.0 < dt <= 0.1):
            dt = min(max(dt, 1e-4), 0.1)
        # To the nanosecond: differences of sample times (index x 10 ms) carry float round-off of
        # up to ~1e-11 s, which would make a "new" dt (a matrix exponential) every few samples.
        dt = round(dt, 9)
        if dt != self._cache_dt:
            self._discretise(dt)
        (self._w_hat, self._force, self._valid, self._last_t, self._last_w,
         resets) = self._kernel(self._coef, tuple(torque), tuple(omega), tuple(valid),
                                self._w_hat, self._force, self._valid, self._last_t, self._last_w)
        self.resets += resets
        return self._force

    def wheel_acceleration(self) -> np.ndarray:
        """The observer's wheel acceleration, rad/s^2: dw_hat/dt = (T - r Fx_hat)/I + L1 (w - w_hat)
        at the last sample. It follows the measured speed (the correction term removes the lag of
        Fx_hat after a torque change) without differentiating it; the slip filter's eq. 3 uses it."""
        return np.array(self.wheel_acceleration_list())

    def wheel_acceleration_list(self) -> list[float]:
        """`wheel_acceleration` as a list of four floats (the same operations, per wheel)."""
        r, inertia, l1 = self.radius, self.inertia, self.l1
        return [(t - r * f) / inertia + l1 * (w - wh) for t, f, w, wh in
                zip(self._last_t, self._force, self._last_w, self._w_hat)]



class TyreForceAtLoad:
    """The observer's tyre moment about the wheel centre as a force at the tyre's current load.

    The observer runs with the nominal loaded radius R_l; its output times R_l is the tyre's
    moment about the wheel centre. That moment is the longitudinal force through the radius at the
    current load, r = r_0 - F_z / k_z (unloaded radius less the tyre's deflection), plus the
    rolling-resistance moment the wheel also feels, c_rr r_0 F_z tanh(w / 2) (its sign follows the
    spin, smoothly through standstill):  F_x = (M - c_rr r_0 F_z tanh(w / 2)) / (r_0 - F_z / k_z).
    """

    @classmethod
    def for_vehicle(cls, vehicle) -> TyreForceAtLoad:
        """The conversion for a `VehicleConfig`'s tyres."""
        return cls(loaded_radius=vehicle.wheel_radius_loaded,
                   unloaded_radius=vehicle.tyre_unloaded_radius,
                   vertical_stiffness=vehicle.tyre_vertical_stiffness,
                   rolling_resistance=vehicle.rolling_resistance_coefficient)

    def __init__(self, *, loaded_radius: float, unloaded_radius: float,
                 vertical_stiffness: float, rolling_resistance: float) -> None:
        self.loaded_radius = loaded_radius
        self._r0, self._kz = unloaded_radius, vertical_stiffness
        self._crr_r0 = rolling_resistance * unloaded_radius

    def moments(self, forces: tuple) -> tuple[float, float, float, float]:
        """The observer's four forces (at R_l) as tyre moments, N m."""
        r_l = self.loaded_radius
        return (forces[0] * r_l, forces[1] * r_l, forces[2] * r_l, forces[3] * r_l)

    def forces(self, moment: tuple, loads: tuple, omega) -> tuple[float, float, float, float]:
        """Four tyre moments (N m), loads (N, >= 0) and wheel speeds (rad/s): the forces, N."""
        r0, kz, crr_r0, tanh = self._r0, self._kz, self._crr_r0, math.tanh
        f0, f1, f2, f3 = loads
        return ((moment[0] - crr_r0 * f0 * tanh(omega[0] / 2.0)) / (r0 - f0 / kz),
                (moment[1] - crr_r0 * f1 * tanh(omega[1] / 2.0)) / (r0 - f1 / kz),
                (moment[2] - crr_r0 * f2 * tanh(omega[2] / 2.0)) / (r0 - f2 / kz),
                (moment[3] - crr_r0 * f3 * tanh(omega[3] / 2.0)) / (r0 - f3 / kz))

@helper
def _observe_wheel(c: tuple, t_i: float, w_i: float, ok: bool, w_hat: float, force: float,
                   flag: bool, last_t: float, last_w: float
                   ) -> tuple[float, float, bool, float, float, int]:
    """One wheel: z1 = Phi z0 + G0 u0 + G1 (u1 - u0) with c = Phi, G0, G1 (2x2 each, row-major).
    Returns (w_hat, force, valid, last torque, last speed, resets)."""
    if not (ok and math.isfinite(t_i) and math.isfinite(w_i)):
        return w_hat, force, False, last_t, last_w, 0
    if not flag:
        # (re)start: no previous sample to average with, begin at the measured speed
        w_hat, last_w, last_t = w_i, w_i, t_i
    p00, p01, p10, p11, a00, a01, a10, a11, b00, b01, b10, b11 = c
    u0, u1 = last_t, last_w
    du0, du1 = t_i - u0, w_i - u1
    z0, z1 = w_hat, force
    w_new = p00 * z0 + p01 * z1 + a00 * u0 + a01 * u1 + b00 * du0 + b01 * du1
    f_new = p10 * z0 + p11 * z1 + a10 * u0 + a11 * u1 + b10 * du0 + b11 * du1
    if math.isfinite(w_new) and math.isfinite(f_new):
        return w_new, f_new, True, t_i, w_i, 0
    # cannot happen with finite inputs, but never let a NaN into the state
    return w_i, 0.0, False, t_i, w_i, 1


def _observe(c, t_in, w_in, ok, w_hat, force, flag, last_t, last_w):
    """The four wheels' observer step (a kernel, `vehcan.filters.jit`); tuples of 4 in and out,
    plus the count of resets."""
    a = _observe_wheel(c, t_in[0], w_in[0], ok[0], w_hat[0], force[0], flag[0], last_t[0], last_w[0])
    b = _observe_wheel(c, t_in[1], w_in[1], ok[1], w_hat[1], force[1], flag[1], last_t[1], last_w[1])
    d = _observe_wheel(c, t_in[2], w_in[2], ok[2], w_hat[2], force[2], flag[2], last_t[2], last_w[2])
    e = _observe_wheel(c, t_in[3], w_in[3], ok[3], w_hat[3], force[3], flag[3], last_t[3], last_w[3])
    return ((a[0], b[0], d[0], e[0]), (a[1], b[1], d[1], e[1]), (a[2], b[2], d[2], e[2]),
            (a[3], b[3], d[3], e[3]), (a[4], b[4], d[4], e[4]), a[5] + b[5] + d[5] + e[5])
