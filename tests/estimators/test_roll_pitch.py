import math

import numpy as np
import pytest

from vehcan.config import load_config
from vehcan.estimators.roll_pitch import AngleObserver


def _roll_observer():
    v = load_config().vehicle
    return v, AngleObserver(inertia=v.roll_inertia, damping=sum(v.roll_damping()),
                            stiffness=v.roll_stiffness_to_road(), input_gain=1400 * 0.6276,
                            accel_var=0.0003475, gyro_var=0.01)


def test_roll_observer_reaches_the_steady_state_roll_gradient():
    v, obs = _roll_observer()
    rng = np.random.default_rng(0)
    ay = 4.0
    for _ in range(500):
        phi, rate, std = obs.step(ay + rng.normal(0, 0.0186), rng.normal(0, 0.1), 0.01)
    expected = 1400 * 0.6276 * ay / v.roll_stiffness_to_road()
    assert phi == pytest.approx(expected, rel=0.03)
    assert 0 < std < 0.2 * expected
    assert obs.valid


def test_roll_follows_a_sine_with_the_gyro_helping():
    # truth from the same model; the observer must stay within a few percent of the amplitude
    v, obs = _roll_observer()
    rng = np.random.default_rng(1)
    k, c, i, gain = v.roll_stiffness_to_road(), sum(v.roll_damping()), v.roll_inertia, 1400 * 0.6276
    phi, rate = 0.0, 0.0
    errs, amp = [], 0.0
    for n in range(1000):
        t = n * 0.01
        ay = 6.0 * math.sin(2 * math.pi * 0.5 * t)
        for _ in range(10):
            acc = (gain * ay - c * rate - k * phi) / i
            phi, rate = phi + 0.001 * rate, rate + 0.001 * acc
        est, _, _ = obs.step(ay + rng.normal(0, 0.0186), rate + rng.normal(0, 0.1), 0.01)
        if t > 2:
            errs.append(est - phi)
            amp = max(amp, abs(phi))
    assert np.sqrt(np.mean(np.square(errs))) < 0.05 * amp


def test_missing_accel_marks_invalid_without_nan():
    _, obs = _roll_observer()
    obs.step(1.0, 0.0, 0.01)
    phi, rate, std = obs.step(math.nan, 0.0, 0.01)
    assert not obs.valid and math.isfinite(phi) and math.isfinite(std)
    obs.step(1.0, math.nan, 0.01)     # gyro missing: predict only, still valid
    assert obs.valid
