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

The yaw transfer neglects the lateral velocity component along a steered wheel's heading
(v_cy sin delta): it is exact in a kinematic (zero slip angle) turn and second order otherwise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import VehcanError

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


def _floats(values, kind: type, n: int) -> list:
    """``values`` as a list of n Python floats (or bools): np.asarray(values, kind).reshape(n),
    listed; a list of n is converted element by element (the same values, without the array)."""
    if type(values) is list and len(values) == n:
        return [kind(v) for v in values]
    return np.asarray(values, kind).reshape(n).tolist()


class _Hold:
    """Last good value of one estimate, with the time it has been held."""

    def __init__(self) -> None:
        self.value = 0.0       # m/s; 0 before the first estimate (flagged invalid), never NaN
        self.age = math.inf    # s since the value was last refreshed

    def update(self, terms: list[float], dt: float, hold_time: float) -> tuple[float, bool]:
        if terms:
            mean = math.fsum(terms) / len(terms)
            if math.isfinite(mean):
                self.value, self.age = mean, 0.0
                return mean, True
        self.age += dt
        return self.value, self.age <= hold_time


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
        g = geometry
        self._y = (g.track_front / 2, -g.track_front / 2, g.track_rear / 2, -g.track_rear / 2)  # m
        self._baseline = _Hold()
        self._slip_aware = _Hold()
        self.used_baseline = np.zeros(4, dtype=bool)   # wheels in the last baseline average
        self.used_slip = np.zeros(4, dtype=bool)       # wheels corrected by their slip estimate

    def _kept(self, omega: list[float], omega_dot: list[float], usable: list[bool]) -> list[bool]:
        """The baseline's drop rule on circumferential acceleration w_dot r (paper section 2.2).
        Per-wheel lists (4): the median of at most four values is taken on a sorted list (the mean
        of the middle two for an even count, as np.median)."""
        c = self.config
        r = self.geometry.wheel_radius
        acc = [wd * r for wd in omega_dot]
        keep = [u and math.isfinite(a) and abs(a) <= c.max_wheel_accel for u, a in zip(usable, acc)]
        kept = sorted(a for a, k in zip(acc, keep) if k)
        n = len(kept)
        if n:
            median = kept[n // 2] if n % 2 else (kept[n // 2 - 1] + kept[n // 2]) / 2.0
            keep = [k and abs(a - median) <= c.max_accel_deviation for k, a in zip(keep, acc)]
        return keep

    def step(self, omega: np.ndarray, omega_dot: np.ndarray, yaw_rate: float,
             delta_front: np.ndarray, slip: np.ndarray, slip_valid: np.ndarray,
             omega_valid: np.ndarray, dt: float) -> tuple[float, bool, float, bool]:
        """One sample of both estimates.

        Arrays or lists. omega (4,) rad/s; omega_dot (4,) rad/s^2 (model-based, from the force observer);
        yaw_rate rad/s (+ left); delta_front (2,) rad road-wheel angles FL, FR (+ left);
        slip (4,) 1 and slip_valid (4,) bool from `SlipEstimator`; omega_valid (4,) bool; dt s.

        Returns (vx, vx_valid, vx_baseline, vx_baseline_valid), m/s. Never raises on data and never
        returns NaN: with no usable wheel the last value is held (0 before the first estimate).
        """
        c = self.config
        r = self.geometry.wheel_radius
        try:
            w = _floats(omega, float, 4)
            wd = _floats(omega_dot, float, 4)
            lam = _floats(slip, float, 4)
            lam_ok = _floats(slip_valid, bool, 4)
            w_ok = _floats(omega_valid, bool, 4)
            delta = _floats(delta_front, float, 2)
            rz, dt = float(yaw_rate), float(dt)
        except (TypeError, ValueError):   # malformed input is bad data: hold both estimates
            w = wd = lam = [0.0] * 4
            lam_ok = w_ok = [False] * 4
            delta, rz, dt = [0.0, 0.0], math.nan, math.nan
        # A hold with unknown elapsed time is treated as expired rather than as fresh.
        dt = dt if (math.isfinite(dt) and dt >= 0.0) else math.inf

        # Heading factor per wheel (cos delta at the front, 1 at the rear).
        cos_d = [math.cos(delta[0]), math.cos(delta[1]), 1.0, 1.0] \
            if (math.isfinite(delta[0]) and math.isfinite(delta[1])) else [math.nan, math.nan, 1.0, 1.0]
        rz_ok = math.isfinite(rz)
        usable = [w_ok[i] and math.isfinite(w[i]) and math.isfinite(cos_d[i]) and rz_ok
                  for i in range(4)]

        # Baseline: u_i = w_i r cos(delta_i) + r_z y_i over the wheels that pass the drop rule.
        keep = self._kept(w, wd, usable)
        base = [w[i] * r * cos_d[i] + rz * self._y[i] for i in range(4)]
        base_terms = [base[i] for i in range(4) if keep[i]]
        vb, vb_ok = self._baseline.update(base_terms, dt, c.hold_time)
        self.used_baseline = np.array(keep, dtype=bool)

        # Slip-aware: ground speed w_i r / (1 + lambda_i) (eq. 2), else the wheel's baseline term.
        corrected = [usable[i] and lam_ok[i] and math.isfinite(lam[i]) and abs(lam[i]) <= c.max_slip
                     for i in range(4)]
        terms = []
        for i in range(4):
            if corrected[i]:
                terms.append(w[i] * r / (1.0 + lam[i]) * cos_d[i] + rz * self._y[i])
            elif keep[i]:
                terms.append(base[i])
        vx, vx_ok = self._slip_aware.update(terms, dt, c.hold_time)
        self.used_slip = np.array(corrected, dtype=bool)
        return vx, vx_ok, vb, vb_ok
