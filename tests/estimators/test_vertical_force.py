import numpy as np
import pytest

from vehcan.config import load_config
from vehcan.estimators.vertical_force import VerticalForceEstimator

V = load_config().vehicle


def test_static_loads_sum_to_weight_and_follow_the_cg():
    est = VerticalForceEstimator(V)
    fz = est.step(mass=1720.0, ax_road=0.0, ay_road=0.0, az=9.81, roll=0.0, roll_rate=0.0,
                  pitch_accel=0.0)
    assert fz.sum() == pytest.approx(1720.0 * 9.81)
    assert fz[0] == pytest.approx(1720.0 * 9.81 * V.cg_to_rear_axle / V.wheelbase / 2)
    assert fz[0] == fz[1] and fz[2] == fz[3]


def test_braking_loads_the_front_and_a_left_turn_the_right():
    est = VerticalForceEstimator(V)
    base = est.step(mass=1720.0, ax_road=0.0, ay_road=0.0, az=9.81, roll=0.0, roll_rate=0.0,
                    pitch_accel=0.0)
    brake = est.step(mass=1720.0, ax_road=-5.0, ay_road=0.0, az=9.81, roll=0.0, roll_rate=0.0,
                     pitch_accel=0.0)
    shift = 1720.0 * 5.0 * V.cg_height / V.wheelbase            # moment balance, N per axle
    assert brake[0] + brake[1] - base[0] - base[1] == pytest.approx(shift)
    assert brake.sum() == pytest.approx(base.sum())
    # steady left turn at 5 m/s^2 with the matching steady roll angle
    k_total = sum(est.k_roll)
    roll = (1720.0 - 320.0) * 0.6276 * (5.0 + 9.81 * 0.0) / k_total
    turn = est.step(mass=1720.0, ax_road=0.0, ay_road=5.0, az=9.81, roll=roll, roll_rate=0.0,
                    pitch_accel=0.0)
    assert turn[1] > turn[0] and turn[3] > turn[2]
    transfer = (turn[1] - turn[0]) * V.track_front / 2 + (turn[3] - turn[2]) * V.track_rear / 2
    # whole-car moment balance: m a_y h (the gravity part of the roll is not in this input)
    assert transfer == pytest.approx(1720.0 * 5.0 * V.cg_height, rel=0.06)


def test_loads_never_negative_and_nan_propagates_as_nan():
    est = VerticalForceEstimator(V)
    fz = est.step(mass=1720.0, ax_road=0.0, ay_road=30.0, az=9.81, roll=0.3, roll_rate=0.0,
                  pitch_accel=0.0)
    assert np.all(fz >= 0.0)
    bad = est.step(mass=float("nan"), ax_road=0.0, ay_road=0.0, az=9.81, roll=0.0, roll_rate=0.0,
                   pitch_accel=0.0)
    assert np.all(np.isnan(bad))
