"""Longitudinal velocity: the Rezaeian baseline and the paper's slip-aware estimate (section 2.2)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vehcan.errors import VehcanError
from vehcan.estimators.slip import SlipEstimator
from vehcan.estimators.velocity import VelocityConfig, VelocityEstimator, VelocityGeometry

R = 0.30          # m
TF, TR = 1.50, 1.46   # m, tracks (unequal on purpose: the transfer must use the right one)
LF, LR = 1.14, 1.40   # m, CG to axles (only the test's kinematics use them)
DT = 0.01
GEOM = VelocityGeometry(track_front=TF, track_rear=TR, wheel_radius=R)
ZERO4 = np.zeros(4)
ALL = np.ones(4, bool)
NONE = np.zeros(4, bool)


def make(**cfg) -> VelocityEstimator:
    return VelocityEstimator(geometry=GEOM, config=VelocityConfig(**cfg))


def kinematic_turn(u: float, radius: float):
    """Steady turn with no slip angles: the instantaneous centre is on the rear-axle line, at
    `radius` to the left of the centreline (negative = right turn). Returns wheel spins (true
    wheel-centre speed / r), yaw rate and the Ackermann road-wheel angles FL, FR."""
    rz = u / radius
    pos = [(LF, TF / 2), (LF, -TF / 2), (-LR, TR / 2), (-LR, -TR / 2)]
    omega, delta = np.zeros(4), np.zeros(2)
    for i, (x, y) in enumerate(pos):
        vx, vy = rz * (radius - y), rz * (x + LR)     # r_z z x (p - p_icr), p_icr = (-LR, radius)
        omega[i] = math.hypot(vx, vy) / R * math.copysign(1.0, vx)
        if i < 2:
            delta[i] = math.atan2(vy, vx)             # the wheel points along its velocity
    return omega, rz, delta


@pytest.mark.parametrize("radius", [25.0, -40.0, 12.0])
def test_baseline_exact_in_kinematic_turn(radius):
    u = 12.0
    omega, rz, delta = kinematic_turn(u, radius)
    assert np.ptp(omega) * R > 0.2          # the wheels really differ: the transfer matters
    est = make()
    vx, vx_ok, vb, vb_ok = est.step(omega, ZERO4, rz, delta, ZERO4, ALL, ALL, DT)
    assert vb_ok and vb == pytest.approx(u, abs=1e-9)
    assert vx_ok and vx == pytest.approx(u, abs=1e-9)   # zero slip: both estimates agree
    # left/right errors cancel in a four-wheel mean, so check every wheel on its own
    for i in range(4):
        alone = np.arange(4) == i
        _, _, vb, vb_ok = est.step(omega, ZERO4, rz, delta, ZERO4, ALL, alone, DT)
        assert vb_ok and vb == pytest.approx(u, abs=1e-9), i
        assert abs(omega[i] * R - u) > 0.1              # and each raw w r alone is wrong


def test_slip_aware_beats_baseline_when_all_wheels_slip():
    u, lam = 20.0, 0.05
    omega = np.full(4, u * (1 + lam) / R)       # all four driven at 5 % slip: nothing to drop
    est = make()
    vx, vx_ok, vb, vb_ok = est.step(omega, ZERO4, 0.0, np.zeros(2), np.full(4, lam), ALL, ALL, DT)
    assert vx_ok and vb_ok
    assert vx == pytest.approx(u, abs=1e-9)
    assert vb - u == pytest.approx(u * lam, rel=1e-9)   # the baseline reads the 5 % slip as speed
    assert est.used_baseline.all()


def test_slip_invalid_wheel_falls_back_to_baseline_term():
    u = 20.0
    lam = np.array([0.05, 0.05, 0.0, 0.0])
    omega = u * (1 + lam) / R
    est = make()
    valid = np.array([True, False, True, True])     # FR's slip is not valid: its raw w r is used
    vx, _, vb, _ = est.step(omega, ZERO4, 0.0, np.zeros(2), lam, valid, ALL, DT)
    assert vx == pytest.approx(u + u * 0.05 / 4, abs=1e-9)
    assert vb == pytest.approx(u + u * 0.10 / 4, abs=1e-9)


def test_baseline_drops_wheel_with_large_acceleration():
    u = 15.0
    omega = np.full(4, u / R)
    omega[2] *= 1.10                                 # RL spinning up
    omega_dot = np.full(4, 0.5 / R)                  # the car accelerates at 0.5 m/s^2 ...
    omega_dot[2] = 11.0 / R                          # ... RL's rim at 11 m/s^2 (< the 1.2 g limit;
    #                                                  the mean of the four would reject the others)
    est = make()
    vx, vx_ok, vb, vb_ok = est.step(omega, omega_dot, 0.0, np.zeros(2), ZERO4, NONE, ALL, DT)
    assert vb_ok and vb == pytest.approx(u, abs=1e-9)
    assert list(est.used_baseline) == [True, True, False, True]
    assert vx == pytest.approx(u, abs=1e-9)          # no valid slip: the slip-aware one falls back


def test_all_wheels_dropped_holds_then_invalid():
    u = 15.0
    est = make(hold_time=0.05)
    est.step(np.full(4, u / R), ZERO4, 0.0, np.zeros(2), ZERO4, NONE, ALL, DT)
    spinning = np.full(4, 14.0 / R)                 # every rim at 1.4 g: none is ground motion
    flags = []
    for _ in range(10):
        vx, vx_ok, vb, vb_ok = est.step(np.full(4, 1.3 * u / R), spinning, 0.0, np.zeros(2),
                                        ZERO4, NONE, ALL, DT)
        assert vb == u and vx == u                  # held, not the spinning wheels' speed
        flags.append(vb_ok)
    assert flags[:5] == [True] * 5 and not any(flags[6:])


def test_bad_inputs_never_raise_nor_return_nan():
    u = 15.0
    est = make()
    omega = np.full(4, u / R)
    omega[0] = np.nan                               # flagged valid but NaN: dropped
    vx, vx_ok, vb, vb_ok = est.step(omega, ZERO4, 0.0, np.zeros(2), ZERO4, ALL, ALL, DT)
    assert vb_ok and vb == pytest.approx(u) and vx == pytest.approx(u)
    # a NaN steering angle costs the front wheels only
    vx, _, vb, vb_ok = est.step(np.full(4, u / R), ZERO4, 0.0, np.array([np.nan, 0.0]), ZERO4,
                                NONE, ALL, DT)
    assert vb_ok and list(est.used_baseline) == [False, False, True, True]
    # no yaw rate: nothing can be moved to the CG; hold, and a NaN dt expires the hold at once
    vx, vx_ok, vb, vb_ok = est.step(np.full(4, 2 * u / R), ZERO4, np.nan, np.zeros(2), ZERO4,
                                    NONE, ALL, np.nan)
    assert (vx, vb) == (pytest.approx(u), pytest.approx(u)) and not vx_ok and not vb_ok
    # malformed arrays are bad data too
    vx, vx_ok, vb, vb_ok = est.step([1.0, 2.0], ZERO4, 0.0, np.zeros(2), ZERO4, NONE, ALL, DT)
    assert math.isfinite(vx) and math.isfinite(vb)


def test_before_first_estimate_is_invalid_zero():
    est = make()
    vx, vx_ok, vb, vb_ok = est.step(ZERO4, ZERO4, 0.0, np.zeros(2), ZERO4, NONE, NONE, DT)
    assert (vx, vx_ok, vb, vb_ok) == (0.0, False, 0.0, False)


def test_chain_with_slip_filter_reduces_error():
    """Slip filter -> velocity on an accelerating straight run with 2 % slip on every wheel:
    the paper's estimate must remove most of the baseline's slip error."""
    rng = np.random.default_rng(11)
    fz, inertia, lam = 4000.0, 1.0, np.full(4, 0.02)
    c = 20.0 * 0.02 / (1 + 0.2)                      # a tyre softer than the modal tanh
    slip_est = SlipEstimator(wheel_radius=R, wheel_inertia=inertia)
    vel = make()
    v, ax, errs = 15.0, 3.0, []
    for k in range(200):
        omega = v * (1 + lam) / R
        omega_dot = ax * (1 + lam) / R
        torque = fz * c * R + inertia * omega_dot + rng.normal(0, 5.0, 4)
        slip, _, slip_ok = slip_est.step(torque, omega + rng.normal(0, 0.01, 4),
                                         omega_dot + rng.normal(0, 1.0, 4), np.full(4, fz), ax,
                                         ALL, DT)
        vx, vx_ok, vb, vb_ok = vel.step(omega, omega_dot, 0.0, np.zeros(2), slip, slip_ok, ALL, DT)
        if k >= 100:
            assert vx_ok and vb_ok
            errs.append((vx - v, vb - v))
        v += ax * DT
    e = np.abs(np.array(errs)).mean(axis=0)
    assert e[1] > 0.3                                 # baseline: ~2 % of ~18 m/s
    assert e[0] < 0.3 * e[1], e


@pytest.mark.parametrize("field, value", [("max_wheel_accel", 0.0), ("hold_time", -1.0),
                                          ("max_slip", 2.0), ("max_accel_deviation", None)])
def test_config_range_checks_name_the_field(field, value):
    with pytest.raises(VehcanError, match=field):
        VelocityConfig(**{field: value})


def test_geometry_range_checks_name_the_field():
    with pytest.raises(VehcanError, match="track_rear"):
        VelocityGeometry(track_front=1.5, track_rear=0.0, wheel_radius=0.3)
