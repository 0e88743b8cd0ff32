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

The per-sample arithmetic is one numba kernel (`vehcan.filters.jit`), the same operations in the
same order as the Python it replaced (~15 us a sample as CPython floats, ~2 us compiled).

The yaw transfer neglects the lateral velocity component along a steered wheel's heading
(v_cy sin delta): it is exact in a kinematic (zero slip angle) turn and second order otherwise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import VehcanError
from ..filters.jit import njit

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
        self._prm = np.array([g.wheel_radius, g.track_front / 2, -g.track_front / 2,
                              g.track_rear / 2, -g.track_rear / 2, c.max_wheel_accel,
                              c.max_accel_deviation, c.hold_time, c.max_slip])
        # last good value (m/s; 0 before the first estimate, flagged invalid, never NaN) and the
        # time it has been held (s), baseline then slip-aware
        self._hold = np.array([0.0, math.inf, 0.0, math.inf])
        self.used_baseline = np.zeros(4, dtype=bool)   # wheels in the last baseline average
        self.used_slip = np.zeros(4, dtype=bool)       # wheels corrected by their slip estimate
        self._w, self._wd, self._lam = np.zeros(4), np.zeros(4), np.zeros(4)   # input buffers
        self._lam_ok, self._w_ok = np.zeros(4, dtype=bool), np.zeros(4, dtype=bool)
        self._delta = np.zeros(2)

    def step(self, omega: np.ndarray, omega_dot: np.ndarray, yaw_rate: float,
             delta_front: np.ndarray, slip: np.ndarray, slip_valid: np.ndarray,
             omega_valid: np.ndarray, dt: float) -> tuple[float, bool, float, bool]:
        """One sample of both estimates.

        Arrays or lists. omega (4,) rad/s; omega_dot (4,) rad/s^2 (model-based, from the force observer);
        yaw_rate rad/s (+ left); delta_front (2,) rad road-wheel angles FL, FR (+ left);
        slip (4,) 1 and slip_valid (4,) bool from `SlipEstimator`; omega_valid (4,) bool; dt s.

        Returns (vx, vx_valid, vx_baseline, vx_baseline_valid), m/s. Never raises on data and never
        returns NaN: with no usable wheel the last value is held (0 before the first estimate).
        The arithmetic is `_step_kernel` (compiled).
        """
        w, wd, lam, lam_ok, w_ok, delta = (self._w, self._wd, self._lam, self._lam_ok, self._w_ok,
                                           self._delta)
        try:
            _fill(w, omega, float, 4)
            _fill(wd, omega_dot, float, 4)
            _fill(lam, slip, float, 4)
            _fill(lam_ok, slip_valid, bool, 4)
            _fill(w_ok, omega_valid, bool, 4)
            _fill(delta, delta_front, float, 2)
            rz, dt = float(yaw_rate), float(dt)
        except (TypeError, ValueError):   # malformed input is bad data: hold both estimates
            w[:] = wd[:] = lam[:] = 0.0
            lam_ok[:] = w_ok[:] = False
            delta[:] = 0.0
            rz, dt = math.nan, math.nan
        vx, vx_ok, vb, vb_ok = _step_kernel(self._prm, self._hold, w, wd, rz, delta, lam, lam_ok,
                                            w_ok, dt, self.used_baseline, self.used_slip)
        return vx, vx_ok, vb, vb_ok


def _fill(buffer: np.ndarray, values, kind: type, n: int) -> None:
    """Copy ``values`` into ``buffer``: a list of n element by element, anything else as
    np.asarray(values, kind).reshape(n) (raises TypeError / ValueError on malformed input)."""
    if type(values) is list and len(values) == n:
        buffer[:] = values          # numpy converts element by element, as kind(v) would
    else:
        buffer[:] = np.asarray(values, kind).reshape(n)


@njit
def _fsum(values: np.ndarray, n: int) -> float:
    """math.fsum of values[:n] (finite values): Shewchuk's exact partials, then the correctly
    rounded sum (round-half-even across the partials), as CPython computes it."""
    partials = np.empty(n + 1)
    m = 0
    for k in range(n):
        x = values[k]
        i = 0
        for j in range(m):
            y = partials[j]
            if abs(x) < abs(y):
                x, y = y, x
            hi = x + y
            lo = y - (hi - x)
            if lo != 0.0:
                partials[i] = lo
                i += 1
            x = hi
        partials[i] = x
        m = i + 1
    if m == 0:
        return 0.0
    m -= 1
    hi = partials[m]
    lo = 0.0
    while m > 0:
        x = hi
        m -= 1
        y = partials[m]
        hi = x + y
        yr = hi - x
        lo = y - yr
        if lo != 0.0:
            break
    if m > 0 and ((lo < 0.0 and partials[m - 1] < 0.0) or (lo > 0.0 and partials[m - 1] > 0.0)):
        y = lo * 2.0
        x = hi + y
        yr = x - hi
        if y == yr:
            hi = x
    return hi


@njit
def _hold_update(hold: np.ndarray, k: int, terms: np.ndarray, n: int, dt: float,
                 hold_time: float) -> tuple[float, bool]:
    """Mean of the terms if there are any (and it is finite), else the held value hold[k], valid
    while it has been held (hold[k + 1], s) no longer than hold_time."""
    if n:
        mean = _fsum(terms, n) / n
        if math.isfinite(mean):
            hold[k], hold[k + 1] = mean, 0.0
            return mean, True
    hold[k + 1] += dt
    return hold[k], hold[k + 1] <= hold_time


@njit
def _step_kernel(prm, hold, w, wd, rz, delta, lam, lam_ok, w_ok, dt, keep, corrected):
    """Both estimates of `VelocityEstimator.step` (module docstring); writes the wheels used into
    ``keep`` and ``corrected`` (4,) bool and the hold state into ``hold``."""
    r, max_acc, max_dev, hold_time, max_slip = prm[0], prm[5], prm[6], prm[7], prm[8]
    # A hold with unknown elapsed time is treated as expired rather than as fresh.
    dt = dt if (math.isfinite(dt) and dt >= 0.0) else math.inf
    # Heading factor per wheel (cos delta at the front, 1 at the rear).
    cos_d = np.ones(4)
    if math.isfinite(delta[0]) and math.isfinite(delta[1]):
        cos_d[0], cos_d[1] = math.cos(delta[0]), math.cos(delta[1])
    else:
        cos_d[0] = cos_d[1] = math.nan
    rz_ok = math.isfinite(rz)
    usable = np.empty(4, dtype=np.bool_)
    for i in range(4):
        usable[i] = w_ok[i] and math.isfinite(w[i]) and math.isfinite(cos_d[i]) and rz_ok

    # The baseline's drop rule on circumferential acceleration w_dot r (paper section 2.2): the
    # median of at most four values from a sorted list (the mean of the middle two for an even
    # count, as np.median).
    acc = np.empty(4)
    kept = np.empty(4)
    n = 0
    for i in range(4):
        acc[i] = wd[i] * r
        keep[i] = usable[i] and math.isfinite(acc[i]) and abs(acc[i]) <= max_acc
        if keep[i]:
            j = n                       # insertion sort, stable as sorted()
            while j > 0 and acc[i] < kept[j - 1]:
                kept[j] = kept[j - 1]
                j -= 1
            kept[j] = acc[i]
            n += 1
    if n:
        median = kept[n // 2] if n % 2 else (kept[n // 2 - 1] + kept[n // 2]) / 2.0
        for i in range(4):
            keep[i] = keep[i] and abs(acc[i] - median) <= max_dev

    # Baseline: u_i = w_i r cos(delta_i) + r_z y_i over the wheels that pass the drop rule.
    base = np.empty(4)
    terms = np.empty(4)
    n = 0
    for i in range(4):
        base[i] = w[i] * r * cos_d[i] + rz * prm[1 + i]
        if keep[i]:
            terms[n] = base[i]
            n += 1
    vb, vb_ok = _hold_update(hold, 0, terms, n, dt, hold_time)

    # Slip-aware: ground speed w_i r / (1 + lambda_i) (eq. 2), else the wheel's baseline term.
    n = 0
    for i in range(4):
        corrected[i] = (usable[i] and lam_ok[i] and math.isfinite(lam[i])
                        and abs(lam[i]) <= max_slip)
        if corrected[i]:
            terms[n] = w[i] * r / (1.0 + lam[i]) * cos_d[i] + rz * prm[1 + i]
            n += 1
        elif keep[i]:
            terms[n] = base[i]
            n += 1
    vx, vx_ok = _hold_update(hold, 2, terms, n, dt, hold_time)
    return vx, vx_ok, vb, vb_ok
