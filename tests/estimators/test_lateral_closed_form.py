"""The lateral UKF's closed-form unscented prediction equals filterpy's sigma-point one on a
steered, driven, load-shifted sample (the bilinear stiffness terms all active)."""
import math

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from vehcan.estimators import lateral_force as lf
from vehcan.estimators.lateral_split import axle_shares
from vehcan.estimators.lateral_ukf import _N_X, _fx, _hx


def test_one_steered_step_matches_filterpy():
    geo = lf.YawPlaneGeometry(cg_to_front_axle=1.164, cg_to_rear_axle=1.376, track_front=1.5,
                              track_rear=1.52, yaw_inertia=3121.0, mass_nominal=1720.0)
    est = lf.LateralForceEstimator(geometry=geo, accel_var=0.0003475, gyro_var=0.01)
    rng = np.random.default_rng(11)
    delta0 = np.array([0.02, 0.019, 0.0, 0.0])
    for k in range(60):                       # learn stiffnesses, build correlations in P
        d = delta0 * math.sin(0.3 * k)
        est.step(ay=3.0 * math.sin(0.3 * k) + rng.normal(0, 0.02),
                 yaw_rate=0.2 * math.sin(0.3 * k) + rng.normal(0, 0.1), vx=14.0, delta=d,
                 fx=np.array([300.0, 320.0, 250.0, 240.0]), fz=np.array([4300.0, 3900.0, 3700.0, 3500.0]),
                 mass=1750.0, valid=True, dt=0.01)
    x0, p0 = est.x, est.P
    assert abs(x0[lf.S.CF]) > 1e3 and abs(p0[lf.S.CF, lf.S.FYF]) > 0   # the bilinear part is live
    delta = np.array([0.035, 0.033, 0.0, 0.0])
    fx = np.array([500.0, 520.0, 380.0, 390.0])
    fz = np.array([4600.0, 3600.0, 3900.0, 3300.0])
    delta_prev = 0.5 * (delta0[0] + delta0[1]) * math.sin(0.3 * 59)
    z = np.array([3.4, 0.25])
    mass, vx, dt = 1750.0, 14.0, 0.01
    est.step(ay=z[0], yaw_rate=z[1], vx=vx, delta=delta, fx=fx, fz=fz, mass=mass, valid=True, dt=dt)

    # the model's coefficients, from the module docstring
    a, b = geo.cg_to_front_axle, geo.cg_to_rear_axle
    xw = np.array([a, a, -b, -b])
    yw = np.array([geo.track_front, -geo.track_front, geo.track_rear, -geo.track_rear]) / 2
    # the left/right shares are the lateral_split module's, at the state before this sample
    share = np.array(axle_shares(tuple(fz), tuple(fx), float(x0[lf.S.FYF]), float(x0[lf.S.FYR]),
                                 est._prm[15], est._prm[16]))
    assert not np.allclose(share, [fz[0] / (fz[0] + fz[1]), fz[1] / (fz[0] + fz[1]),
                                   fz[2] / (fz[2] + fz[3]), fz[3] / (fz[2] + fz[3])])
    sd, cd = np.sin(delta), np.cos(delta)
    ay_c, mz_c = share * cd, xw * share * cd + yw * share * sd
    iz = geo.yaw_inertia * mass / geo.mass_nominal
    kw = {"kf": mz_c[0] + mz_c[1], "kr": mz_c[2] + mz_c[3],
          "m0": float(np.sum(xw * fx * sd) - np.sum(yw * fx * cd)), "iz": iz,
          "cf": ay_c[0] + ay_c[1], "cr": ay_c[2] + ay_c[3], "fy0": float(np.sum(fx * sd)),
          "mass": mass, "vx": vx, "d_delta": 0.5 * (delta[0] + delta[1]) - delta_prev, "a": a, "b": b,
          "slip_on": True}
    cfg = est.config
    points = MerweScaledSigmaPoints(_N_X, alpha=cfg.sigma_alpha, beta=2.0, kappa=3.0 - _N_X)
    ukf = UnscentedKalmanFilter(dim_x=_N_X, dim_z=2, dt=dt, hx=_hx, fx=_fx, points=points)
    ukf.x, ukf.P = x0.copy(), p0.copy()
    ukf.Q = est._q(dt, iz)
    ukf.R = np.diag([0.0003475, 0.01])
    ukf.predict(dt=dt, **kw)
    ukf.update(z, cf=kw["cf"], cr=kw["cr"], fy0=kw["fy0"], mass=mass)
    np.testing.assert_allclose(est.x, ukf.x, rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(est.P, ukf.P, rtol=1e-6, atol=1e-6)
