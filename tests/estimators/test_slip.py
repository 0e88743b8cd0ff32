"""Slip-ratio UKF (paper eqs. 3-6) on synthetic, kinematically consistent data with known slip."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vehcan.errors import VehcanError
from vehcan.estimators.slip import SlipConfig, SlipEstimator, modal_friction, modal_slope

R = 0.30        # m, rolling radius
I = 1.0         # kg m^2
FZ = 4000.0     # N per wheel
DT = 0.01       # s
G = 9.81


def tyre(slip: np.ndarray, peak: float = 1.0) -> np.ndarray:
    """'True' tyre, deliberately NOT the filter's tanh: a Magic-Formula-like curve with slope
    B C D = 20 per unit slip at the origin and peak D (1.0 dry, 0.6 wet)."""
    c, d = 1.65, peak
    b = 20.0 / (c * d)
    return d * np.sin(c * np.arctan(b * slip))


class Drive:
    """Straight-line run: v(t) = v0 + ax t, wheel slips lam(t) prescribed; returns the inputs the
    filter would get, with measurement noise from a seeded generator."""

    def __init__(self, v0: float, ax: float, seed: int = 1, peak: float = 1.0) -> None:
        self.v, self.ax, self.t, self.peak = v0, ax, 0.0, peak
        self.rng = np.random.default_rng(seed)

    def sample(self, lam: np.ndarray, lam_dot: np.ndarray | None = None):
        lam_dot = np.zeros(4) if lam_dot is None else lam_dot
        omega = self.v * (1.0 + lam) / R
        omega_dot = (self.ax * (1.0 + lam) + self.v * lam_dot) / R        # d/dt of eq. 2 inverted
        torque = FZ * tyre(lam, self.peak) * R + I * omega_dot                        # eq. 5
        noisy = dict(
            torque=torque + self.rng.normal(0.0, 5.0, 4),
            omega=omega + self.rng.normal(0.0, 0.01, 4),
            omega_dot=omega_dot + self.rng.normal(0.0, 1.0, 4),
            fz=FZ * (1.0 + self.rng.normal(0.0, 0.02, 4)),
            ax=self.ax + self.rng.normal(0.0, math.sqrt(0.0003475)),
            valid=np.ones(4, bool), dt=DT)
        self.v += self.ax * DT
        self.t += DT
        return noisy


def run(est: SlipEstimator, drive: Drive, lam_of_t, seconds: float, road=None):
    out = []
    for _ in range(int(round(seconds / DT))):
        lam, lam_dot = lam_of_t(drive.t)
        out.append((drive.t, lam, *est.step(**drive.sample(lam, lam_dot), road=road)))
    return out


def make() -> SlipEstimator:
    return SlipEstimator(wheel_radius=R, wheel_inertia=I)


def test_modal_curve_shape():
    # slope 20 at the origin, odd, saturates at the nominal peak, slope falls towards the peak
    assert modal_slope(0.0, 20.0, 1.0) == pytest.approx(20.0)
    assert modal_friction(-0.01, 20.0, 1.0) == pytest.approx(-modal_friction(0.01, 20.0, 1.0))
    assert modal_friction(0.01, 20.0, 1.0) == pytest.approx(0.2, rel=0.02)
    assert 0.99 < modal_friction(0.5, 20.0, 1.0) < 1.0
    assert modal_slope(0.05, 20.0, 1.0) < 0.5 * 20.0


def test_recovers_constant_slip_per_wheel():
    # driving, driving less, braking, nearly free rolling; the car accelerates at g * mean(C)
    lam = np.array([0.02, 0.01, -0.015, 0.005])
    drive = Drive(v0=15.0, ax=G * float(np.mean(tyre(lam))))
    est = make()
    out = run(est, drive, lambda t: (lam, None), 1.5)
    for t, truth, slip, std, valid in out:
        assert np.all(np.isfinite(slip)) and np.all(np.isfinite(std))
        if t >= 1.0:
            assert np.all(np.abs(slip - truth) < 0.005), (t, slip)
            assert valid.all() and np.all(std < 0.01)
    # the prior is lambda = 0, so a filter that ignores the torque fails wheels 0 and 2 above; and
    # the mean error is far inside the bound (the true tyre is not the filter's modal curve)
    late = np.array([slip - truth for t, truth, slip, _, _ in out if t >= 1.0])
    assert np.all(np.mean(np.abs(late), axis=0) < 0.002)


def test_tracks_a_slip_step():
    drive = Drive(v0=15.0, ax=1.0, seed=2)
    est = make()
    # step of every wheel's slip at t = 1 s (the wheels jump, the observer's w_dot does not see it)
    step = lambda t: (np.full(4, 0.005 if t < 1.0 else 0.02), None)  # noqa: E731
    out = run(est, drive, step, 1.5)
    before = [o for o in out if 0.8 <= o[0] < 1.0]
    after = [o for o in out if o[0] >= 1.2]
    assert all(np.all(np.abs(o[2] - 0.005) < 0.003) for o in before)
    assert all(np.all(np.abs(o[2] - 0.02) < 0.003) for o in after)


def test_wet_road_same_config():
    # peak 0.6, same slip stiffness: at small slip the modal curve still holds (no retuning)
    lam = np.array([0.015, 0.01, -0.01, 0.005])
    drive = Drive(v0=15.0, ax=2.0, seed=8, peak=0.6)
    est = make()
    out = run(est, drive, lambda t: (lam, None), 1.5)
    _, truth, slip, _, valid = out[-1]
    assert valid.all() and np.all(np.abs(slip - truth) < 0.002), slip


def test_beyond_trust_region_kinematics_carry():
    """lambda = 0.03 with slope 20 means Fx/Fz ~ 0.55 > trust_ratio * mu_n: the update is skipped,
    and eq. 3 driven by w_dot and a_x has to carry the slip ramp on its own."""
    drive = Drive(v0=15.0, ax=3.0, seed=3)
    est = make()

    def ramp(t):
        if t < 1.0:
            return np.full(4, 0.015), np.zeros(4)
        if t < 1.5:
            return np.full(4, 0.015 + 0.05 * (t - 1.0)), np.full(4, 0.05)
        return np.full(4, 0.04), np.zeros(4)

    out = run(est, drive, ramp, 2.5)
    std_trusted = out[99][3]
    assert est.gated.all()
    t, truth, slip, std, valid = out[-1]
    assert np.all(np.abs(slip - 0.04) < 0.005), slip
    assert np.all(std > std_trusted)          # honest: uncertainty grows without measurements


def test_holds_zero_and_invalid_below_min_speed():
    est = make()
    drive = Drive(v0=2.0, ax=0.0, seed=4)
    out = run(est, drive, lambda t: (np.full(4, 0.05), None), 0.5)
    for _, _, slip, std, valid in out:
        assert np.all(slip == 0.0) and not valid.any() and np.all(np.isfinite(std))


def test_bad_data_marks_invalid_and_recovers():
    lam = np.array([0.02, 0.01, -0.01, 0.015])
    drive = Drive(v0=15.0, ax=2.0, seed=5)
    est = make()
    run(est, drive, lambda t: (lam, None), 1.0)
    held = est.slip.copy()
    for k in range(30):
        s = drive.sample(lam)
        s["torque"][0] = np.nan
        s["omega"][1] = np.inf
        s["valid"][2] = False
        if k % 10 == 0:
            s["ax"] = np.nan                           # the shared input: every wheel is bad
        slip, std, valid = est.step(**s)
        assert np.all(np.isfinite(slip)) and np.all(np.isfinite(std))
        assert not valid[:3].any()
        assert np.allclose(slip[:3], held[:3])         # held, not corrupted
        assert valid[3] == (k % 10 != 0)
    assert est.resets == 0                             # bad inputs never reached the state
    out = run(est, drive, lambda t: (lam, None), 0.5)
    _, truth, slip, std, valid = out[-1]
    assert valid.all() and np.all(np.abs(slip - truth) < 0.005)


def test_non_finite_state_resets_and_counts():
    drive = Drive(v0=15.0, ax=0.0, seed=6)
    est = make()
    run(est, drive, lambda t: (np.full(4, 0.01), None), 0.3)
    s = drive.sample(np.full(4, 0.01))
    s["omega_dot"][0] = 1e308                          # finite input that overflows eq. 3
    slip, std, valid = est.step(**s)
    assert est.resets == 1 and not valid[0] and slip[0] == 0.0
    assert np.all(np.isfinite(slip)) and np.all(np.isfinite(std)) and valid[1:].all()


def test_loaded_radius_is_the_lever_arm():
    # with r_l != r the torque-to-force conversion must use r_l, or the slip comes out biased
    rl = 0.24
    lam = np.full(4, 0.015)
    est = SlipEstimator(wheel_radius=R, wheel_inertia=I, loaded_radius=rl)
    drive = Drive(v0=15.0, ax=2.0, seed=7)
    for _ in range(150):
        s = drive.sample(lam)
        s["torque"] = s["torque"] - FZ * tyre(lam) * (R - rl)      # torque arm is r_l, not r
        slip, _, _ = est.step(**s)
    assert np.all(np.abs(slip - lam) < 0.0015)   # using r instead of r_l would read 20 % less slip


@pytest.mark.parametrize("field, value", [("trust_ratio", 2.0), ("min_speed", -1.0),
                                          ("slip_stiffness", float("nan")),
                                          ("peak_friction_low", 1.5), ("fz_rel_std", "5 %")])
def test_config_range_checks_name_the_field(field, value):
    with pytest.raises(VehcanError, match=field):
        SlipConfig(**{field: value})


def test_constructor_rejects_bad_geometry():
    with pytest.raises(VehcanError, match="wheel_inertia"):
        SlipEstimator(wheel_radius=0.3, wheel_inertia=0.0)


def test_a_state_driven_to_its_clip_restarts_from_the_data():
    """Issue 11 item 6: wheel accelerations no tyre can give (a wheel 'spinning up' at 300 rad/s^2
    under a small torque) drove the state to the +-0.5 clip, where the flat curve gates every
    update: the slip stayed there, published valid for ~1.5 s after clean data returned, then
    invalid until standstill. Now a state at its clip is never valid and restarts from the data."""
    est = make()
    v, ones = 15.0, np.ones(4)
    for _ in range(100):                        # 1 s of impossible wheel dynamics
        slip, _, valid = est.step(torque=ones * 50.0, omega=ones * v / R, omega_dot=ones * 300.0,
                                  fz=ones * FZ, ax=0.0, valid=np.ones(4, bool), dt=DT)
        assert not (valid & (np.abs(slip) >= est.config.slip_limit)).any(), "valid at the clip"
    drive = Drive(v0=v, ax=0.0)
    out = run(est, drive, lambda t: (np.full(4, 0.01), np.zeros(4)), 1.0)
    _, _, slip, _, valid = out[-1]
    assert valid.all() and slip == pytest.approx(np.full(4, 0.01), abs=0.005)
    for _, lam, slip, _, valid in out:
        assert not (valid & (np.abs(slip - lam) > 0.03)).any(), "valid but wrong after the restart"


def _published_after(est: SlipEstimator, lam: np.ndarray, peak: float, road=None):
    drive = Drive(v0=15.0, ax=G * float(np.mean(tyre(lam, peak))), seed=5, peak=peak)
    out = run(est, drive, lambda t: (lam, None), 1.5, road)
    _, truth, slip, std, valid = out[-1]
    pub_std, pub_ok = est.published(tuple(slip.tolist()), tuple(std.tolist()),
                                    tuple(valid.tolist()))
    return truth, slip, std, valid, np.array(pub_std), np.array(pub_ok)


def test_the_published_sigma_keeps_what_averaging_cannot_remove():
    est = make()
    c = est.config
    truth, slip, std, valid, pub_std, pub_ok = _published_after(est, np.array([0.0, 0.004, -0.004, 0.008]), 1.0)
    assert valid.all() and pub_ok.all()
    assert np.all(pub_std >= c.offset_std) and np.all(pub_std > std)     # the zero-force slip
    assert np.all(np.abs(slip - truth) <= 2.0 * pub_std)


def test_a_force_the_lowest_road_cannot_carry_leaves_the_slip_unknown():
    # normalised force ~0.38: on a dry road slip ~0.02, on a road of 0.3 no slip carries it
    lam = np.array([0.02, 0.02, 0.02, 0.02])
    truth, slip, std, valid, pub_std, pub_ok = _published_after(make(), lam, 1.0, road=(0.4, 0.3))
    assert not pub_ok.any() and np.all(np.isinf(pub_std))
    # on the filter's own lowest road (wet, 0.6) it is a slip of ~0.025: valid, and wider
    _, _, _, _, wet_std, wet_ok = _published_after(make(), lam, 1.0)
    truth, slip, _, _, dry_std, dry_ok = _published_after(make(), lam, 1.0, road=(1.0, 0.9))
    assert wet_ok.all() and dry_ok.all() and np.all(wet_std > dry_std)
    assert np.all(np.abs(slip - truth) <= 2.0 * dry_std)


def test_what_goes_out_allows_ice_while_the_road_is_unknown():
    """On a road of 0.19 a force of 0.135 of the load read as a slip of 0.007 +- 0.002,
    published valid, where the front-left tyre was at 0.02. What goes out (``any_road``) allows the
    lowest road nothing rules out, ice (``lowest_road_mu`` 0.1), while mu-hat is not valid: no
    slip carries that force there. The aided V_x's bound (the wet road) is unchanged."""
    est = make()
    lam = np.array([0.0068] * 4)                       # force ~0.135 on the dry curve
    truth, slip, std, valid, wet_std, wet_ok = _published_after(est, lam, 1.0)
    assert wet_ok.all() and np.all(wet_std < 0.005)
    out_std, out_ok = est.published(tuple(slip.tolist()), tuple(std.tolist()),
                                    tuple(valid.tolist()), any_road=True)
    assert not any(out_ok) and all(math.isinf(s) for s in out_std)
    small = np.array([0.002] * 4)                      # force ~0.04: bounded on ice too
    est = make()
    truth, slip, std, valid, _, _ = _published_after(est, small, 1.0)
    out_std, out_ok = est.published(tuple(slip.tolist()), tuple(std.tolist()),
                                    tuple(valid.tolist()), any_road=True)
    assert all(math.isfinite(s) for s in out_std)


def test_a_gated_wheel_is_not_published_valid():
    drive = Drive(v0=15.0, ax=3.0, seed=3)
    est = make()
    out = run(est, drive, lambda t: (np.full(4, 0.04), None), 1.0)
    _, _, slip, std, valid = out[-1]
    assert est.gated.all()
    _, ok = est.published(tuple(slip.tolist()), tuple(std.tolist()), tuple(valid.tolist()))
    assert not any(ok)


def _ramp_to(peak: float, share: float, road):
    """The slip ramped over 1 s to where the tyre of ``peak`` gives ``share`` of that peak, then
    held 2 s: (|error| after the ramp, valid flags, published 1-sigma) per sample and wheel."""
    lam_hold = 1.4 / (20.0 / (1.65 * peak)) * 0.5            # a bracket below the tyre's peak
    lo, hi = 0.0, 2.0 * lam_hold
    for _ in range(60):                                       # bisect tyre(lam) = share peak
        lam_hold = 0.5 * (lo + hi)
        lo, hi = (lam_hold, hi) if tyre(np.array([lam_hold]), peak)[0] < share * peak else (lo, lam_hold)
    est, drive = make(), Drive(v0=15.0, ax=0.0, seed=5, peak=peak)
    err, ok, sd = [], [], []
    for k in range(300):
        t = k * DT
        lam = np.full(4, lam_hold * min(t, 1.0))
        drive.ax = G * float(np.mean(tyre(lam, peak)))
        slip, std, valid = est.step(**drive.sample(lam, np.full(4, lam_hold if t < 1.0 else 0.0)),
                                    road=road)
        pub_std, pub_ok = est.published(tuple(slip.tolist()), tuple(std.tolist()),
                                        tuple(valid.tolist()))
        if t > 1.0:
            err.append(np.abs(slip - lam)), ok.append(pub_ok), sd.append(pub_std)
    return lam_hold, np.array(err), np.array(ok, bool), np.array(sd)


@pytest.mark.parametrize("share", [0.6, 0.8])
def test_a_known_low_road_is_read_through_its_own_curve(share):
    """Issue 13 item 1: on a road of 0.4 the dry curve reads a force of 0.8 of its peak as a slip
    20 % too small, published valid; with the road known (0.4, lowest 0.34) the curve is that
    road's and the gate skips the updates past 83 % of the lowest road, where the kinematic
    prediction carries: the mean error less than half the dry curve's, valid only within 2 sigma."""
    lam, dry_err, dry_ok, _ = _ramp_to(0.4, share, None)
    _, err, ok, sd = _ramp_to(0.4, share, (0.4, 0.34))
    assert dry_ok.all() and err.mean() < 0.5 * dry_err.mean()
    assert np.all(err[ok] <= 2.0 * sd[ok])
    if share == 0.6:
        assert ok.all() and err.max() < 0.0015   # below the gate: its curve updates, valid
    else:
        assert dry_err.mean() > 0.15 * lam and err.mean() < 0.05 * lam
        assert not ok.any()       # past the gate the update is skipped: not published valid


def test_a_known_dry_road_keeps_the_slip_valid_further_up_its_curve():
    """The dry curve's own gate sits at half its (assumed) peak; a valid friction estimate of a
    dry road (1.0, lowest 0.9) lets the update run to 83 % of that lowest road."""
    _, dry_err, dry_ok, _ = _ramp_to(1.0, 0.6, None)
    _, err, ok, sd = _ramp_to(1.0, 0.6, (1.0, 0.9))
    assert dry_ok[-100:].sum() == 0 and ok.all()
    assert err.max() < 0.002 and np.all(err <= 2.0 * sd)


@pytest.mark.parametrize("road", [(math.nan, math.nan), (0.4, math.inf), (0.4,), "0.4"])
def test_a_road_that_is_not_two_finite_numbers_is_the_dry_curve(road):
    """Bad data from the friction side never reaches the kernel: the filter runs the dry curve."""
    lam = np.array([0.01, 0.005, -0.01, 0.0])
    dry = run(make(), Drive(v0=15.0, ax=0.5), lambda t: (lam, None), 0.5)
    bad = run(make(), Drive(v0=15.0, ax=0.5), lambda t: (lam, None), 0.5, road)
    for a, b in zip(dry, bad):
        assert np.array_equal(a[2], b[2]) and np.array_equal(a[4], b[4])
