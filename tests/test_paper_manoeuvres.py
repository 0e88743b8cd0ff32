"""The paper's three manoeuvres must be as demanding as the paper's (Tables 2-4, 'Max.' rows)."""
import numpy as np
import pytest

from sim_ecu.manoeuvres import PAPER_MANOEUVRES

WHEELS = ("FL", "FR", "RL", "RR")
PAPER_MAX = {  # largest of the four wheels' "Max." values, N: Fx, Fy, Fz
    "slalom-dry": (1985.0, 6993.0, 9693.0),
    "slalom-wet": (2034.0, 4079.0, 8989.0),
    "dlc-dry": (1738.0, 5331.0, 8955.0),
}


@pytest.mark.parametrize("name", PAPER_MANOEUVRES)
def test_force_levels_match_the_paper(run_manoeuvre, name):
    c = run_manoeuvre(name, 0).columns
    for force, paper in zip(("Fx", "Fy", "Fz"), PAPER_MAX[name]):
        peak = max(np.abs(c[f"{force}_{w}"]).max() for w in WHEELS)
        assert 0.7 * paper <= peak <= 1.3 * paper, (force, peak, paper)


@pytest.mark.parametrize("name", PAPER_MANOEUVRES)
def test_speed_profile_and_start(run_manoeuvre, name):
    c = run_manoeuvre(name, 0).columns
    t = c["t"]
    fz0 = sum(c[f"Fz_{w}"][0] for w in WHEELS)
    assert fz0 == pytest.approx(c["mass"][0] * 9.81, rel=0.005)
    assert 15.0 <= c["u"][t <= 6.0].max() <= 15.7
    last = t > t[-1] - 2.0
    assert np.all(np.diff(c["u"][last]) < 0)                  # decelerating at the end
    assert c["u"][-1] < c["u"][t <= 12.0].max() - 5.0
    assert max(np.abs(c[f"kappa_{w}"]).max() for w in WHEELS) >= 0.02


def test_wet_slalom_carries_200_kg(run_manoeuvre):
    dry = run_manoeuvre("slalom-dry", 0).columns["mass"]
    wet = run_manoeuvre("slalom-wet", 0).columns["mass"]
    assert np.all(wet == dry[0] + 200.0)
    assert run_manoeuvre("slalom-wet", 0).columns["mu"][0] == pytest.approx(0.6)


@pytest.mark.parametrize("name", ("slalom-dry", "dlc-dry"))
def test_dry_manoeuvres_reach_6_m_s2(run_manoeuvre, name):
    assert np.abs(run_manoeuvre(name, 0).columns["ay_m"]).max() >= 6.0


def test_runs_are_deterministic(run_manoeuvre):
    from sim_ecu.manoeuvres import get_manoeuvre
    from sim_ecu.simulate import simulate

    again = simulate(get_manoeuvre("dlc-dry"), seed=0).columns
    first = run_manoeuvre("dlc-dry", 0).columns
    for key in ("u", "Fy_FL", "ay_m", "wz_m"):
        np.testing.assert_array_equal(again[key], first[key])
    other = simulate(get_manoeuvre("dlc-dry"), seed=1).columns
    np.testing.assert_array_equal(other["u"], first["u"])       # noise does not feed back
    assert not np.array_equal(other["ay_m"], first["ay_m"])
