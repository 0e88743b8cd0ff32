"""The wheel-dynamics observer locks onto constant and ramping forces, and survives bad input."""
import math

import numpy as np
import pytest

from vehcan.errors import VehcanError
from vehcan.estimators.longitudinal_force import ForceObserverConfig, LongitudinalForceObserver

R, J, DT = 0.3, 1.0, 0.01


def _wheel(force_fn, torque_fn, t_end=3.0, sub=100):
    """Exact-ish wheel: J dw/dt = T - R F integrated finely; returns (t, T, w, F) at 100 Hz."""
    n = int(t_end / DT)
    w = 50.0
    out = []
    for k in range(n):
        t = k * DT
        out.append((t, torque_fn(t), w, force_fn(t)))
        h = DT / sub
        for j in range(sub):
            tj = t + j * h
            w += h * (torque_fn(tj) - R * force_fn(tj)) / J
    return np.array(out)


def _run(data, obs=None):
    obs = obs or LongitudinalForceObserver(wheel_radius=R, wheel_inertia=J)
    est = []
    for t, torque, w, _ in data:
        est.append(obs.step(np.full(4, torque), np.full(4, w), DT)[0])
    return np.array(est), obs


def test_locks_onto_a_constant_force():
    data = _wheel(lambda t: 1500.0, lambda t: 400.0)
    est, obs = _run(data)
    assert np.all(obs.valid)
    assert abs(est[-1] - 1500.0) < 1.0
    # 10 Hz, zeta 1: within 2 % after 0.3 s
    assert np.all(np.abs(est[data[:, 0] > 0.3] - 1500.0) < 30.0)


def test_tracks_a_ramping_force_with_small_lag():
    data = _wheel(lambda t: 500.0 + 1000.0 * t, lambda t: 300.0 + 250.0 * t)
    est, _ = _run(data)
    late = data[:, 0] > 1.0
    # steady ramp-tracking lag of a 2nd-order loop: 2 zeta / w_n * slope (16 N at 20 Hz, 1000 N/s)
    cfg = ForceObserverConfig()
    lag = 2.0 * cfg.damping_ratio / (2 * math.pi * cfg.natural_frequency_hz) * 1000.0
    err = data[late, 3] - est[late]
    assert np.all(np.abs(err - lag) < 2.0)


def test_nan_input_marks_the_wheel_invalid_and_recovers():
    obs = LongitudinalForceObserver(wheel_radius=R, wheel_inertia=J)
    data = _wheel(lambda t: 1000.0, lambda t: 300.0)
    for k, (t, torque, w, _) in enumerate(data):
        omega = np.full(4, w)
        if 100 <= k < 110:
            omega[1] = math.nan
        est = obs.step(np.full(4, torque), omega, DT)
        assert np.all(np.isfinite(est))
        if 100 <= k < 110:
            assert not obs.valid[1] and obs.valid[0]
    assert np.all(obs.valid)
    assert abs(est[1] - 1000.0) < 5.0


def test_exact_discretisation_is_stable_at_low_rates():
    # forward Euler would diverge at w_n dt > 2; the ZOH form must not
    obs = LongitudinalForceObserver(wheel_radius=R, wheel_inertia=J,
                                    config=ForceObserverConfig(natural_frequency_hz=20.0))
    for _ in range(200):
        est = obs.step(np.full(4, 300.0), np.full(4, 50.0), 0.05)
    assert np.all(np.isfinite(est)) and abs(est[0] - 1000.0) < 1.0


def test_config_range_checked():
    with pytest.raises(VehcanError, match="natural_frequency_hz"):
        ForceObserverConfig(natural_frequency_hz=500.0)
