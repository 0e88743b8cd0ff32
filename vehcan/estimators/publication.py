"""What goes out of the strategy: each estimate's published 1-sigma and its validity bit.

The box after the modules of Figure 1: it applies the budget of `vehcan.estimators.uncertainty`
(the filters' own covariances with the spec sheet's tolerances) to what the chain computed, and
the rule that a value is valid only while that 1-sigma is within its limit and what it rests on
is valid: the loads and the lateral forces on the mass, a slip on V_x (the wheel kinematics
against the published V_x must confirm it). The modules keep their own validity (inputs, warm-up,
clips); this box can only clear a bit, never set one.
"""
from __future__ import annotations

import math
from collections import deque
from typing import NamedTuple

from .tolerances import ToleranceConfig

MASS_STEP_SIGMAS = 3.0     # the most a valid mass may move in a second, in its 1-sigmas
from .uncertainty import (MASS_LIMIT_SHARE, CgSpread, LateralBudget, Uncertainty, fy_std,
                          slip_agrees, vx_limit)


class Loads(NamedTuple):
    """The mass and the loads as published (`Publication.loads`)."""

    mass_std: float            # kg
    mass_converged: bool
    mass_valid: bool
    cg: CgSpread
    roll_std: float            # rad
    fz_std: tuple              # (4,) N
    fz_valid: tuple            # (4,) bool
    lateral: LateralBudget     # what the leaf's lateral-force 1-sigma takes from the chain


class Publication:
    """The published 1-sigmas and validity of one car (``vehicle``, ``sensors``, its
    `ToleranceConfig`, the force observer's tuning) and of its estimators whose 1-sigma it
    publishes: the ``mass`` (`MassEstimator`), the aided V_x (`AidedVelocityEstimator`) and the
    slip (`SlipEstimator`). The mass is valid while its 1-sigma is within the larger of
    `MASS_LIMIT_SHARE` of the nominal mass and the prior it starts from (a small car's 400 kg),
    and while it has moved by at most `MASS_STEP_SIGMAS` of its 1-sigma (the larger of then and
    now) over the last second: a car's mass does not change while it drives, so an estimate that
    steps faster than its own uncertainty allows is being pulled by data that lie (the mass's
    own check, `mass_check`, then undoes it) or has not settled, and goes out invalid meanwhile
    (the loads with it). ``sample_rate_hz``: the steps per second."""

    def __init__(self, vehicle, sensors, tolerances: ToleranceConfig, force_observer, mass,
                 aided, slip, sample_rate_hz: float = 100.0) -> None:
        self.budget = Uncertainty.for_vehicle(
            vehicle, sensors, tolerances, force_bandwidth_hz=force_observer.natural_frequency_hz,
            force_damping=force_observer.damping_ratio)
        self._mass, self._aided, self._slip = mass, aided, slip
        self.mass_limit = max(MASS_LIMIT_SHARE * vehicle.mass_nominal, mass.std)   # kg
        self._mass_past: deque = deque(maxlen=max(1, round(sample_rate_hz)))   # (kg, kg) 1 s back
        self._a, self._b = vehicle.cg_to_front_axle, vehicle.cg_to_rear_axle
        self._radius = vehicle.wheel_radius_dynamic
        self._half_tracks = (0.5 * vehicle.track_front, -0.5 * vehicle.track_front,
                             0.5 * vehicle.track_rear, -0.5 * vehicle.track_rear)   # m, + left

    def loads(self, mass: float, body, fz: tuple, fz_ok: bool, accel_var: float) -> Loads:
        """The mass (``mass`` kg, the estimator's) and the loads ``fz`` (N, ``fz_ok``: the
        vertical-force module's own validity) of the step's ``body`` planes."""
        budget, estimator = self.budget, self._mass
        mass_std, converged = estimator.std_converged()
        mass_ok = estimator.healthy and not estimator.saturated and mass_std <= self.mass_limit
        past = self._mass_past
        if len(past) == past.maxlen:
            then, then_std = past[0]
            mass_ok = mass_ok and abs(mass - then) <= MASS_STEP_SIGMAS * max(then_std, mass_std)
        past.append((mass, mass_std))
        cg = budget.cg(mass, mass_std)
        roll_std = budget.roll_std(body.roll_sigma, body.roll, mass, cg)
        std, transfer_std = budget.fz(
            mass=mass, mass_std=mass_std, cg=cg, ax=body.ax_road, ay=body.ay_road,
            az=body.az_road, roll=body.roll, roll_std=roll_std, pitch_accel=body.pitch_accel,
            fz=fz, accel_var=accel_var)
        limit = budget.force_limit(mass)
        valid = tuple(fz_ok and mass_ok and f > 0.0 and sd <= limit for f, sd in zip(fz, std))
        lateral = budget.lateral_budget(mass=mass, mass_std=mass_std, cg=cg, fz=fz,
                                        transfer_std=transfer_std)
        return Loads(mass_std, converged, mass_ok, cg, roll_std, std, valid, lateral)

    def fx(self, fx: tuple, valid: tuple, mass: float, *, torque: tuple, omega_dot: tuple,
           fz: tuple, brake: tuple, brakes, dt: float) -> tuple[tuple, tuple]:
        """(1-sigma (4,) N, validity (4,)) of the longitudinal forces ``fx`` (N, ``valid`` as the
        observer and its warm-up say); ``brakes`` the `FrictionBrakes` (None: none to know), whose
        learnt gain's 1-sigma replaces the spec's tolerance."""
        std = self.budget.fx(fx=fx, torque=torque, omega_dot=omega_dot, fz=fz, brake=brake,
                             brake_std=math.sqrt(brakes.gain.var) if brakes else 0.0, dt=dt)
        limit = self.budget.force_limit(mass)
        return std, tuple(ok and sd <= limit for ok, sd in zip(valid, std))

    def speed_and_slip(self, vx: float, vx_ok: bool, slip: tuple, slip_std: tuple,
                       slip_valid: tuple, omega: tuple, yaw_rate: float, cos_front: tuple,
                       gyro_var: float) -> tuple[float, bool, tuple, tuple]:
        """(V_x's 1-sigma m/s, its validity, the slips' published 1-sigma and validity): V_x from
        the aided filter, valid within `vx_limit`; each slip as the slip filter publishes it on
        the lowest road nothing rules out (ice, while mu-hat is not valid), valid where the aided
        filter has not seen its wheel at the road's peak and the wheel kinematics confirm it
        against a valid V_x."""
        vx_std = _vx_std(self._aided, vx)
        vx_ok = vx_ok and vx_std <= vx_limit(vx)
        slip_std, slip_valid = self._slip.published(slip, slip_std, slip_valid, any_road=True)
        slip_valid = tuple(ok and not p for ok, p in zip(slip_valid, self._aided.at_peak))
        slip_valid = slip_agrees(slip, slip_std, slip_valid, omega, vx if vx_ok else math.nan,
                                 vx_std, yaw_rate, (cos_front[0], cos_front[1], 1.0, 1.0),
                                 radius=self._radius, half_tracks=self._half_tracks,
                                 gyro_var=gyro_var)
        return vx_std, vx_ok, slip_std, slip_valid

    def fy(self, fy: tuple, fy_own: tuple, budget: LateralBudget, valid: bool
           ) -> tuple[tuple, bool]:
        """(1-sigma (4,) N, validity) of the leaf's lateral forces ``fy`` (N; ``fy_own`` its
        filter's 1-sigma; ``valid`` as the leaf, its warm-up and the mass say)."""
        std = fy_std(fy, fy_own, budget, cg_to_front_axle=self._a, cg_to_rear_axle=self._b)
        return std, valid and all(x <= budget.limit for x in std)


def _vx_std(aided, vx: float) -> float:
    """m/s, the 1-sigma of the ``vx`` the aided filter (`AidedVelocityEstimator`) last returned:
    its own while it runs, else the wheel-based estimate's (``std_abs`` and a slip of
    ``unknown_slip_std``, or ``slide_speed_std`` of the speed in a slide), with the rolling
    radius's tolerance: every wheel reads (1 + e) u for a radius e off its spec, and the filter
    follows the wheels; dead-reckoning on from the wheels' last speed U it carries e U (a stop
    from 22 m/s on tyres 3.7 % small ended 1.0 m/s off at 4 m/s, where e u was 0.16)."""
    u = abs(vx) if math.isfinite(vx) else 0.0
    own = aided.std
    if not math.isfinite(own):
        own = math.hypot(aided.config.std_abs, aided.fallback_rel * u)
    else:
        u = max(u, aided.wheel_speed)
    return math.hypot(own, aided.radius_tolerance * u)
