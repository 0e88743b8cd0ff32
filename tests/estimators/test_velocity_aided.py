"""The accelerometer-aided V_x (vehcan/estimators/velocity_aided.py) on synthetic straight-line
driving: every wheel spinning at once, a long stretch without a rolling wheel, the return of one,
bad data, a lost accelerometer; and the old wheel-only estimate on the same data for contrast."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vehcan.config import SensorConfig
from vehcan.estimators.velocity import VelocityEstimator, VelocityGeometry
from vehcan.estimators.velocity_aided import AidedVelocityConfig, AidedVelocityEstimator

R, TRACK, DT = 0.3, 1.5, 0.01
FZ = (4000.0,) * 4
S = SensorConfig()


def _aided(**config) -> AidedVelocityEstimator:
    return AidedVelocityEstimator(wheel_radius=R, track_front=TRACK, track_rear=TRACK,
                                  accel_var=S.accel_var, wheel_speed_var=S.wheel_speed_var,
                                  gyro_var=S.gyro_var, config=AidedVelocityConfig(**config))


class Drive:
    """A car on a straight road: true speed u (m/s), acceleration a (m/s^2); the wheels read
    (1 + excess_i) u and carry the force fraction util_i of their load; sensor noise seeded."""

    def __init__(self, u0: float, seed: int = 0, accel_bias: float = 0.0) -> None:
        self.u, self.rng, self.bias = u0, np.random.default_rng(seed), accel_bias
        self.aided = _aided()
        self.old = VelocityEstimator(geometry=VelocityGeometry(track_front=TRACK,
                                                               track_rear=TRACK, wheel_radius=R))
        self.excess = [0.0] * 4
        self.ax_ok = True

    def step(self, a: float, excess=(0.0,) * 4, util=(0.05,) * 4, omega_override=None):
        """Advance by DT at acceleration a; the wheels' excess speed ratio moves to ``excess``
        (a spin-up takes about 0.1 s: rate-limited). Returns (aided vx, valid, old vx)."""
        self.u += a * DT
        rate = 3.0 * DT                        # excess ratio per sample during a spin-up
        prev = list(self.excess)
        self.excess = [p + max(-rate, min(rate, e - p)) for p, e in zip(prev, excess)]
        omega = [(1.0 + e) * self.u / R + self.rng.normal(0.0, math.sqrt(S.wheel_speed_var))
                 for e in self.excess]
        if omega_override is not None:
            omega = omega_override
        omega_dot = [((1.0 + e) * self.u - (1.0 + p) * (self.u - a * DT)) / DT / R
                     for e, p in zip(self.excess, prev)]
        ax = a + self.bias + self.rng.normal(0.0, math.sqrt(S.accel_var))
        slip = [min(e, 0.3) * 0.05 for e in self.excess]      # the slip filter sees little of it
        fx = [uu * f for uu, f in zip(util, FZ)]
        ones = (True,) * 4
        wheel_vx, wheel_ok, _, _ = self.old.step_values(
            tuple(omega), tuple(omega_dot), 0.0, (0.0, 0.0), tuple(slip), ones, ones, DT)
        vx, ok = self.aided.step(tuple(omega), tuple(omega_dot), ones, ones, tuple(slip),
                                 (0.003,) * 4, ones, tuple(fx), ones, FZ, 0.0, 0.0, (1.0, 1.0),
                                 ax, self.ax_ok, 0.002, wheel_vx, wheel_ok, DT)
        return vx, ok, wheel_vx


def test_all_wheel_spin_follows_the_accelerometer_not_the_wheels():
    d = Drive(10.0)
    for _ in range(300):                        # 3 s of rolling wheels: b and u settle
        d.step(1.0)
    errors, old_errors, sigmas = [], [], []
    for _ in range(300):                        # 3 s: every wheel 30 % fast, the car at 1 m/s^2
        vx, ok, old = d.step(1.0, excess=(0.3,) * 4, util=(0.3,) * 4)
        assert ok
        errors.append(vx - d.u)
        old_errors.append(old - d.u)
        sigmas.append(d.aided.std)
    errors, sigmas = np.abs(errors), np.array(sigmas)
    assert np.all(errors <= 3.0 * sigmas)       # within its own 3-sigma throughout
    assert errors.max() < 0.1                   # m/s, over 3 s of dead reckoning
    assert np.min(old_errors[50:]) > 2.0        # the wheel-only estimate reads the spin
    assert d.aided.used == (False,) * 4


def test_dead_reckoning_uncertainty_grows_as_documented_and_goes_invalid():
    """Without a wheel, P_uu(t) = P_uu - 2 P_ub t + P_bb t^2 + q_b t^3 / 3 (+ the small white
    terms); the estimate is valid while sqrt(P_uu) <= max(0.3 m/s, 2 % of u), and its error
    (an accelerometer bias of 0.05 m/s^2 that b has learnt) stays within 3 sigma while valid."""
    d = Drive(20.0, accel_bias=0.05)
    for _ in range(1000):                       # 10 s at constant speed: b learnt
        d.step(0.0)
    f, c = d.aided, d.aided.config
    q_b = c.bias_rate_std ** 2 / c.bias_rate_window_s
    white = S.accel_var * DT + 2 * c.correlation_s * (9.80665 * 0.002) ** 2   # pitch_std 2 mrad
    t, went_invalid, start = 0.0, None, None
    for k in range(6000):                       # up to 60 s with every wheel locked / spinning
        vx, ok, _ = d.step(0.0, excess=(0.3,) * 4, util=(0.3,) * 4)
        if start is None:
            if not any(f.used):                 # from the first sample without a wheel
                start, p0, pub, pbb = k, f._puu, f._pub, f._pbb
            continue
        t += DT
        if k == start + 500:
            expected = p0 - 2 * pub * t + pbb * t * t + q_b * t ** 3 / 3 + white * t
            assert f.std == pytest.approx(math.sqrt(expected), rel=0.02)
        if ok:
            assert abs(vx - d.u) <= 3.0 * f.std
        elif went_invalid is None:
            went_invalid = t
            assert f.std > max(0.3, 0.02 * abs(vx))
    assert went_invalid is not None and 2.0 < went_invalid < 60.0


def test_comes_back_to_the_wheels_when_one_rolls_freely():
    d = Drive(20.0, accel_bias=0.3)             # a bias b has not learnt: the estimate drifts
    for _ in range(50):
        d.step(0.0)
    d.aided._b, d.aided._pbb = 0.0, 0.5 ** 2    # forget it: as after a start on a grade
    ok = True
    for _ in range(3000):
        # all wheels locked-ish: they carry a braking force (as locking wheels do)
        _, ok, _ = d.step(0.0, excess=(-0.2,) * 4, util=(-0.5,) * 4)
        if not ok:
            break
    assert not ok
    # the rear-left wheel rolls freely again (no force, its true speed)
    for k in range(20):
        vx, ok, _ = d.step(0.0, excess=(-0.2, -0.2, 0.0, -0.2), util=(-0.5, -0.5, 0.02, -0.5))
    assert ok and abs(vx - d.u) < 0.1
    assert d.aided.used == (False, False, True, False)


def test_a_launch_whose_wheels_need_an_implausible_bias_goes_invalid():
    """An all-wheel-drive launch on a low-mu road with b not yet learnt: traction control holds
    every wheel 48 % fast from the start (the campaign's accel-brake at mu 0.33). The wheels
    would need b below -1 m/s^2; the filter refuses them and goes out invalid, instead of
    following them (25 % high and valid, before the bound)."""
    d = Drive(0.5)
    d.aided.reset()
    errors, valid = [], []
    for _ in range(800):                         # 8 s at 2.7 m/s^2
        vx, ok, _ = d.step(2.7, excess=(0.48,) * 4, util=(0.3,) * 4)
        errors.append(vx - d.u)
        valid.append(ok)
    c = d.aided.config
    # refused, as needing an implausible bias, or kept out as spun up to their peak (test 4)
    assert d.aided.implausible > 0 or any(d.aided.at_peak)
    assert abs(d.aided.bias) <= 2.0 * c.bias_prior_std
    last_valid = max(k for k, ok in enumerate(valid) if ok)
    assert last_valid < 300                      # invalid within 3 s of the launch, and stays so
    assert abs(errors[last_valid]) < 3.0         # m/s; the wheels are 8 m/s fast by then


def test_a_non_finite_or_absurd_input_never_latches():
    d = Drive(15.0)
    for _ in range(200):
        d.step(0.0)
    bad = [1e308, 1e308, 1e308, 1e308]          # finite, but every product overflows
    vx, ok, _ = d.step(0.0, omega_override=bad)
    assert not ok                               # the state overflowed: reset, invalid
    for _ in range(5):
        vx, ok, _ = d.step(0.0)
    assert ok and abs(vx - d.u) < 0.05          # restarted from the data
    d.aided._u = math.nan                       # a broken state: the next sample restarts
    vx, ok, _ = d.step(0.0)
    assert not ok
    for _ in range(5):
        vx, ok, _ = d.step(0.0)
    assert ok and abs(vx - d.u) < 0.05
    vx, ok, _ = d.step(0.0, omega_override=[math.nan] * 4)   # missing wheels: integrates a_x
    assert ok and abs(vx - d.u) < 0.05


def test_without_the_accelerometer_it_is_the_wheel_estimate():
    d = Drive(15.0)
    for _ in range(100):
        d.step(0.0)
    d.ax_ok = False
    for _ in range(10):
        vx, ok, old = d.step(0.0)
        assert ok and vx == old and math.isnan(d.aided.std)
    d.ax_ok = True                               # restarts from the wheels
    vx, ok, old = d.step(0.0)
    assert ok and abs(vx - d.u) < 0.05


def test_config_rejects_nonsense():
    from vehcan.errors import VehcanError

    with pytest.raises(VehcanError, match="gate"):
        AidedVelocityConfig(gate=-1.0)
    with pytest.raises(VehcanError, match="accel_var"):
        AidedVelocityEstimator(wheel_radius=R, track_front=TRACK, track_rear=TRACK,
                               accel_var=0.0, wheel_speed_var=1e-4, gyro_var=0.01)


def test_wheels_seen_spinning_up_stay_out_until_they_roll_freely():
    """Traction control on ice: every wheel spins up, then is held 25 % fast while
    it carries 8 % of its load, the force of a tyre rolling on a dry road. The spin-up latches
    each wheel as at its road's peak: when the dead-reckoned speed loses its bound, the filter
    does not restart from those wheels (it did from any wheel under 10 % utilisation: V_x 25 %
    high and valid); it comes back once a wheel rolls freely."""
    d = Drive(6.0)
    for _ in range(300):                        # 3 s of rolling: b and u settle
        d.step(0.5, util=(0.02,) * 4)
    f = d.aided
    for _ in range(30):                         # the spin-up (0.3 s)
        d.step(0.5, excess=(0.25,) * 4, util=(0.08,) * 4)
    assert f.at_peak == (True,) * 4 and f.peak
    wrong_valid = 0
    for _ in range(2000):                       # 20 s held at slip 0.2: the bound is lost
        vx, ok, _ = d.step(0.5, excess=(0.25,) * 4, util=(0.08,) * 4)
        wrong_valid += ok and abs(vx - d.u) > 3.0 * f.std
    assert wrong_valid == 0
    assert not ok                               # dead-reckoned beyond its bound: invalid
    for _ in range(40):                         # the driver lifts: the wheels roll freely
        vx, ok, _ = d.step(0.0, util=(0.02,) * 4)
    assert ok and abs(vx - d.u) < 0.1 and not f.peak


def test_a_spin_up_shorter_than_peak_samples_is_latched_by_what_the_wheel_gained():
    """A laden traction-control launch at mu 0.24: all four wheels spin up within three samples
    (below `peak_samples`) and then follow a_x at slip 0.25; V_x was valid 23-35 % high. The
    speed a wheel gains on the car in such a run (0.15 m/s) latches it as well."""
    d = Drive(2.0)
    for _ in range(300):
        d.step(0.5, util=(0.02,) * 4)
    f, a = d.aided, 0.5
    assert f.config.peak_samples > 3

    def step(ratio, ratio_rate):
        d.u += a * DT
        w = (ratio * d.u / R,) * 4
        wd = ((ratio * a + ratio_rate * d.u) / R,) * 4
        return f.step(w, wd, (True,) * 4, (True,) * 4, (0.01,) * 4, (0.003,) * 4, (True,) * 4,
                      tuple(0.15 * z for z in FZ), (True,) * 4, FZ, 0.0, 0.0, (1.0, 1.0), a, True,
                      0.002, ratio * d.u, True, DT)

    for k in range(3):                                   # 8 % a sample: 0.5 m/s in 30 ms
        step(1.0 + 0.08 * (k + 1), 0.08 / DT)
    assert f.at_peak == (True,) * 4, "latched within the three samples"
    wrong_valid = 0
    for _ in range(300):                                 # then following a_x at slip 0.24
        vx, ok = step(1.24, 0.0)
        wrong_valid += ok and abs(vx - d.u) > 3.0 * f.std
    assert wrong_valid == 0


def test_one_sample_of_a_transient_against_the_force_is_no_peak():
    """The force observer's w_dot at a launch from rest swings for a sample or two; a wheel is
    latched only after `peak_samples` in a row, in the direction of its force."""
    d = Drive(8.0)
    for _ in range(100):
        d.step(0.0, util=(0.02,) * 4)
    w = [8.0 / R] * 4
    d.aided.step(tuple(w), (-40.0,) * 4, (True,) * 4, (True,) * 4, (0.0,) * 4, (0.003,) * 4,
                 (True,) * 4, (600.0,) * 4, (True,) * 4, FZ, 0.0, 0.0, (1.0, 1.0), 0.0, True,
                 0.002, 8.0, True, DT)       # decelerating wheels under a driving force
    assert not d.aided.peak


def test_an_ay_offset_at_walking_pace_is_no_slide():
    """The leaky v_y integrates an a_y offset (a sensor bias, a laden car's static roll) to
    offset x leak: 0.2 m/s^2 held it at 0.2 m/s, a 'slide' at 2 m/s (8 % of u), and the
    filter handed out the wheels' speed for the whole launch."""
    f = _aided()
    u = 2.0
    for _ in range(300):
        w = (u / R,) * 4
        f.step(w, (0.0,) * 4, (True,) * 4, (True,) * 4, (0.0,) * 4, (0.003,) * 4, (True,) * 4,
               (80.0,) * 4, (True,) * 4, FZ, 0.0, 0.2, (1.0, 1.0), 0.0, True, 0.002, u, True, DT)
    assert math.isfinite(f.std)                 # the filter runs: no slide


def test_the_wheel_speed_handed_out_needs_a_wheel_not_at_its_peak():
    """Without the accelerometer the output is the wheel-based speed: not valid while all four
    wheels have been seen spinning up and none has rolled freely since (it read the spin)."""
    d = Drive(6.0)
    for _ in range(100):
        d.step(0.5, util=(0.02,) * 4)
    for _ in range(30):                         # the spin-up latches all four
        d.step(0.5, excess=(0.25,) * 4, util=(0.08,) * 4)
    d.ax_ok = False
    vx, ok, old = d.step(0.5, excess=(0.25,) * 4, util=(0.08,) * 4)
    assert vx == old and not ok
    d.ax_ok = True
    for _ in range(20):                         # the wheels roll freely again: the latch clears
        d.step(0.0, util=(0.02,) * 4)
    assert not any(d.aided.at_peak)


def test_every_believed_wheel_outside_the_gate_together_reopens_the_bias():
    """A car rolling at power-on (released on a 5 % grade) teaches b that sample's acceleration:
    the launch dead-reckons on it below 3 m/s (no loaded wheel is a measurement there), and past
    it the innovation gate, sized by the filter's own small 1-sigma, rejected all four loaded
    wheels for the rest of the drive (14 % low, valid). After `disagree_s` of every believed
    wheel outside on the same side the filter restarts from them with b reopened."""
    d = Drive(0.0)
    for _ in range(100):                                # parked: b measured (0)
        d.step(0.0)
    f = d.aided
    f._b = 0.5                                          # ... as if the rest had been a launch
    errors, valid = [], []
    for _ in range(500):                                # 5 s at 2 m/s^2, loaded wheels
        vx, ok, _ = d.step(2.0, util=(0.3,) * 4)
        errors.append(abs(vx - d.u))
        valid.append(ok)
    assert max(errors[:140]) > 0.4                      # the spoilt b below 3 m/s ...
    assert valid[-1] and errors[-1] < 0.1               # ... and the speed right again
    k = next(i for i in range(140, 500) if errors[i] < 0.1)
    assert k < 250                                      # within ~1 s of the wheels' 3 m/s
    assert f.bias_std > 0.05 or abs(f.bias) < 0.1       # b reopened (or relearnt)


def test_dead_reckoning_from_the_wheels_carries_their_radius_error_at_their_speed():
    """Every wheel reads (1 + e) u on tyres e off the spec radius; a stop dead-reckoned from the
    wheels' last speed U keeps the e U it took over (22 m/s on tyres 3.7 % small ended 1.0 m/s
    off at 4 m/s, where the published e u was 0.16): the radius's share of the 1-sigma is e U."""
    from vehcan.estimators.publication import _vx_std

    f = _aided()
    f.radius_tolerance, f.std, f.wheel_speed = 0.03, 0.1, 22.0
    assert _vx_std(f, 4.0) == pytest.approx(math.hypot(0.1, 0.03 * 22.0))
    f.std = math.nan                             # the wheels' own speed: e of that speed
    assert _vx_std(f, 4.0) == pytest.approx(math.hypot(
        math.hypot(f.config.std_abs, f.fallback_rel * 4.0), 0.03 * 4.0))


def test_a_standing_car_is_known_to_the_wheels_threshold_not_to_their_noise():
    """Wheels below `standstill_speed` say only that: a held car creeps on its tyres on a grade
    (1 cm/s in the plant), which a 1-sigma of the wheel-speed noise (3 mm/s) called 3 sigma off."""
    f = _aided()
    for _ in range(200):
        vx, ok = f.step((0.0,) * 4, (0.0,) * 4, (True,) * 4, (True,) * 4, (0.0,) * 4, (0.003,) * 4,
                        (True,) * 4, (0.0,) * 4, (True,) * 4, FZ, 0.0, 0.0, (1.0, 1.0), 0.0, True,
                        0.002, 0.0, True, DT)
    assert ok and vx == 0.0
    assert f.std >= f.config.standstill_speed > math.sqrt(S.wheel_speed_var) * R
