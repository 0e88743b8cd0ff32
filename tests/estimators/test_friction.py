"""Road friction (vehcan.estimators.friction): observable only past the linear range, honest when not."""
import math

import pytest

from vehcan.errors import VehcanError
from vehcan.estimators.friction import FrictionConfig, FrictionEstimator

R, TRACK, A, L, M0 = 0.31, 1.5, 1.2, 2.6, 1600.0
FZ = (4200.0, 4200.0, 3600.0, 3600.0)


def _tyre(kappa: float, mu: float, stiffness: float = 22.0, shape: float = 1.6, curv: float = 0.2) -> float:
    """A Magic-Formula-like pure-slip curve that is not the estimator's (other k, C and an E)."""
    b = stiffness / (shape * mu)
    x = b * kappa
    return mu * math.sin(shape * math.atan(x - curv * (x - math.atan(x))))


def _run(est: FrictionEstimator, seconds: float, kappas, mu, *, vx=20.0, vx_ok=True, ay=0.0,
         yaw=0.0, mass=(M0, 20.0), dt=0.01, delta=(0.0, 0.0)):
    """Drive straight at ``vx`` with each wheel at its slip (``kappas`` (4,)) on a road of ``mu``
    (a number or (4,) per wheel); returns the published tuple at every step."""
    mus = mu if isinstance(mu, tuple) else (mu,) * 4
    out = []
    for _ in range(int(round(seconds / dt))):
        omega = tuple(vx * (1.0 + k) / R for k in kappas)
        fx = tuple(f * _tyre(k, m) for f, k, m in zip(FZ, kappas, mus))
        est.step(omega, fx, (True,) * 4, FZ, vx, 0.05, vx_ok, yaw, delta, ay, mass, dt)
        out.append(est.published())
    return out


def _est(**cfg) -> FrictionEstimator:
    """An estimator after 2.5 s of straight coasting (no slide: samples may be taken)."""
    est = FrictionEstimator(wheel_radius=R, track_front=TRACK, track_rear=TRACK, cg_to_front_axle=A,
                            wheelbase=L, mass_nominal=M0, config=FrictionConfig(**cfg) if cfg else None)
    _run(est, 2.5, (0.0,) * 4, 1.0)
    return est


@pytest.mark.parametrize("mu", [0.2, 0.35, 0.6])
def test_a_wheel_past_its_peak_gives_the_road_within_its_sigma(mu):
    est = _est()
    out = _run(est, 1.0, (-0.18,) * 4, mu)          # ABS braking on every wheel
    m, mf, mr, ok, okf, okr, s, sf, sr = out[-1]
    assert ok                                       # the whole car: the loads sum to m g
    assert abs(m - mu) <= 0.1 and abs(m - mu) <= 2.0 * s
    assert s <= FrictionConfig().max_valid_std
    for value, std in ((mf, sf), (mr, sr)):         # each axle: its load's own error on top
        assert abs(value - mu) <= 2.0 * std and std >= s


def test_the_linear_range_tells_nothing_and_is_never_valid():
    est = _est()
    for mu in (0.4, 1.0):
        for row in _run(est, 3.0, (0.01, 0.01, 0.012, 0.012), mu):
            assert not any(row[3:6])
    assert est.samples == 0
    assert est.published()[6] == pytest.approx(FrictionConfig().prior_std)


def test_no_speed_reference_no_sample():
    est = _est()
    rows = _run(est, 1.0, (-0.18,) * 4, 0.3, vx_ok=False)
    assert est.samples == 0 and not any(rows[-1][3:6])


def test_a_hard_turn_or_a_slide_takes_no_sample():
    for ay, yaw in ((4.0, 0.2), (1.0, 0.5)):      # a_y past 0.3 g; a_y far from V_x r (a slide)
        est = _est()
        _run(est, 1.0, (-0.18,) * 4, 0.3, ay=ay, yaw=yaw)
        # the slide is seen through a 0.5 s low-pass: a few samples at its onset at most
        assert est.samples <= (0 if ay > 3.0 else 4 * 10)


def test_without_the_steering_angle_the_front_wheels_take_no_sample():
    """The steering angle lost (NaN): a front wheel's heading, hence its speed over the ground,
    is unknown; the rear wheels still inform."""
    est = _est()
    rows = _run(est, 1.0, (-0.18,) * 4, 0.3, delta=(math.nan, math.nan))
    m, mf, mr, ok, okf, okr, s, sf, sr = rows[-1]
    assert not okf and not any(w.learnt for w in est.wheels[:2])
    assert all(w.learnt for w in est.wheels[2:]) and okr and abs(mr - 0.3) <= 2.0 * sr
    assert all(math.isfinite(v) for v in rows[-1])


def test_a_noisy_yaw_rate_is_not_read_as_slip():
    """A gentle circle (r_z 0.2 rad/s at 10 m/s), every wheel driven in its linear range (30 %
    of the load, slip 0.02), a gyro noise of 0.4 rad/s: the yaw term of each wheel's ground speed
    swings by +-0.3 m/s. Told the gyro's variance (the strategy passes the learnt one on), the
    estimator takes no sample; blind to it, it reads past-the-linear-range slips that are not there
    and publishes a road it has not seen as valid."""
    import numpy as np

    def run(gyro_var):
        est = FrictionEstimator(wheel_radius=R, track_front=TRACK, track_rear=TRACK,
                                cg_to_front_axle=A, wheelbase=L, mass_nominal=M0, gyro_var=gyro_var)
        rng, vx, r_z, valid = np.random.default_rng(3), 10.0, 0.2, 0
        y = (TRACK / 2, -TRACK / 2, TRACK / 2, -TRACK / 2)
        fx = tuple(0.3 * f for f in FZ)
        for _ in range(3000):
            omega = tuple((vx - r_z * yi) * 1.02 / R for yi in y)
            est.step(omega, fx, (True,) * 4, FZ, vx, 0.05, True, r_z + rng.normal(0.0, 0.4),
                     (0.0, 0.0), vx * r_z, (M0, 20.0), 0.01)
            valid += est.published()[3]
        return est.samples, valid
    assert run(0.4 ** 2) == (0, 0)
    samples, valid = run(0.0)
    assert samples > 0 and valid > 0


def test_after_a_slide_or_a_lost_speed_the_wheels_wait_before_they_inform():
    c = FrictionConfig()
    for upset in ({"ay": 1.0, "yaw": 0.5}, {"vx_ok": False}):
        est = _est()
        _run(est, 0.5, (0.0,) * 4, 0.3, **upset)
        _run(est, c.settle_s - 0.3, (-0.18,) * 4, 0.3)     # braking hard, straight, too soon
        assert est.samples == 0
        _run(est, 2.0, (-0.18,) * 4, 0.3)          # the slide's low-pass decays, then settles
        assert est.samples > 0


def test_validity_lapses_without_new_information():
    c = FrictionConfig()
    est = _est()
    _run(est, 1.0, (-0.18,) * 4, 0.3)
    assert est.published()[3]
    rows = _run(est, 10.0, (0.0,) * 4, 0.3)        # coasting: nothing about the road
    lapse = next(i for i, r in enumerate(rows) if not r[3]) * 0.01
    s0 = est.published()[6]
    assert 0.1 < lapse < (c.max_valid_std ** 2) / c.road_rate_std ** 2 + 0.1
    assert s0 > c.max_valid_std


def test_a_new_road_restarts_the_wheel():
    est = _est()
    _run(est, 1.0, (-0.2,) * 4, 0.9)
    assert abs(est.published()[0] - 0.9) < 0.1
    _run(est, 1.0, (-0.2,) * 4, 0.3)
    m, *_ = est.published()
    assert abs(m - 0.3) < 0.1 and est.published()[3]


def test_a_wheel_carrying_more_than_the_estimate_raises_it_and_clears_validity():
    est = _est()
    _run(est, 1.0, (-0.2,) * 4, 0.3)
    assert est.published()[3]
    # the road is better than thought: the wheels carry 0.9 in the linear range
    est.step(tuple(20.0 * 1.04 / R for _ in range(4)), tuple(0.9 * f for f in FZ), (True,) * 4, FZ,
             20.0, 0.05, True, 0.0, (0.0, 0.0), 0.0, (M0, 20.0), 0.01)
    m, mf, mr, ok, okf, okr, s, *_ = est.published()
    assert not ok and m >= 0.85 and s == pytest.approx(FrictionConfig().prior_std)
    assert est.raised >= 1


def test_an_unknown_payload_widens_the_sigma_until_it_is_not_valid():
    light, heavy = _est(), _est()
    _run(light, 1.0, (-0.08,) * 4, 0.3)
    _run(heavy, 1.0, (-0.08,) * 4, 0.3, mass=(M0 + 450.0, 30.0))   # 450 kg, where unknown
    front_valid, front_std = 4, 7                   # positions in `published`
    assert light.published()[front_valid] and not heavy.published()[front_valid]
    assert heavy.published()[front_std] > light.published()[front_std]


def test_a_split_road_leaves_the_axles_and_the_vehicle_invalid():
    est = _est()
    # the low-friction side brakes past its peak, the other side still in its linear range
    _run(est, 1.0, (-0.18, -0.01, -0.18, -0.01), (0.2, 0.9, 0.2, 0.9))
    assert not any(est.published()[3:6])


def test_bad_configuration_is_refused():
    with pytest.raises(VehcanError, match="max_valid_std"):
        FrictionConfig(max_valid_std=0.5, prior_std=0.4)
    with pytest.raises(VehcanError, match="shape"):
        FrictionConfig(shape=1.9, shape_high=1.8)
    with pytest.raises(VehcanError, match="wheel_radius"):
        FrictionEstimator(wheel_radius=0.0, track_front=TRACK, track_rear=TRACK, cg_to_front_axle=A,
                          wheelbase=L, mass_nominal=M0)


def test_both_wheels_of_an_axle_together_shed_the_payloads_sideways_doubt():
    # front wheels past their peak, rear wheels rolling: no whole-car sample; a 150 kg payload
    est = _est()
    _run(est, 1.0, (-0.18, -0.18, 0.0, 0.0), 0.3, mass=(M0 + 150.0, 30.0))
    pair, left, right = est.pairs[0], est.wheels[0], est.wheels[1]
    assert pair.learnt and left.learnt and right.learnt and not est.whole.learnt
    assert pair.var < min(left.var, right.var)
    mu_front, var_front, _ = est.axle(0)
    assert (mu_front, var_front) == (pair.mu, pair.var) and abs(mu_front - 0.3) <= 2.0 * var_front ** 0.5
    assert not est.axle(1)[2]                      # the rear axle learnt nothing
