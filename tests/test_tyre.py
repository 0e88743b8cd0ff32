"""Magic Formula 6.1 against numbers worked out by hand from the coefficient file."""
import math

import numpy as np
import pytest

from sim_ecu.params import load_tyre
from sim_ecu.tyre import effective_rolling_radius, mf_forces

C = load_tyre()


def fx(fz, kappa, alpha=0.0, mu=1.0, mirror=False):
    return mf_forces(fz, kappa, alpha, mu, C, mirror)[0]


def fy(fz, kappa, alpha, mu=1.0, mirror=False):
    return mf_forces(fz, kappa, alpha, mu, C, mirror)[1]


def test_longitudinal_slip_stiffness_at_nominal_load():
    # dfz = 0: K_xk = Fz * PKX1 = 4000 * 21.69 = 86 760 N, slope of Fx at kx = kappa + SHx = 0.
    shx = C.PHX1
    h = 1e-6
    slope = (fx(4000.0, -shx + h) - fx(4000.0, -shx - h)) / (2 * h)
    assert slope == pytest.approx(86760.0, rel=1e-3)


def test_longitudinal_peak_is_mu_x_fz():
    # Peak of D sin(...) is D = PDX1 * Fz = 4168.8 N, plus SVx = Fz * PVX1 = 0.064 N.
    kappas = np.linspace(0.0, 0.4, 40001)
    peak = max(fx(4000.0, k) for k in kappas)
    assert peak == pytest.approx(4168.8 + 0.0639, abs=0.5)


def test_lateral_peak_and_cornering_stiffness():
    # Peak: -(PDY1 Fz) + Fz PVY1 = -3513.6 - 26.57 = -3540.17 N (alpha > 0 gives Fy < 0).
    alphas = np.radians(np.linspace(0.0, 20.0, 20001))
    forces = np.array([fy(4000.0, 0.0, a) for a in alphas])
    assert forces.min() == pytest.approx(-3540.17, abs=0.5)
    assert math.degrees(alphas[forces.argmin()]) == pytest.approx(9.4, abs=0.3)
    # K_ya = PKY1 Fz0 sin(PKY4 atan(1/PKY2)) = -15.314*4000*sin(1.9896*0.530734) = -53 331 N/rad,
    # the slope where alpha_y = alpha + SHy = 0.
    a0 = -C.PHY1
    h = 1e-6
    slope = (fy(4000.0, 0.0, a0 + h) - fy(4000.0, 0.0, a0 - h)) / (2 * h)
    assert slope == pytest.approx(-53331.0, rel=2e-3)


def test_signs_follow_iso():
    assert fx(4000.0, 0.05) > 0 > fx(4000.0, -0.05)
    assert fy(4000.0, 0.0, 0.05) < 0 < fy(4000.0, 0.0, -0.05)


def test_right_tyre_is_the_mirror_image():
    for kappa, alpha in ((0.0, 0.0), (0.03, 0.04), (-0.1, -0.07)):
        fx_l, fy_l = mf_forces(4500.0, kappa, alpha, 1.0, C, False)
        fx_r, fy_r = mf_forces(4500.0, kappa, -alpha, 1.0, C, True)
        assert fx_r == pytest.approx(fx_l, abs=1e-9)
        assert fy_r == pytest.approx(-fy_l, abs=1e-9)


def test_combined_slip_reduces_each_force():
    assert abs(fx(4000.0, 0.05, 0.1)) < 0.8 * abs(fx(4000.0, 0.05, 0.0))
    assert abs(fy(4000.0, 0.1, 0.05)) < 0.8 * abs(fy(4000.0, 0.0, 0.05))


def test_road_friction_scales_the_peak():
    kappas = np.linspace(0.0, 0.4, 4001)
    dry = max(fx(4000.0, k) for k in kappas)
    wet = max(fx(4000.0, k, mu=0.6) for k in kappas)
    assert wet / dry == pytest.approx(0.6, abs=0.005)


def test_load_dependence_is_degressive():
    # mu_x falls with load (PDX2 < 0): force per newton of load at 8 kN below that at 4 kN.
    kappas = np.linspace(0.0, 0.4, 4001)
    peak4 = max(fx(4000.0, k) for k in kappas)
    peak8 = max(fx(8000.0, k) for k in kappas)
    assert peak8 / 8000.0 == pytest.approx((1.0422 - 0.0827) * 1.0, abs=0.002)
    assert peak8 / 8000.0 < peak4 / 4000.0


def test_no_load_no_force():
    assert mf_forces(0.0, 0.1, 0.1, 1.0, C, False) == (0.0, 0.0)


def test_effective_rolling_radius_hand_value():
    # R_Omega = 0.3135 (0.9974 + 7.724e-4 (Omega R0/16.7)^2); rho_Fz0 = 4000/209651.5;
    # at Fz = Fz0: R_e = R_Omega - rho_Fz0 (0.2587 atan(8.39) + 0.07355) = 0.30433 m at 55 km/h.
    omega = 15.278 / 0.30433
    assert effective_rolling_radius(4000.0, omega, C) == pytest.approx(0.30433, abs=2e-5)
    # the radius shrinks with load
    assert effective_rolling_radius(6000.0, omega, C) < effective_rolling_radius(3000.0, omega, C)
