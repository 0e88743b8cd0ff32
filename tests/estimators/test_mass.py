"""RLS mass estimation: recovers a known mass only while the supervisor enables it."""
import math

import numpy as np
import pytest

from vehcan.errors import VehcanError
from vehcan.estimators.mass import MassConfig, MassEstimator
from vehcan.filters.iir import FohSecondOrder

R0, CZ, G = 0.3135, 209651.5, 9.81
LF, LR, H = 1.1642, 1.3758, 0.665          # m: CG to front / rear axle, CG height
ACCEL_SD = math.sqrt(0.0003475)
CALIBRATED = 0.003      # 1, the radius tolerance after a measured roll-out (the default is a spec's)


def _estimator(nominal=1720.0, radius_tolerance=CALIBRATED, **cfg):
    """The estimator of a car whose rolling radius is known to `CALIBRATED` unless told."""
    return MassEstimator(mass_nominal=nominal, fs=100.0, force_bandwidth_hz=20.0, force_damping=1.0,
                         accel_var=0.0003475, unloaded_radius=R0, tyre_vertical_stiffness=CZ,
                         radius_tolerance=radius_tolerance, config=MassConfig(**cfg))


def _drive(est, true_mass, *, ay=0.0, seconds=8.0, seed=0, resist=300.0, front_share=0.5,
           loads_known=True, steer_until=-1.0, speed=10.0, gap=None, radius_scale=1.0):
    """Longitudinal excitation. The force is split front_share / (1 - front_share) between the
    axles, the loads follow the quasi-static transfer, each wheel's moment is F_i times its loaded
    radius and arrives through the force observer's lag (20 Hz). ``gap``: (start s, length s)
    with every input missing; the observers restart (from rest) when it ends. ``radius_scale``: the
    tyres' true unloaded radius / the spec R0 the estimator is given."""
    rng = np.random.default_rng(seed)
    lags = [FohSecondOrder(fs=100.0, natural_hz=20.0, damping=1.0) for _ in range(4)]
    length = LF + LR
    for k in range(int(seconds * 100)):
        t = k * 0.01
        if gap is not None and gap[0] <= t < gap[0] + gap[1]:
            est.step(ax=math.nan, moments=[math.nan] * 4, loads=[math.nan] * 4, speed=speed,
                     ay=math.nan, yaw_rate=math.nan, steer=math.nan, max_abs_slip=0.0, valid=False)
            lags = [FohSecondOrder(fs=100.0, natural_hz=20.0, damping=1.0) for _ in range(4)]
            continue
        a = 2.0 + 1.5 * math.sin(2 * math.pi * 0.3 * t) + 0.8 * math.sin(2 * math.pi * 0.7 * t)
        force = true_mass * a + resist + 50.0 * t          # resistances / grade: slow, high-passed
        f_front, f_rear = 0.5 * front_share * force, 0.5 * (1.0 - front_share) * force
        fz_front = true_mass * (G * LR - H * a) / (2 * length)
        fz_rear = true_mass * (G * LF + H * a) / (2 * length)
        loads = [fz_front, fz_front, fz_rear, fz_rear]
        forces = [f_front, f_front, f_rear, f_rear]
        moments = [lag.step(f * (radius_scale * R0 - fz / CZ))
                   for lag, f, fz in zip(lags, forces, loads)]
        est.step(ax=a + rng.normal(0, ACCEL_SD), moments=moments,
                 loads=loads if loads_known else [math.nan] * 4, speed=speed, ay=ay, yaw_rate=0.0,
                 steer=0.05 if t < steer_until else 0.0, max_abs_slip=0.01, valid=True)
    return est


def test_recovers_a_known_mass_when_excited_longitudinally():
    est = _drive(_estimator(), 1920.0)
    assert est.mass == pytest.approx(1920.0, rel=0.002)
    assert est.converged and est.updates > 300


def test_unequal_force_shares_are_corrected_through_the_loads():
    # 80 % of the force on the (more loaded) front axle: the moment sum then understates k a
    # by ~0.8 % unless the per-wheel radii are accounted for
    corrected = _drive(_estimator(), 1920.0, front_share=0.8)
    assert corrected.mass == pytest.approx(1920.0, rel=0.002)
    uncorrected = _drive(_estimator(), 1920.0, front_share=0.8, loads_known=False)
    assert abs(uncorrected.mass / 1920.0 - 1.0) > 0.004


def test_frozen_while_cornering():
    est = _drive(_estimator(), 1920.0, ay=3.0)
    assert est.updates == 0
    assert est.mass == 1720.0 and not est.converged


def test_no_update_while_steering_and_learning_once_straight():
    est = _estimator()
    updates = []
    _drive(est, 1920.0, seconds=4.0, steer_until=4.0)
    updates.append(est.updates)
    _drive(est, 1920.0, seconds=8.0)
    assert updates[0] == 0 and est.updates > 300
    assert est.mass == pytest.approx(1920.0, rel=0.003)


def test_saturates_at_nominal_plus_700():
    est = _drive(_estimator(), 3000.0)
    assert est.mass == pytest.approx(1720.0 + 700.0)


def test_invalid_or_nan_input_does_not_move_the_estimate():
    est = _drive(_estimator(), 1900.0)
    before = est.mass
    for _ in range(100):
        est.step(ax=math.nan, moments=[400.0] * 4, loads=[4000.0] * 4, speed=10.0, ay=0.0,
                 yaw_rate=0.0, steer=0.0, max_abs_slip=0.0, valid=True)
        est.step(ax=1.0, moments=[9e9] * 4, loads=[4000.0] * 4, speed=10.0, ay=0.0, yaw_rate=0.0,
                 steer=0.0, max_abs_slip=0.0, valid=False)
    assert est.mass == before


def test_published_std_matches_the_spread_over_noise_seeds():
    """The coloured-noise std (no model-error floor) against 30 noise realisations."""
    errors, stds = [], []
    for seed in range(30):
        est = _drive(_estimator(model_error=1e-9, radius_tolerance=1e-9), 1920.0, seed=seed,
                     seconds=6.0)
        errors.append(est.mass - 1920.0)
        stds.append(est.std)
    spread = float(np.std(errors))
    assert 0.6 < spread / float(np.mean(stds)) < 1.5
    # the white-residual RLS covariance would claim several times less
    est = _drive(_estimator(), 1920.0, seconds=6.0)
    white = math.sqrt(est._rls.P) / (R0 - 2 * G / (4 * CZ) * est.mass)
    assert white < 0.5 * spread


def test_new_journey_after_a_long_standstill_keeps_the_estimate_as_prior():
    est = _drive(_estimator(), 1900.0)
    learned = est.mass
    for _ in range(3100):
        est.step(ax=0.0, moments=[0.0] * 4, loads=[4700.0] * 4, speed=0.0, ay=0.0, yaw_rate=0.0,
                 steer=0.0, max_abs_slip=0.0, valid=True)
    assert est.updates == 0 and est.mass == pytest.approx(learned)
    assert est.std == est.config.prior_std


def test_state_round_trip_and_bad_state_rejected():
    est = _drive(_estimator(), 1900.0)
    state = est.state()
    assert all(isinstance(v, float) for v in state.values())
    again = _estimator()
    again.restore(state, std_kg=est.std, mass_kg=est.mass)
    # the saved estimate is the prior of a fresh estimation, at least restore_std wide
    assert again.mass == pytest.approx(est.mass) and again.std == again.config.restore_std
    assert again.updates == 0 and not again.converged
    _drive(again, 1900.0, seconds=8.0)              # learns on from there
    assert again.converged and again.mass == pytest.approx(1900.0, rel=0.003)
    with pytest.raises(VehcanError, match="file says"):
        again.restore(state, mass_kg=est.mass + 300.0)   # the file contradicts itself
    with pytest.raises(VehcanError):
        again.restore({"theta": 1.0})
    with pytest.raises(VehcanError):
        again.restore({**state, "p": -1.0})


def test_config_checked():
    with pytest.raises(VehcanError):
        MassConfig(highpass_hz=2.0, lowpass_hz=1.0)
    with pytest.raises(VehcanError):
        MassConfig(baseline_s=0.0)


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


def test_one_lost_lateral_sample_does_not_stop_the_learning():
    """Issue 11 item 3: a missing yaw rate / a_y sample (a lost IMU frame) used to set the gate
    filters to inf; the next update made them NaN for good and no update ever passed the gate."""
    est = _estimator()
    _drive(est, 1920.0, seconds=0.5)
    est.step(ax=math.nan, moments=[0.0] * 4, loads=[4000.0] * 4, speed=10.0, ay=math.nan,
             yaw_rate=math.inf, steer=0.0, max_abs_slip=0.0, valid=False)
    _drive(est, 1920.0, seconds=8.0)
    assert est.healthy and est.updates > 300
    assert est.mass == pytest.approx(1920.0, rel=0.003) and est.converged


def test_a_long_lateral_gap_restarts_the_gate_filters_from_the_data():
    """After a gap longer than the gate filters' time constant they restart from the data (here
    a steady 3 m/s^2 corner), so the gate is shut at once, not after the filter has caught up."""
    est = _estimator()
    _drive(est, 1920.0, seconds=3.0)
    n = est.updates
    for _ in range(50):
        est.step(ax=1.0, moments=[0.0] * 4, loads=[4000.0] * 4, speed=10.0, ay=math.nan,
                 yaw_rate=math.nan, steer=0.0, max_abs_slip=0.0, valid=True)
    _drive(est, 1920.0, seconds=1.0, ay=3.0)
    assert est.updates == n, "no update with the restarted filters showing the corner"


def test_mass_at_its_saturation_is_reported_as_saturated():
    est = _drive(_estimator(), 3000.0)
    assert est.saturated and est.healthy
    assert not _drive(_estimator(), 1920.0).saturated


def test_a_wrong_restored_mass_is_corrected_within_the_journey():
    """Issue 11 item 8: a converged 2135 kg (forged or replayed frames) restored on a 1720 kg car
    used to be carried on with its tiny RLS covariance, and no amount of new data moved it."""
    poisoned = _drive(_estimator(), 2135.0)
    assert poisoned.converged
    est = _estimator()
    est.restore(poisoned.state(), mass_kg=poisoned.mass, std_kg=poisoned.std)
    _drive(est, 1720.0, seconds=8.0)
    assert est.mass == pytest.approx(1720.0, rel=0.01)


def test_a_short_gap_is_bridged_and_a_long_one_restarts():
    """A gap in the inputs (0.3 s, as a silent bus, at the start of an acceleration step) holds
    the band-pass; once the inputs are back and the observers have settled it goes on, so the
    estimate keeps learning from the step across the gap, without bias from the restart."""
    bridged = _drive(_estimator(), 1920.0, gap=(4.0, 0.3))
    assert bridged.mass == pytest.approx(1920.0, rel=0.002) and bridged.converged
    assert bridged._gap_s == 0.0 and bridged._armed
    long_gap = _estimator()
    _drive(long_gap, 1920.0, seconds=5.35, gap=(4.0, 1.2))     # longer than max_bridge_s
    assert not long_gap._armed, "restarts at the next straight phase"


def test_the_published_1_sigma_carries_the_tolerance_of_the_rolling_radius():
    """A tyre 1 % larger than its spec reads as a ~1.1 % heavier car however long the drive; the
    published 1-sigma says so (the spec radius's tolerance is part of it), and 'converged' means
    the 2-sigma band is within 2 % of the estimate: with a spec sheet's radius (2.9 %) never,
    however much the drive has taught (`learnt`); with a measured one, yes."""
    from vehcan.estimators.tolerances import ToleranceConfig

    spec = _drive(_estimator(radius_tolerance=ToleranceConfig().rolling_radius), 1920.0,
                  radius_scale=1.01)
    error = spec.mass - 1920.0
    assert 0.007 < error / 1920.0 < 0.014                 # the radius error, not noise
    assert abs(error) < 2.0 * spec.std and spec.std >= 0.029 * spec.mass
    assert not spec.converged and spec.learnt()[1]        # learnt all it can, still not known
    assert spec.learnt()[0] < 0.003 * spec.mass
    calibrated = _drive(_estimator(), 1920.0, radius_scale=1.003)
    assert calibrated.converged and abs(calibrated.mass - 1920.0) < 2.0 * calibrated.std
    bare = _drive(_estimator(radius_tolerance=1e-9), 1920.0, radius_scale=1.01)
    assert abs(bare.mass - 1920.0) > 4.0 * bare.std       # without it: a confident wrong number
