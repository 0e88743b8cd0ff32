"""Learning the IMU's noise level from its readings (`vehcan.estimators.sensor_noise`)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vehcan.errors import VehcanError
from vehcan.estimators.sensor_noise import ChannelNoise, SensorNoise, SensorNoiseConfig

PRIOR = 3.475e-4          # (m/s^2)^2, the paper's accelerometer
DT = 0.01


def _learn(signal: np.ndarray, prior: float = PRIOR, config=SensorNoiseConfig()) -> ChannelNoise:
    ch = ChannelNoise(prior_var=prior, period=DT, config=config)
    for x in signal:
        ch.step(float(x), True, DT)
    return ch


@pytest.mark.parametrize("scale", [0.3, 1.0, 10.0])
def test_white_noise_of_any_level_is_learnt_within_10_percent(scale):
    rng = np.random.default_rng(1)
    n = 3000                                              # 30 s
    ch = _learn(rng.normal(0.0, math.sqrt(scale * PRIOR), n))
    assert ch.var == pytest.approx(scale * PRIOR, rel=0.10)


def test_the_vehicles_own_motion_is_not_read_as_noise():
    # a near-limit 0.5 Hz slalom (7 m/s^2) with brake steps of 6 m/s^2 every 5 s, plus the spec noise
    rng = np.random.default_rng(2)
    t = np.arange(0.0, 40.0, DT)
    motion = 7.0 * np.sin(2 * math.pi * 0.5 * t) + 6.0 * (np.floor(t / 5.0) % 2)
    ch = _learn(motion + rng.normal(0.0, math.sqrt(PRIOR), t.size))
    assert ch.var == pytest.approx(PRIOR, rel=0.10)


def test_a_frozen_channel_is_not_trusted_beyond_its_bound_nor_a_wild_one_discarded():
    cfg = SensorNoiseConfig()
    frozen = _learn(np.full(3000, 1.234))
    assert frozen.var == pytest.approx(cfg.min_ratio * PRIOR)
    rng = np.random.default_rng(3)
    wild = _learn(rng.normal(0.0, 100.0, 3000))
    assert wild.var == pytest.approx(cfg.max_ratio * PRIOR)


def test_gaps_and_non_finite_readings_restart_the_differences_and_never_latch():
    rng = np.random.default_rng(4)
    ch = ChannelNoise(prior_var=PRIOR, period=DT, config=SensorNoiseConfig())
    level = 0.0
    for k in range(4000):
        x = level + rng.normal(0.0, math.sqrt(4.0 * PRIOR))
        if k % 97 == 0:
            ch.step(math.nan, True, DT)                  # a non-finite reading
        elif k % 89 == 0:
            ch.step(1e9, False, DT)                      # an invalid one (not used)
        elif k % 83 == 0:
            level += 50.0                                # after a gap, the level has moved
            ch.step(x + 50.0, True, 0.05)
        else:
            ch.step(x, True, DT)
    assert math.isfinite(ch.var)
    assert ch.var == pytest.approx(4.0 * PRIOR, rel=0.10)


def test_the_estimate_starts_at_the_configured_variance():
    ch = ChannelNoise(prior_var=PRIOR, period=DT, config=SensorNoiseConfig())
    assert ch.var == pytest.approx(PRIOR)
    s = SensorNoise(accel_var=PRIOR, gyro_var=0.01)
    (ax, ay, az), (p, q, r) = s.variances()
    assert (ax, ay, az) == pytest.approx((PRIOR,) * 3) and (p, q, r) == pytest.approx((0.01,) * 3)


def test_bad_configuration_is_refused():
    with pytest.raises(VehcanError, match="window_s"):
        SensorNoiseConfig(window_s=0.0)
    with pytest.raises(VehcanError, match="positive"):
        ChannelNoise(prior_var=-1.0, period=DT, config=SensorNoiseConfig())


def test_the_strategy_hands_the_learnt_noise_to_its_filters():
    # 10x the configured noise on the IMU at standstill: after 30 s the lateral UKF's R, the roll
    # observer and the mass 1-sigma use the learnt variances; chain + leaf in two strategies
    # (replay's pipeline) agree with one strategy's step_values
    from vehcan.estimators.strategy import Strategy, sample_row
    from vehcan.estimators.types import SensorSample

    rng = np.random.default_rng(5)
    one, chain, leaf = Strategy(), Strategy(), Strategy()
    acc_var, gyro_var = one.config.sensors.accel_var, one.config.sensors.gyro_var
    for k in range(3000):
        s = SensorSample(t=k * DT, torque=np.zeros(4), omega=np.zeros(4), steer_wheel_angle=0.0,
                         accel=np.array([0.0, 0.0, 9.81]) + rng.normal(0, math.sqrt(10 * acc_var), 3),
                         gyro=rng.normal(0, math.sqrt(10 * gyro_var), 3))
        want = one.step_values(s, DT)
        got = [leaf.leaf_values(p) for p in chain.chain_values(sample_row(s), DT)][-1]
        assert got == want or all(a == b or (a != a and b != b) for a, b in zip(got, want))
    assert one.lateral._prm[4] == pytest.approx(10 * acc_var, rel=0.15)
    assert one.lateral._prm[5] == pytest.approx(10 * gyro_var, rel=0.15)
    assert leaf.lateral._prm[4:6] == one.lateral._prm[4:6]
    assert one.roll.gyro_var == pytest.approx(10 * gyro_var, rel=0.15)
    assert one.friction.gyro_var == pytest.approx(10 * gyro_var, rel=0.15)   # yaw rate's
    assert one.mass._accel_var == pytest.approx(10 * acc_var, rel=0.15)
