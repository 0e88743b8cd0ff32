"""RLS mass estimation: recovers a known mass only while the supervisor enables it."""
import math

import numpy as np
import pytest

from vehcan.filters.iir import FohSecondOrder

from vehcan.errors import VehcanError
from vehcan.estimators.mass import MassConfig, MassEstimator


R0, CZ = 0.3135, 209651.5


def _estimator(nominal=1720.0):
    return MassEstimator(mass_nominal=nominal, fs=100.0, force_bandwidth_hz=20.0, force_damping=1.0,
                         accel_var=0.0003475, unloaded_radius=R0, tyre_vertical_stiffness=CZ)


def _drive(est, true_mass, *, ay=0.0, seconds=8.0, seed=0, resist=300.0):
    """Longitudinal excitation; the force arrives through the force observer's lag (20 Hz)."""
    rng = np.random.default_rng(seed)
    observer_lag = FohSecondOrder(fs=100.0, natural_hz=20.0, damping=1.0)
    for k in range(int(seconds * 100)):
        t = k * 0.01
        a = 2.0 + 1.5 * math.sin(2 * math.pi * 0.7 * t) + 0.8 * math.sin(2 * math.pi * 1.1 * t)
        force = true_mass * a + resist + 50.0 * t          # drag / grade: slow, removed by the high-pass
        radius = R0 - true_mass * 9.81 / (4 * CZ)          # mean loaded radius at the true mass
        est.step(ax=a + rng.normal(0, 0.0186), moment_total=observer_lag.step(force * radius), speed=10.0,
                 ay=ay, yaw_rate=0.0,
                 steer=0.0, max_abs_slip=0.01, valid=True)
    return est


def test_recovers_a_known_mass_when_excited_longitudinally():
    est = _drive(_estimator(), 1920.0)
    assert est.mass == pytest.approx(1920.0, rel=0.005)
    assert est.converged and est.updates > 300


def test_frozen_while_cornering():
    est = _drive(_estimator(), 1920.0, ay=3.0)
    assert est.updates == 0
    assert est.mass == 1720.0 and not est.converged


def test_saturates_at_nominal_plus_700():
    est = _drive(_estimator(), 3000.0)
    assert est.mass == pytest.approx(1720.0 + 700.0)


def test_invalid_or_nan_input_does_not_move_the_estimate():
    est = _drive(_estimator(), 1900.0)
    before = est.mass
    for _ in range(100):
        est.step(ax=math.nan, moment_total=1500.0, speed=10.0, ay=0.0, yaw_rate=0.0, steer=0.0,
                 max_abs_slip=0.0, valid=True)
        est.step(ax=1.0, moment_total=9e9, speed=10.0, ay=0.0, yaw_rate=0.0, steer=0.0,
                 max_abs_slip=0.0, valid=False)
    assert est.mass == before


def test_config_checked():
    with pytest.raises(VehcanError):
        MassConfig(highpass_hz=2.0, lowpass_hz=1.0)


def test_closed_form_butterworth_equals_scipy():
    from scipy import signal

    from vehcan.filters.iir import SosFilter, butter2

    for kind, f in (("highpass", 0.3), ("lowpass", 1.5), ("lowpass", 20.0)):
        ref = signal.butter(2, f, kind, fs=100.0, output="sos")[0]
        np.testing.assert_allclose(butter2(kind, f, 100.0), ref, rtol=1e-12, atol=1e-15)
    filt = SosFilter.design(fs=100.0, highpass_hz=0.3, lowpass_hz=1.5)
    sos = signal.butter(2, 0.3, "highpass", fs=100.0, output="sos")
    sos = np.vstack([sos, signal.butter(2, 1.5, "lowpass", fs=100.0, output="sos")])
    x = np.random.default_rng(0).normal(size=300) + 5.0
    filt.reset(x[0])
    ours = np.array([filt.step(v) for v in x])
    ref, _ = signal.sosfilt(sos, x, zi=signal.sosfilt_zi(sos) * x[0])
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-12)
