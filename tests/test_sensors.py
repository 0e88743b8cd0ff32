import numpy as np
import pytest

from sim_ecu.errors import SimEcuError
from sim_ecu.sensors import SensorNoise, measure


def _truth(n=20000):
    t = np.linspace(0, 1, n)
    rates = np.column_stack([np.sin(t), np.cos(t), t])
    sf = np.column_stack([t, -t, np.full(n, 9.81)])
    omega = np.tile(np.linspace(0, 50, n)[:, None], (1, 4))
    torque = np.tile(np.linspace(0, 300, n)[:, None], (1, 4))
    return rates, sf, omega, torque, np.zeros(n)


def test_noise_has_the_papers_variances_and_is_seeded():
    truth = _truth()
    a = measure(*truth, seed=3)
    b = measure(*truth, seed=3)
    c = measure(*truth, seed=4)
    np.testing.assert_array_equal(a.gyro, b.gyro)
    assert not np.array_equal(a.gyro, c.gyro)
    assert np.var(a.gyro - truth[0]) == pytest.approx(0.01, rel=0.05)
    assert np.var(a.accel - truth[1]) == pytest.approx(0.0003475, rel=0.05)
    # the paper adds no noise to wheel speeds, torques and steering
    np.testing.assert_array_equal(a.wheel_speed, truth[2])
    np.testing.assert_array_equal(a.torque, truth[3])


def test_configurable_variances():
    truth = _truth()
    m = measure(*truth, seed=1, noise=SensorNoise(gyro_var=0.0, wheel_speed_var=0.04))
    np.testing.assert_array_equal(m.gyro, truth[0])
    assert np.std(m.wheel_speed - truth[2]) == pytest.approx(0.2, rel=0.05)


def test_negative_variance_rejected():
    with pytest.raises(SimEcuError, match="gyro_var"):
        SensorNoise(gyro_var=-1.0)
