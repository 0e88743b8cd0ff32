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
        vx, vx_ok, vb, vb_ok, self._hold, keep, corrected = self._kernel(
            self._prm, self._hold, w, wd, rz, delta, lam, lam_ok, w_ok, dt)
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
    # Heading factor per wheel (cos delta at the front, 1 at the rear).
    if isfinite(delta[0]) and isfinite(delta[1]):
        cos_d = (math.cos(delta[0]), math.cos(delta[1]), 1.0, 1.0)
    else:
        cos_d = (math.nan, math.nan, 1.0, 1.0)
    rz_ok = isfinite(rz)
    usable = [w_ok[i] and isfinite(w[i]) and isfinite(cos_d[i]) and rz_ok for i in range(4)]

    # The baseline's drop rule on circumferential acceleration w_dot r (paper section 2.2): the
    # median of at most four values on a sorted list (the mean of the middle two for an even
    # count, as np.median).
    acc = [wd[i] * r for i in range(4)]
    keep = [usable[i] and isfinite(acc[i]) and abs(acc[i]) <= max_acc for i in range(4)]
    kept = sorted([acc[i] for i in range(4) if keep[i]])
    n = len(kept)
    if n:
        median = kept[n // 2] if n % 2 else (kept[n // 2 - 1] + kept[n // 2]) / 2.0
        keep = [keep[i] and abs(acc[i] - median) <= max_dev for i in range(4)]

    # Baseline: u_i = w_i r cos(delta_i) + r_z y_i over the wheels that pass the drop rule.
    base = [w[i] * r * cos_d[i] + rz * y[i] for i in range(4)]
    terms = [base[i] for i in range(4) if keep[i]]
    vb, vb_ok, b_value, b_age = _hold_update(hold[0], hold[1], terms, dt, hold_time)

    # Slip-aware: ground speed w_i r / (1 + lambda_i) (eq. 2), else the wheel's baseline term.
    corrected = [usable[i] and lam_ok[i] and isfinite(lam[i]) and abs(lam[i]) <= max_slip
                 for i in range(4)]
    terms = [0.0] * 0
    for i in range(4):
        if corrected[i]:
            terms.append(w[i] * r / (1.0 + lam[i]) * cos_d[i] + rz * y[i])
        elif keep[i]:
            terms.append(base[i])
    vx, vx_ok, s_value, s_age = _hold_update(hold[2], hold[3], terms, dt, hold_time)
    return (vx, vx_ok, vb, vb_ok, (b_value, b_age, s_value, s_age),
            (keep[0], keep[1], keep[2], keep[3]),
            (corrected[0], corrected[1], corrected[2], corrected[3]))


def _exact_sum(values: list) -> float:
    """math.fsum (Python); compiled kernels use `_fsum_port`, the same correctly rounded sum."""
    return math.fsum(values)


helper(_exact_sum, compiled=_fsum_port)
