"""Longitudinal velocity of the CG from the wheel speeds (paper section 2.2). Two estimates:

Baseline (Rezaeian et al. 2015): each wheel-centre speed w_i r is resolved along the car's x axis and
moved to the CG with the measured yaw rate r_z. With ISO axes (y left) a wheel at lateral position
y_i has v_cx,i = u - r_z y_i, so

    front:  u_i = w_i r cos(delta_i) + r_z y_i        rear:  u_i = w_i r + r_z y_i
    y_i = +t/2 for left wheels, -t/2 for right wheels.

The ``u_i`` are averaged. A wheel whose circumferential acceleration |w_dot r| is implausible is
dropped: either beyond ``max_wheel_accel`` absolutely (no tyre on a road accelerates a car much
beyond 1 g, so more means the wheel is spinning up or locking), or more than
``max_accel_deviation`` from the median of the usable wheels (one wheel spinning up while the
others follow the car; the median, unlike the mean, is not pulled along by that wheel). If every
wheel is dropped the last value is held, and published as valid for at most ``hold_time``.

Slip-aware (the paper's): eq. 2 inverted gives each wheel's ground speed v_i = w_i r / (1 + lambda_i)
from the slip filter's estimate, moved to the CG the same way and averaged. Wheels whose slip is
not valid fall back to their baseline term (and the baseline's drop rule). Every wheel gets the same
weight: the step does not receive the slip filter's standard deviations, and the filter's validity
flag already withholds poorly converged wheels.

The per-sample arithmetic is one kernel (`_velocity_step`, plain Python or compiled,
`vehcan.filters.jit`).

The yaw transfer neglects the lateral velocity component along a steered wheel's heading
(v_cy sin delta): it is exact in a kinematic (zero slip angle) turn and second order otherwise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import VehcanError
from ..filters.jit import helper, kernel

_G = 9.80665  # m/s^2


def _check(owner: str, name: str, value: float, lo: float, hi: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (lo <= value <= hi):
        raise VehcanError(f"{owner}.{name} = {value!r} is outside {lo}..{hi}")


@dataclass(frozen=True, kw_only=True)
class VelocityGeometry:
    """Vehicle geometry used to move wheel speeds to the CG."""

    track_front: float   # m, distance between front wheel centres
    track_rear: float    # m, distance between rear wheel centres
    wheel_radius: float  # m, dynamic rolling radius r of eq. 2

    def __post_init__(self) -> None:
        _check("VelocityGeometry", "track_front", self.track_front, 0.3, 5.0)
        _check("VelocityGeometry", "track_rear", self.track_rear, 0.3, 5.0)
        _check("VelocityGeometry", "wheel_radius", self.wheel_radius, 0.05, 2.0)


@dataclass(frozen=True, kw_only=True)
class VelocityConfig:
    """Tuning of both velocity estimates."""

    max_wheel_accel: float = 1.2 * _G     # m/s^2, drop a wheel with |w_dot r| above this
    max_accel_deviation: float = 2.5      # m/s^2, drop a wheel this far from the median w_dot r
    hold_time: float = 0.5                # s, a held value (all wheels dropped) stays valid this long
    max_slip: float = 0.3                 # 1, a slip estimate beyond this is not used for correction

    def __post_init__(self) -> None:
        _check("VelocityConfig", "max_wheel_accel", self.max_wheel_accel, 0.5, 100.0)
        _check("VelocityConfig", "max_accel_deviation", self.max_accel_deviation, 0.1, 100.0)
        _check("VelocityConfig", "hold_time", self.hold_time, 0.0, 10.0)
        _check("VelocityConfig", "max_slip", self.max_slip, 0.01, 0.9)


class VelocityEstimator:
    """Baseline and slip-aware longitudinal CG velocity. Arrays (4,), order FL FR RL RR.

    Parameters
    ----------
    geometry : tracks and rolling radius, see `VelocityGeometry`
    config : tuning, see `VelocityConfig`
    """

    @classmethod
    def for_vehicle(cls, vehicle, sensors, config: VelocityConfig) -> VelocityEstimator:
        """The estimator of a `VehicleConfig` (its tracks and dynamic radius)."""
        return cls(geometry=VelocityGeometry(track_front=vehicle.track_front,
                                             track_rear=vehicle.track_rear,
                                             wheel_radius=vehicle.wheel_radius_dynamic),
                   config=config)

    def __init__(self, *, geometry: VelocityGeometry,
                 config: VelocityConfig = VelocityConfig()) -> None:
        if not isinstance(geometry, VelocityGeometry):
            raise VehcanError("geometry must be a VelocityGeometry")
        self.geometry = geometry
        self.config = config
        g, c = geometry, config
        # kernel constants: r, y (4,) lateral wheel positions (m), the drop rule, hold time, max slip
        self._prm = (float(g.wheel_radius),
                     (g.track_front / 2, -g.track_front / 2, g.track_rear / 2, -g.track_rear / 2),
                     float(c.max_wheel_accel), float(c.max_accel_deviation), float(c.hold_time),
                     float(c.max_slip))
        # last good value (m/s; 0 before the first estimate, flagged invalid, never NaN) and the
        # time it has been held (s), baseline then slip-aware
        self._hold = (0.0, math.inf, 0.0, math.inf)
        self._used = ((False,) * 4, (False,) * 4)
        self._kernel = kernel(_velocity_step)

    @property
    def used_baseline(self) -> np.ndarray:
        """(4,) bool, the wheels in the last baseline average."""
        return np.array(self._used[0], dtype=bool)

    @property
    def used_slip(self) -> np.ndarray:
        """(4,) bool, the wheels corrected by their slip estimate in the last sample."""
        return np.array(self._used[1], dtype=bool)

    def step(self, omega: np.ndarray, omega_dot: np.ndarray, yaw_rate: float,
             delta_front: np.ndarray, slip: np.ndarray, slip_valid: np.ndarray,
             omega_valid: np.ndarray, dt: float) -> tuple[float, bool, float, bool]:
        """One sample of both estimates.

        Arrays or lists. omega (4,) rad/s; omega_dot (4,) rad/s^2 (model-based, from the force observer);
        yaw_rate rad/s (+ left); delta_front (2,) rad road-wheel angles FL, FR (+ left);
        slip (4,) 1 and slip_valid (4,) bool from `SlipEstimator`; omega_valid (4,) bool; dt s.

        Returns (vx, vx_valid, vx_baseline, vx_baseline_valid), m/s. Never raises on data and never
        returns NaN: with no usable wheel the last value is held (0 before the first estimate).
        The arithmetic is the kernel `_velocity_step`.
        """
        try:
            w = _floats(omega, float, 4)
            wd = _floats(omega_dot, float, 4)
            lam = _floats(slip, float, 4)
            lam_ok = _floats(slip_valid, bool, 4)
            w_ok = _floats(omega_valid, bool, 4)
            delta = _floats(delta_front, float, 2)
            rz, dt = float(yaw_rate), float(dt)
        except (TypeError, ValueError):   # malformed input is bad data: hold both estimates
            w = wd = lam = (0.0,) * 4
            lam_ok = w_ok = (False,) * 4
            delta, rz, dt = (0.0, 0.0), math.nan, math.nan
        return self.step_values(w, wd, rz, delta, lam, lam_ok, w_ok, dt)

    def step_values(self, omega: tuple[float, ...], omega_dot: tuple[float, ...], yaw_rate: float,
                    delta_front: tuple[float, float], slip: tuple[float, ...],
                    slip_valid: tuple[bool, ...], omega_valid: tuple[bool, ...], dt: float
                    ) -> tuple[float, bool, float, bool]:
        """`step` on tuples of Python floats / bools (four, two for ``delta_front``) and floats,
        already checked by the caller (the strategy's path: no arrays)."""
        vx, vx_ok, vb, vb_ok, self._hold, keep, corrected = self._kernel(
            self._prm, self._hold, omega, omega_dot, yaw_rate, delta_front, slip, slip_valid,
            omega_valid, dt)
        self._used = (keep, corrected)
        return vx, vx_ok, vb, vb_ok


def _floats(values, kind: type, n: int) -> tuple:
    """``values`` as a tuple of n Python floats (or bools): np.asarray(values, kind).reshape(n),
    listed; a list of n is converted element by element (the same values, without the array)."""
    if type(values) is list and len(values) == n:
        return tuple(map(kind, values))
    return tuple(np.asarray(values, kind).reshape(n).tolist())


def _fsum_port(values):   # no annotations: numba compares them with its typing stub
    """math.fsum of finite values: Shewchuk's exact partials, then the correctly rounded sum
    (round-half-even across the partials), as CPython computes it; the compiled kernels' fsum."""
    partials = [0.0] * 0
    for x in values:
        i = 0
        for y in partials[:]:
            if abs(x) < abs(y):
                x, y = y, x
            hi = x + y
            lo = y - (hi - x)
            if lo != 0.0:
                partials[i] = lo
                i += 1
            x = hi
        del partials[i:]
        partials.append(x)
    n = len(partials)
    if n == 0:
        return 0.0
    n -= 1
    hi = partials[n]
    lo = 0.0
    while n > 0:
        x = hi
        n -= 1
        y = partials[n]
        hi = x + y
        yr = hi - x
        lo = y - yr
        if lo != 0.0:
            break
    if n > 0 and ((lo < 0.0 and partials[n - 1] < 0.0) or (lo > 0.0 and partials[n - 1] > 0.0)):
        y = lo * 2.0
        x = hi + y
        yr = x - hi
        if y == yr:
            hi = x
    return hi


@helper
def _hold_update(value: float, age: float, terms: list, dt: float, hold_time: float
                 ) -> tuple[float, bool, float, float]:
    """Mean of the terms if there are any (and it is finite), else the held value, valid while it
    has been held no longer than hold_time. Returns (estimate, valid, new value, new age)."""
    if len(terms):
        mean = _exact_sum(terms) / len(terms)
        if math.isfinite(mean):
            return mean, True, mean, 0.0
    age += dt
    return value, age <= hold_time, value, age


def _velocity_step(prm, hold, w, wd, rz, delta, lam, lam_ok, w_ok, dt):
    """Both estimates of `VelocityEstimator.step` (a kernel, `vehcan.filters.jit`); per-wheel
    tuples of 4 in. Returns (vx, vx_ok, vx_baseline, vx_baseline_ok, hold state (4,), wheels in
    the baseline (4,), wheels corrected by their slip (4,))."""
    r, y, max_acc, max_dev, hold_time, max_slip = prm
    isfinite = math.isfinite
    # A hold with unknown elapsed time is treated as expired rather than as fresh.
    dt = dt if (isfinite(dt) and dt >= 0.0) else math.inf
    # Heading factor per wheel (cos delta at the front, 1 at the rear). Per-wheel expressions are
    # written out for the four wheels: loops over four cost more than their arithmetic here.
    if isfinite(delta[0]) and isfinite(delta[1]):
        c0, c1 = math.cos(delta[0]), math.cos(delta[1])
    else:
        c0 = c1 = math.nan
    rz_ok = isfinite(rz)
    u0 = w_ok[0] and isfinite(w[0]) and isfinite(c0) and rz_ok
    u1 = w_ok[1] and isfinite(w[1]) and isfinite(c1) and rz_ok
    u2 = w_ok[2] and isfinite(w[2]) and rz_ok
    u3 = w_ok[3] and isfinite(w[3]) and rz_ok

    # The baseline's drop rule on circumferential acceleration w_dot r (paper section 2.2): the
    # median of at most four values on a sorted list (the mean of the middle two for an even
    # count, as np.median).
    a0, a1, a2, a3 = wd[0] * r, wd[1] * r, wd[2] * r, wd[3] * r
    k0 = u0 and isfinite(a0) and abs(a0) <= max_acc
    k1 = u1 and isfinite(a1) and abs(a1) <= max_acc
    k2 = u2 and isfinite(a2) and abs(a2) <= max_acc
    k3 = u3 and isfinite(a3) and abs(a3) <= max_acc
    kept = [0.0] * 0
    if k0:
        kept.append(a0)
    if k1:
        kept.append(a1)
    if k2:
        kept.append(a2)
    if k3:
        kept.append(a3)
    kept.sort()
    n = len(kept)
    if n:
        median = kept[n // 2] if n % 2 else (kept[n // 2 - 1] + kept[n // 2]) / 2.0
        k0 = k0 and abs(a0 - median) <= max_dev
        k1 = k1 and abs(a1 - median) <= max_dev
        k2 = k2 and abs(a2 - median) <= max_dev
        k3 = k3 and abs(a3 - median) <= max_dev

    # Baseline: u_i = w_i r cos(delta_i) + r_z y_i over the wheels that pass the drop rule.
    b0 = w[0] * r * c0 + rz * y[0]
    b1 = w[1] * r * c1 + rz * y[1]
    b2 = w[2] * r * 1.0 + rz * y[2]
    b3 = w[3] * r * 1.0 + rz * y[3]
    terms = [0.0] * 0
    if k0:
        terms.append(b0)
    if k1:
        terms.append(b1)
    if k2:
        terms.append(b2)
    if k3:
        terms.append(b3)
    vb, vb_ok, b_value, b_age = _hold_update(hold[0], hold[1], terms, dt, hold_time)

    # Slip-aware: ground speed w_i r / (1 + lambda_i) (eq. 2), else the wheel's baseline term.
    s0 = u0 and lam_ok[0] and isfinite(lam[0]) and abs(lam[0]) <= max_slip
    s1 = u1 and lam_ok[1] and isfinite(lam[1]) and abs(lam[1]) <= max_slip
    s2 = u2 and lam_ok[2] and isfinite(lam[2]) and abs(lam[2]) <= max_slip
    s3 = u3 and lam_ok[3] and isfinite(lam[3]) and abs(lam[3]) <= max_slip
    terms = [0.0] * 0
    if s0:
        terms.append(w[0] * r / (1.0 + lam[0]) * c0 + rz * y[0])
    elif k0:
        terms.append(b0)
    if s1:
        terms.append(w[1] * r / (1.0 + lam[1]) * c1 + rz * y[1])
    elif k1:
        terms.append(b1)
    if s2:
        terms.append(w[2] * r / (1.0 + lam[2]) * 1.0 + rz * y[2])
    elif k2:
        terms.append(b2)
    if s3:
        terms.append(w[3] * r / (1.0 + lam[3]) * 1.0 + rz * y[3])
    elif k3:
        terms.append(b3)
    vx, vx_ok, s_value, s_age = _hold_update(hold[2], hold[3], terms, dt, hold_time)
    return vx, vx_ok, vb, vb_ok, (b_value, b_age, s_value, s_age), (k0, k1, k2, k3), (s0, s1, s2, s3)


def _exact_sum(values: list) -> float:
    """math.fsum (Python); compiled kernels use `_fsum_port`, the same correctly rounded sum."""
    return math.fsum(values)


helper(_exact_sum, compiled=_fsum_port)
