"""The numerics under the mass estimator: scalar RLS and the coloured-noise variance of a fit."""
import numpy as np
import pytest

from vehcan.filters.iir import SosFilter
from vehcan.filters.rls import ColouredNoiseSum, ScalarRLS, state_space


def _band():
    return SosFilter.design(fs=100.0, highpass_hz=0.1, lowpass_hz=1.0)


def test_rls_without_forgetting_is_least_squares_with_the_prior():
    rng = np.random.default_rng(1)
    phi = rng.normal(size=200)
    y = 3.0 * phi + rng.normal(0, 0.1, size=200)
    rls = ScalarRLS(theta0=0.0, p0=1e6, r=1.0)
    for a, b in zip(y, phi):
        rls.update(a, b)
    assert rls.theta == pytest.approx(float(phi @ y / (phi @ phi + 1e-6)), rel=1e-9)
    assert rls.P == pytest.approx(1.0 / (phi @ phi + 1e-6), rel=1e-9)


def test_state_space_reproduces_the_filter():
    filt = _band()
    a, b, c, d = state_space(filt)
    x = np.random.default_rng(2).normal(size=400)
    z = np.zeros(len(b))
    ours = []
    for v in x:
        ours.append(c @ z + d * v)
        z = a @ z + b * v
    ref = [filt.step(v) for v in x]
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-12)


def test_coloured_noise_quadratic_matches_monte_carlo():
    from scipy import signal

    filt = _band()
    noise_sum = ColouredNoiseSum(filt)
    sos = np.vstack(filt.sos)
    n, runs = 700, 3000
    rng = np.random.default_rng(3)
    # white noise through the band-pass, started 3000 samples early so it is stationary
    coloured = signal.sosfilt(sos, rng.normal(size=(runs, n + 3000)), axis=1)[:, 3000:]
    assert np.var(coloured) == pytest.approx(noise_sum.rho0, rel=0.05)
    # a regressor like a band-passed step, used only where it is large (the supervisor's gate)
    step = signal.sosfilt(sos, (np.arange(n) > 150).astype(float))
    phi = np.where(np.abs(step) > 0.05, step, 0.0)
    for v in phi:
        noise_sum.step(float(v))
    empirical = np.var(coloured @ phi)
    assert noise_sum.quadratic == pytest.approx(empirical, rel=0.1)
    # white-noise bookkeeping (rho0 * sum phi^2) is far off: the point of the class
    assert noise_sum.rho0 * float(phi @ phi) < 0.5 * empirical


def test_restart_from_a_noisy_mean_adds_its_error():
    """A filter restarted on the mean of N noisy samples: the mean's error shows in the output."""
    from scipy import signal

    filt = _band()
    sos = np.vstack(filt.sos)
    n_base, n, runs = 20, 500, 3000
    rng = np.random.default_rng(4)
    w = rng.normal(size=(runs, n_base + n))
    zi = signal.sosfilt_zi(sos)[:, None, :] * w[:, :n_base].mean(axis=1)[None, :, None]
    out, _ = signal.sosfilt(sos, w[:, n_base:], axis=1, zi=zi)
    step = signal.sosfilt(sos, (np.arange(n) > 40).astype(float))
    phi = np.where(np.abs(step) > 0.05, step, 0.0)
    empirical = np.var(out @ phi)
    with_reset = ColouredNoiseSum(filt)
    with_reset.restart(n_base)
    stationary_only = ColouredNoiseSum(filt)
    for v in phi:
        with_reset.step(float(v))
        stationary_only.step(float(v))
    assert with_reset.quadratic == pytest.approx(empirical, rel=0.1)
    assert stationary_only.quadratic < 0.8 * empirical
