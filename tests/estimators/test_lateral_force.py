"""Lateral-force UKF against a small linear-tyre yaw-plane car written here (not the estimator's model)."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest

from vehcan.errors import VehcanError
from vehcan.estimators.lateral_force import (LateralForceConfig, LateralForceEstimator,
                                             YawPlaneGeometry)

M, IZ, A, B = 1720.0, 3121.0, 1.164, 1.376      # kg, kg m^2, m, m
CF, CR = 110e3, 105e3                           # N/rad per axle
VX, TF, TR, H, G = 15.0, 1.5, 1.5, 0.55, 9.81   # m/s, m, m, m (CG height), m/s^2
L = A + B
ACCEL_VAR, GYRO_VAR = 3.475e-4, 0.01
DT = 0.01

GEOMETRY = YawPlaneGeometry(cg_to_front_axle=A, cg_to_rear_axle=B, track_front=TF, track_rear=TR,
                            yaw_inertia=IZ, mass_nominal=M)


def _loads(ay: float) -> np.ndarray:
    """(4,) N: static loads plus lateral transfer (a left turn, ay > 0, loads the right wheels)."""
    dfz = M * H * ay / ((TF + TR) / 2.0)
    f, r = M * G * B / L / 2.0, M * G * A / L / 2.0
    return np.array([f - dfz * B / L, f + dfz * B / L, r - dfz * A / L, r + dfz * A / L])


def _shares(fz: np.ndarray) -> np.ndarray:
    return fz / np.repeat([fz[0] + fz[1], fz[2] + fz[3]], 2)


def simulate(steer, t_end: float, seed: int, rear_dfx=lambda t: 0.0) -> dict:
    """Linear-tyre two-track car at constant speed, RK4 at 1 kHz, sampled at 100 Hz.

    Axle forces from linear tyres; each split by the wheels' loads (lagged one sample: the loads
    follow a_y); ``rear_dfx`` N adds +dfx on RR and -dfx on RL (torque vectoring).
    """
    rng = np.random.default_rng(seed)
    state = {"s": np.full(4, 0.5)}

    def rhs(t: float, v: np.ndarray) -> np.ndarray:
        vy, r = v
        d = steer(t)
        ff = CF * (d - (vy + A * r) / VX)
        fr = CR * (-(vy - B * r) / VX)
        s = state["s"]
        mz = (A * ff * math.cos(d) - B * fr + TF / 2 * (s[0] - s[1]) * ff * math.sin(d)
              + TR * rear_dfx(t))
        return np.array([(ff * math.cos(d) + fr) / M - r * VX, mz / IZ])

    n = int(round(t_end / DT))
    out = {k: np.zeros(n) for k in ("ay", "r", "ff", "fr", "d")}
    out["fz"], out["fx"] = np.zeros((n, 4)), np.zeros((n, 4))
    v, t, h = np.zeros(2), 0.0, DT / 10
    for k in range(n):
        for _ in range(10):
            k1 = rhs(t, v)
            k2 = rhs(t + h / 2, v + h / 2 * k1)
            k3 = rhs(t + h / 2, v + h / 2 * k2)
            k4 = rhs(t + h, v + h * k3)
            v, t = v + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), t + h
        d = steer(t)
        ff = CF * (d - (v[0] + A * v[1]) / VX)
        fr = CR * (-(v[0] - B * v[1]) / VX)
        ay = (ff * math.cos(d) + fr) / M
        out["ay"][k], out["r"][k], out["ff"][k], out["fr"][k], out["d"][k] = ay, v[1], ff, fr, d
        out["fz"][k] = _loads(ay)
        state["s"] = _shares(out["fz"][k])
        out["fx"][k] = [0.0, 0.0, -rear_dfx(t), rear_dfx(t)]
    out["ay_m"] = out["ay"] + rng.normal(0.0, math.sqrt(ACCEL_VAR), n)
    out["r_m"] = out["r"] + rng.normal(0.0, math.sqrt(GYRO_VAR), n)
    return out


def run(data: dict, *, est: LateralForceEstimator | None = None, bad: set[int] = frozenset(),
        check_p: bool = False) -> dict:
    est = est or LateralForceEstimator(geometry=GEOMETRY, accel_var=ACCEL_VAR, gyro_var=GYRO_VAR)
    n = len(data["ay"])
    fy, std = np.zeros((n, 4)), np.zeros((n, 4))
    ok, nis = np.zeros((n, 4), bool), np.full(n, np.nan)
    for k in range(n):
        ay = math.nan if k in bad else data["ay_m"][k]
        fy[k], std[k], ok[k] = est.step(ay=ay, yaw_rate=data["r_m"][k], vx=VX,
                                        delta=np.array([data["d"][k]] * 2 + [0.0, 0.0]),
                                        fx=data["fx"][k], fz=data["fz"][k], mass=M, valid=True, dt=DT)
        nis[k] = est.nis
        if check_p:
            p = est.P
            assert np.array_equal(p, p.T), f"P not symmetric at sample {k}"
            assert np.all(np.linalg.eigvalsh(p) > 0.0), f"P not positive definite at sample {k}"
    return {"fy": fy, "std": std, "ok": ok, "nis": nis, "est": est}


def nrms(est: np.ndarray, true: np.ndarray) -> float:
    """Paper eq. 13, percent."""
    return 100.0 * float(np.sqrt(np.mean((est - true) ** 2)) / np.max(np.abs(true)))


def slalom(t: float) -> float:
    return 0.1 * math.sin(2.0 * math.pi * 0.5 * t)


@pytest.fixture(scope="module")
def slalom_run():
    data = simulate(slalom, 10.0, seed=7)
    return data, run(data, check_p=True)


def test_slalom_axle_forces_track_truth(slalom_run):
    data, res = slalom_run
    front = res["fy"][:, 0] + res["fy"][:, 1]
    rear = res["fy"][:, 2] + res["fy"][:, 3]
    assert np.max(np.abs(data["ff"])) > 5000.0          # the manoeuvre is demanding
    # The gyro alone (sigma 0.1 rad/s) gave ~9-11 %; with the slip-angle kinematics carrying the
    # split once the stiffnesses are learnt it is ~3 %.
    assert nrms(front, data["ff"]) < 6.0
    assert nrms(rear, data["fr"]) < 6.0
    # The sum is seen directly by a_y and must be far better.
    assert nrms(front + rear, data["ff"] + data["fr"]) < 3.0
    assert res["ok"].all()


def test_axle_stiffness_is_learnt(slalom_run):
    # Started at 0 with no tyre data, the tangent stiffnesses converge to the linear tyres' values.
    _, res = slalom_run
    x = res["est"].x
    assert abs(x[3] - CF) < 0.2 * CF, x[3]
    assert abs(x[4] - CR) < 0.2 * CR, x[4]


def test_low_speed_reverts_to_random_walk():
    # Below slip_rate_vx_min the slip kinematics (which divide by v_x) are off: standstill with
    # steering stays finite and valid, and the forces stay at the m a_y they are measured by.
    est = LateralForceEstimator(geometry=GEOMETRY, accel_var=ACCEL_VAR, gyro_var=GYRO_VAR)
    fz = _loads(0.0)
    for k in range(300):
        fy, std, ok = est.step(ay=0.0, yaw_rate=0.0, vx=0.0,
                               delta=np.array([0.3 * math.sin(k * 0.05)] * 2 + [0.0, 0.0]),
                               fx=np.zeros(4), fz=fz, mass=M, valid=True, dt=DT)
    assert ok.all() and np.all(np.isfinite(fy)) and np.all(np.isfinite(std))
    assert abs(float(np.sum(fy))) < 50.0
    assert est.resets == 0


def test_split_between_load_share_and_even(slalom_run):
    # The axle force is split by `lateral_split`: a wheel's share lies between an even split and
    # its load share (degressive cornering stiffness), the pair sums to the axle force.
    data, res = slalom_run
    fy, fz = res["fy"], data["fz"]
    for i, j in ((0, 1), (2, 3)):
        axle = fy[:, i] + fy[:, j]
        big = np.abs(axle) > 500.0
        share = fy[big, i] / axle[big]
        load_share = fz[big, i] / (fz[big, i] + fz[big, j])
        lo, hi = np.minimum(load_share, 0.5), np.maximum(load_share, 0.5)
        assert np.all((share >= lo - 1e-9) & (share <= hi + 1e-9))
    # In a hard left turn the outer (right) front wheel carries the larger share.
    k = int(np.argmax(data["ay"]))
    assert fy[k, 1] > fy[k, 0] > 0.0


def test_nis_consistent(slalom_run):
    """Never overconfident (NIS at most twice its 2 dof), and not uselessly conservative: the
    force random walks are sized for the paper's fastest slalom (module docstring), so on this
    gentler one the NIS is about half its dof (1.01 with dM/dt_max 40 kN m/s, 1.00 with 60)."""
    _, res = slalom_run
    mean_nis = float(np.nanmean(res["nis"][100:]))
    assert 0.4 * 2 <= mean_nis <= 2.0 * 2, mean_nis


def test_steady_turn_converges():
    data = simulate(lambda t: 0.03 * min(t / 0.5, 1.0), 6.0, seed=3)
    res = run(data)
    tail = slice(400, None)
    front = (res["fy"][:, 0] + res["fy"][:, 1])[tail]
    rear = (res["fy"][:, 2] + res["fy"][:, 3])[tail]
    ff, fr = data["ff"][-1], data["fr"][-1]
    assert abs(np.mean(front) - ff) < 0.05 * abs(ff)
    assert abs(np.mean(rear) - fr) < 0.05 * abs(fr)
    # The reported 1-sigma is never overconfident (actual spread below 3 sigma) and not uselessly
    # wide. It is conservative in a steady turn (~3.7x): the force random walk is sized for the
    # fastest manoeuvre (module doc), which a constant force does not need; in the slalom the
    # actual and reported spreads agree (NIS test above).
    err_sd = np.std(front - data["ff"][tail])
    sd = np.mean(res["std"][tail, 0] + res["std"][tail, 1])
    assert sd / 6.0 < err_sd < 3.0 * sd


def test_rear_torque_vectoring_moment_sign():
    # +600 N on RR, -600 N on RL: a left-turning moment that the estimator must attribute to Fx.
    # A sign error shifts 2 * 900 N m / L ~ 700 N between the axles.
    data = simulate(lambda t: 0.02, 5.0, seed=5, rear_dfx=lambda t: 600.0)
    res = run(data)
    rear = (res["fy"][:, 2] + res["fy"][:, 3])[300:]
    assert abs(np.mean(rear) - data["fr"][-1]) < 150.0


def test_nan_input_marks_invalid_and_recovers():
    data = simulate(slalom, 6.0, seed=11)
    bad = set(range(200, 230))
    res = run(data, bad=bad)
    assert np.all(np.isfinite(res["fy"])) and np.all(np.isfinite(res["std"]))
    assert not res["ok"][200:230].any()
    assert res["ok"][230:].all()
    assert res["est"].resets == 0
    # During the outage the uncertainty grows; afterwards the track is as good as without it.
    assert res["std"][229, 0] > 2.0 * res["std"][199, 0]
    clean = run(data)
    front, front_clean = (r["fy"][:, 0] + r["fy"][:, 1] for r in (res, clean))
    assert nrms(front[300:], data["ff"][300:]) < nrms(front_clean[300:], data["ff"][300:]) + 1.0


def test_long_outage_resets_and_restarts():
    # A tight health limit so a 4 s outage outgrows it (the default, 10 kN, takes ~14 s).
    data = simulate(slalom, 8.0, seed=2)
    est = LateralForceEstimator(geometry=GEOMETRY, accel_var=ACCEL_VAR, gyro_var=GYRO_VAR,
                                config=LateralForceConfig(max_force_std=4000.0))
    res = run(data, est=est, bad=set(range(100, 500)))
    assert res["est"].resets == 1
    assert np.all(np.isfinite(res["fy"]))
    assert res["ok"][500:].all()


def test_bad_mass_and_shapes_never_raise():
    est = LateralForceEstimator(geometry=GEOMETRY, accel_var=ACCEL_VAR, gyro_var=GYRO_VAR)
    fz = _loads(0.0)
    for kwargs in ({"mass": -1.0}, {"mass": math.nan}, {"dt": math.inf}, {"fz": np.zeros(3)},
                   {"delta": np.array([np.nan, 0, 0, 0])}, {"valid": False}):
        args = dict(ay=0.0, yaw_rate=0.0, vx=VX, delta=np.zeros(4), fx=np.zeros(4), fz=fz,
                    mass=M, valid=True, dt=DT) | kwargs
        fy, std, ok = est.step(**args)
        assert not ok.any() and np.all(np.isfinite(fy)) and np.all(np.isfinite(std))


@pytest.mark.parametrize("field, value", [
    ("lateral_force_rate_max", 0.0), ("yaw_moment_rate_max", -1.0), ("yaw_moment_noise", -5.0),
    ("initial_force_std", 0.0), ("max_force_std", 1e9), ("sigma_alpha", 2.0)])
def test_config_range_checks_name_the_field(field, value):
    with pytest.raises(VehcanError, match=field):
        LateralForceConfig(**{field: value})


def test_geometry_and_noise_checks():
    with pytest.raises(VehcanError, match="yaw_inertia"):
        YawPlaneGeometry(cg_to_front_axle=A, cg_to_rear_axle=B, track_front=TF, track_rear=TR,
                         yaw_inertia=-1.0, mass_nominal=M)
    with pytest.raises(VehcanError, match="gyro_var"):
        LateralForceEstimator(geometry=GEOMETRY, accel_var=ACCEL_VAR, gyro_var=0.0)


def test_step_cost(capsys):
    data = simulate(slalom, 10.0, seed=1)
    est = LateralForceEstimator(geometry=GEOMETRY, accel_var=ACCEL_VAR, gyro_var=GYRO_VAR)
    args = [dict(ay=data["ay_m"][k], yaw_rate=data["r_m"][k], vx=VX,
                 delta=np.array([data["d"][k]] * 2 + [0.0, 0.0]), fx=data["fx"][k],
                 fz=data["fz"][k], mass=M, valid=True, dt=DT) for k in range(1000)]
    t0 = time.perf_counter()
    for a in args:
        est.step(**a)
    us = (time.perf_counter() - t0) / 1000 * 1e6
    with capsys.disabled():
        print(f"\nlateral-force UKF step: {us:.0f} us")
    assert us < 2000.0     # generous: a 10 ms tick shares the CPU with six other modules


def test_hand_written_ukf_matches_filterpy():
    """The module's numpy UKF is the filterpy one written out for speed: same sigma points,
    weights and step order, so one predict + update must agree to round-off."""
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    from vehcan.estimators import lateral_force as lf
    from vehcan.estimators.lateral_ukf import _N_X, _fx, _hx

    geo = lf.YawPlaneGeometry(cg_to_front_axle=1.164, cg_to_rear_axle=1.376, track_front=1.5,
                              track_rear=1.5, yaw_inertia=3121.0, mass_nominal=1720.0)
    est = lf.LateralForceEstimator(geometry=geo, accel_var=0.0003475, gyro_var=0.01)
    straight = dict(vx=15.0, delta=np.zeros(4), fx=np.zeros(4), fz=np.full(4, 4200.0), mass=1720.0,
                    valid=True, dt=0.01)
    rng = np.random.default_rng(4)
    for _ in range(30):                                   # get a non-trivial state and covariance
        est.step(ay=2.0 + rng.normal(0, 0.02), yaw_rate=0.13 + rng.normal(0, 0.1), **straight)
    x0, p0 = est.x, est.P
    z = np.array([2.3, 0.2])
    est.step(ay=z[0], yaw_rate=z[1], **straight)

    cfg = est.config
    points = MerweScaledSigmaPoints(_N_X, alpha=cfg.sigma_alpha, beta=2.0, kappa=3.0 - _N_X)
    ukf = UnscentedKalmanFilter(dim_x=_N_X, dim_z=2, dt=0.01, hx=_hx, fx=_fx, points=points)
    ukf.x, ukf.P = x0.copy(), p0.copy()
    ukf.Q = est._q(0.01, geo.yaw_inertia)
    ukf.R = np.diag([0.0003475, 0.01])
    a, b = geo.cg_to_front_axle, geo.cg_to_rear_axle
    ukf.predict(dt=0.01, kf=a, kr=-b, m0=0.0, iz=geo.yaw_inertia, cf=1.0, cr=1.0, fy0=0.0,
                mass=1720.0, vx=15.0, d_delta=0.0, a=a, b=b, slip_on=True)
    ukf.update(z, cf=1.0, cr=1.0, fy0=0.0, mass=1720.0)
    np.testing.assert_allclose(est.x, ukf.x, rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(est.P, ukf.P, rtol=1e-6, atol=1e-6)


def test_a_known_low_road_moves_the_split_towards_the_load_share(slalom_run):
    """On a dry road's friction the slalom's axles are far from their limit (split by
    cornering stiffness); told the road is 0.3 (a valid mu-hat), they work near it and each wheel
    carries nearer its load share."""
    data, _ = slalom_run

    def fy_of(road):
        est = LateralForceEstimator(geometry=GEOMETRY, accel_var=ACCEL_VAR, gyro_var=GYRO_VAR)
        out = []
        for k in range(len(data["ay"])):
            fy, _, _ = est.step_values(float(data["ay_m"][k]), float(data["r_m"][k]), VX,
                                       (float(data["d"][k]),) * 2 + (0.0, 0.0),
                                       tuple(data["fx"][k].tolist()), tuple(data["fz"][k].tolist()),
                                       M, True, DT, road)
            out.append(fy)
        return np.array(out)
    dry, unknown, low = fy_of(1.0), fy_of(math.nan), fy_of(0.3)
    assert np.array_equal(dry, unknown)                # not known: the configured dry road
    busy = np.abs(data["ff"]) > 0.5 * np.max(np.abs(data["ff"]))
    fz = data["fz"][busy]
    load_share = fz[:, 1] / (fz[:, 0] + fz[:, 1])
    share = lambda fy: (fy[busy, 1] / (fy[busy, 0] + fy[busy, 1]))  # noqa: E731
    assert np.mean(np.abs(share(low) - load_share)) < 0.5 * np.mean(np.abs(share(dry) - load_share))
