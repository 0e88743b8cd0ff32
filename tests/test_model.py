"""Physics of the 14-DOF plant: equilibrium, drift, symmetry, linear handling, load transfer."""
import math

import numpy as np
import pytest

from sim_ecu.manoeuvres import Manoeuvre, get_manoeuvre, load_manoeuvres
from sim_ecu.model import N_INPUTS, S, f
from sim_ecu.params import default_params
from sim_ecu.simulate import (build_params, derivative, initial_state, simulate,
                              static_corner_loads)
from sim_ecu.tyre import mf_forces

WHEELS = ("FL", "FR", "RL", "RR")


def _custom(name, speed, steer, duration, mu=1.0):
    return Manoeuvre(name=name, description="test", duration=duration, mu=mu, payload_kg=0.0,
                     speed_table=np.array(speed, float), steer_table=np.array(steer, float).reshape(-1, 5))


def test_static_state_is_an_equilibrium():
    p = default_params()
    xdot, out = derivative(initial_state(p), np.zeros(N_INPUTS), p)
    assert np.max(np.abs(xdot)) < 1e-9
    assert out[8:12].sum() == pytest.approx(p.mass * p.g, rel=1e-9)


def test_rhs_is_pure():
    p = default_params()
    x = initial_state(p, speed=10.0)
    x[S.PHID] = 0.1
    x0 = x.copy()
    u = np.array([100.0, 100.0, 50.0, 50.0, 0.2])
    a = f(x, u, p)
    b = f(x, u, p)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(x, x0)


def test_parked_car_stays_parked_and_reads_gravity(run_manoeuvre):
    c = run_manoeuvre("parked", 0).columns
    assert c["t"][-1] == pytest.approx(10.0)
    assert np.max(np.abs(c["u"])) < 0.01
    for name in ("X", "Y", "v", "w", "phi", "theta", "psi"):
        assert np.max(np.abs(c[name])) < 1e-6, name
    n = len(c["t"])
    tol = 4 * math.sqrt(0.0003475 / n)
    assert np.mean(c["ax_m"]) == pytest.approx(0.0, abs=tol)
    assert np.mean(c["ay_m"]) == pytest.approx(0.0, abs=tol)
    assert np.mean(c["az_m"]) == pytest.approx(9.81, abs=tol)
    assert np.std(c["az_m"]) == pytest.approx(math.sqrt(0.0003475), rel=0.15)


def test_disturbed_body_settles_with_no_input():
    # Kick the body in heave, roll and pitch while standing: everything must decay (energy goes).
    p = default_params()
    x = initial_state(p)
    x[S.W], x[S.PHID], x[S.THETAD] = 0.2, 0.3, -0.2
    u = np.zeros(N_INPUTS)
    dt = 1e-3
    peak_late = 0.0
    for k in range(4000):
        k1 = f(x, u, p)
        k2 = f(x + 0.5 * dt * k1, u, p)
        k3 = f(x + 0.5 * dt * k2, u, p)
        k4 = f(x + dt * k3, u, p)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if k >= 3000:
            peak_late = max(peak_late, abs(x[S.W]), abs(x[S.PHID]), abs(x[S.THETAD]))
    assert np.all(np.isfinite(x))
    assert peak_late < 0.01 * 0.3
    assert abs(x[S.U]) < 0.01


@pytest.mark.parametrize("name", list(load_manoeuvres()))
def test_no_nan_anywhere(run_manoeuvre, name):
    c = run_manoeuvre(name, 0).columns
    for col, values in c.items():
        assert np.all(np.isfinite(values)), col


def test_mirrored_manoeuvre_mirrors_the_car():
    m = get_manoeuvre("dlc-dry")
    a = simulate(m, seed=0).columns
    b = simulate(m.mirrored(), seed=0).columns
    scale = {"Fz": 1e4, "Fx": 1e4, "Fy": 1e4}
    for q in ("u", "X", "theta", "ax"):
        np.testing.assert_allclose(b[q], a[q], atol=1e-6 * max(1.0, np.abs(a[q]).max()))
    for q in ("v", "Y", "r", "phi", "psi", "ay", "delta_sw"):
        assert np.abs(a[q]).max() > 1e-3, q
        np.testing.assert_allclose(b[q], -a[q], atol=1e-6 * np.abs(a[q]).max())
    for left, right in (("FL", "FR"), ("RL", "RR")):
        for q in ("Fx", "Fz", "omega", "kappa"):
            tol = 1e-6 * scale.get(q, max(1.0, np.abs(a[f"{q}_{left}"]).max()))
            np.testing.assert_allclose(b[f"{q}_{right}"], a[f"{q}_{left}"], atol=tol)
        np.testing.assert_allclose(b[f"Fy_{right}"], -a[f"Fy_{left}"], atol=1e-2)


def _axle_cornering_stiffness(p, fz):
    h = 1e-5
    return 2 * abs(mf_forces(fz, 0.0, h, p.mu, p.tyre, False)[1]
                   - mf_forces(fz, 0.0, -h, p.mu, p.tyre, False)[1]) / (2 * h)


def test_steady_state_yaw_gain_matches_linear_bicycle():
    speed, sw_deg = 15.0, 10.0
    m = _custom("small-step", [[0, 0], [5, speed], [16, speed]],
                [[1, 7.0, 7.5, math.radians(sw_deg), 0.0]], duration=16.0)
    c = simulate(m).columns
    p = build_params(m)
    steady = c["t"] > 13.0
    r_ss = c["r"][steady].mean()
    u_ss = c["u"][steady].mean()
    assert np.ptp(c["r"][steady]) < 0.02 * abs(r_ss)        # it is steady
    assert abs(c["ay"][steady].mean()) < 2.0                # and linear-range
    loads = static_corner_loads(p)
    cf = _axle_cornering_stiffness(p, loads[0])
    cr = _axle_cornering_stiffness(p, loads[2])
    length = p.a + p.b
    k_us = p.mass / length * (p.b / cf - p.a / cr)           # understeer gradient, rad/(m/s^2)
    delta = math.radians(sw_deg) / p.steer_ratio
    r_bicycle = u_ss * delta / (length + k_us * u_ss**2)
    assert k_us > 0  # the car understeers
    assert r_ss == pytest.approx(r_bicycle, rel=0.10)


def test_step_steer_roll_and_load_transfer(run_manoeuvre):
    c = run_manoeuvre("step-steer", 0).columns
    p = build_params(get_manoeuvre("step-steer"))
    steady = c["t"] > 12.0
    # road-frame lateral acceleration (steady: dv/dt = 0); the IMU's ay also holds g sin(phi)
    ay = (c["u"] * c["r"])[steady].mean()
    assert ay > 2.0                                          # left turn
    assert c["ay"][steady].mean() == pytest.approx(ay + 9.81 * c["phi"][steady].mean(), rel=0.02)
    phi = c["phi"][steady].mean()
    assert phi > 0                                           # body rolls right-side down
    # Roll gradient against the spec: suspension roll stiffness (springs + bars) per axle in series
    # with the tyres' vertical stiffness (the body's roll is measured relative to the road).
    def series(k1, k2):
        return k1 * k2 / (k1 + k2)

    c_z = p.tyre.CZ
    k_front = series(0.5 * p.k_s_f * p.t_f**2 + p.k_arb_f, 0.5 * c_z * p.t_f**2)
    k_rear = series(0.5 * p.k_s_r * p.t_r**2 + p.k_arb_r, 0.5 * c_z * p.t_r**2)
    h_ra = p.h_rc_f + (p.h_rc_r - p.h_rc_f) * p.a_s / (p.a + p.b)
    arm = p.h_s - h_ra
    expected = p.m_s * arm / (k_front + k_rear - p.m_s * p.g * arm)     # rad per m/s^2
    assert phi / ay == pytest.approx(expected, rel=0.10)
    # total lateral load transfer: moment balance of the whole car about the ground
    fz = {w: c[f"Fz_{w}"][steady].mean() for w in WHEELS}
    transfer = (fz["FR"] - fz["FL"]) * p.t_f / 2 + (fz["RR"] - fz["RL"]) * p.t_r / 2
    assert fz["FR"] > fz["FL"] and fz["RR"] > fz["RL"]
    assert transfer == pytest.approx(p.mass * ay * p.h_cg + p.m_s * p.g * arm * phi, rel=0.05)


def test_braking_pitches_nose_down_and_loads_the_front(run_manoeuvre):
    c = run_manoeuvre("accel-brake", 0).columns
    braking = (c["t"] > 7.5) & (c["t"] < 9.0)
    assert np.all(c["ax"][braking] < -4.0)
    assert np.all(c["theta"][braking] > 0)
    assert np.all(c["Fz_FL"][braking] > c["Fz_FL"][0] + 500)
    assert np.all(c["Fz_RL"][braking] < c["Fz_RL"][0] - 500)
    # ...and comes to rest without creeping
    assert np.max(np.abs(c["u"][c["t"] > 11.0])) < 0.01


def test_driving_slip_is_positive(run_manoeuvre):
    c = run_manoeuvre("accel-brake", 0).columns
    accel = (c["t"] > 1.0) & (c["t"] < 4.5)
    for w in WHEELS:
        assert np.all(c[f"kappa_{w}"][accel] > 0)
        assert np.all(c[f"Fx_{w}"][accel] > 0)


def test_ackermann_inner_wheel_steers_more(run_manoeuvre):
    c = run_manoeuvre("step-steer", 0).columns
    k = -1
    assert c["delta_FL"][k] > c["delta_FR"][k] > 0
    mean = 0.5 * (c["delta_FL"][k] + c["delta_FR"][k])
    assert mean == pytest.approx(c["delta_sw"][k] / 15.0, rel=0.01)


def test_slip_limiter_semantics():
    from sim_ecu.model.integrate import SLIP_BAND, SLIP_LIMIT, SLIP_SPEED, slip_limited_torque

    r = 0.3
    v = 10.0
    assert slip_limited_torque(-500.0, v / r, v, r) == -500.0            # rolling freely: untouched
    locked = (1.0 - SLIP_LIMIT - SLIP_BAND - 0.01) * v / r
    assert slip_limited_torque(-500.0, locked, v, r) == 0.0             # past the band: released
    mid = (1.0 - SLIP_LIMIT - 0.5 * SLIP_BAND) * v / r
    assert slip_limited_torque(-500.0, mid, v, r) == pytest.approx(-250.0)
    assert slip_limited_torque(-500.0, -1.0, 0.0, r) == 0.0             # never brakes into reverse
    spin = (1.0 + SLIP_LIMIT + SLIP_BAND + 0.01) * v / r
    assert slip_limited_torque(400.0, spin, v, r) == 0.0                 # traction control
    # pulling away: slip is measured against SLIP_SPEED, so a small slip speed passes
    assert slip_limited_torque(400.0, 0.2 / r, 0.0, r) == 400.0
    assert SLIP_SPEED > 0


def test_hard_stop_on_ice_keeps_wheels_turning_forward():
    # mu 0.3 with a 6 m/s^2 demand: far past the grip; the limiter must keep every wheel near its
    # friction peak, never spinning backwards, and the car still stops.
    m = _custom("ice-stop", [[0, 0], [8, 15.0], [9, 15.0], [11.5, 0.0], [20, 0.0]], [], duration=20.0,
                mu=0.3)
    c = simulate(m).columns
    moving = c["u"] > 3.0
    for w in WHEELS:
        assert c[f"omega_{w}"].min() > -0.5
        assert np.abs(c[f"kappa_{w}"][moving]).max() < 0.3
    assert abs(c["u"][-1]) < 0.05
    decel = -np.gradient(c["u"], c["t"])[(c["t"] > 10.0) & moving]
    assert decel.mean() == pytest.approx(0.3 * 9.81, rel=0.25)           # braking near the limit
