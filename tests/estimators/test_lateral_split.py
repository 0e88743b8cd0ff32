"""The left/right split of an axle's lateral force (`vehcan.estimators.lateral_split`): physics of
the blend between the linear range (degressive cornering stiffness) and the friction limit."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vehcan.estimators.lateral_split import axle_shares

PEAK = 2.0 * 1720.0 * 9.81 / 4.0     # N, twice a mid-size car's mean corner load
LIGHT, HEAVY = 2500.0, 5500.0        # N, an axle's inner and outer wheel in a turn
FZ = (LIGHT, HEAVY, LIGHT, HEAVY)


def _front(fy_axle: float, fx=(0.0, 0.0, 0.0, 0.0), fz=FZ, mu=1.0) -> tuple[float, float]:
    s = axle_shares(fz, fx, fy_axle, 0.0, PEAK, mu)
    return s[0], s[1]


def test_each_axle_pair_sums_to_one_and_stays_in_0_1():
    rng = np.random.default_rng(3)
    for _ in range(500):
        fz = tuple(rng.uniform(-500.0, 9000.0, 4).tolist())
        fx = tuple(rng.uniform(-4000.0, 4000.0, 4).tolist())
        s = axle_shares(fz, fx, rng.uniform(-9e3, 9e3), rng.uniform(-9e3, 9e3), PEAK,
                        rng.uniform(0.2, 1.2))
        assert s[0] + s[1] == pytest.approx(1.0) and s[2] + s[3] == pytest.approx(1.0)
        assert all(0.0 <= v <= 1.0 for v in s)


def test_in_the_linear_range_the_light_wheel_carries_more_than_its_load_share():
    # cornering stiffness sin(2 atan(Fz / F_peak)) is degressive: the share lies between the load
    # share and an even split
    light, heavy = _front(0.0)
    load_share = LIGHT / (LIGHT + HEAVY)
    assert load_share < light < 0.5
    k = lambda f: math.sin(2.0 * math.atan(f / PEAK))
    assert light == pytest.approx(k(LIGHT) / (k(LIGHT) + k(HEAVY)))


def test_at_the_friction_limit_the_split_is_the_load_share():
    fy_limit = 1.0 * (LIGHT + HEAVY)
    light, heavy = _front(fy_limit)
    assert light == pytest.approx(LIGHT / (LIGHT + HEAVY))
    # the limit is mu_ref's: on a road assumed at 0.5, half the force is the limit already
    assert _front(0.5 * (LIGHT + HEAVY), mu=0.5)[0] == pytest.approx(LIGHT / (LIGHT + HEAVY))
    # longitudinal force uses up the same grip (combined utilisation)
    assert _front(0.6 * (LIGHT + HEAVY), fx=(2600.0, 3800.0, 0.0, 0.0))[0] == pytest.approx(
        LIGHT / (LIGHT + HEAVY))


def test_the_share_moves_monotonically_from_stiffness_to_load_share():
    shares = [_front(u * (LIGHT + HEAVY))[0] for u in np.linspace(0.0, 1.0, 21)]
    assert np.all(np.diff(shares) <= 1e-12)
    assert shares[0] > shares[-1]


def test_a_lifted_wheel_carries_nothing_and_an_unloaded_axle_splits_evenly():
    for fy in (0.0, 3000.0):
        s = axle_shares((0.0, 6000.0, -50.0, 5000.0), (0.0,) * 4, fy, fy, PEAK, 1.0)
        assert s[0] == 0.0 and s[1] == 1.0 and s[2] == 0.0 and s[3] == 1.0
    assert axle_shares((0.0, 0.0, 0.0, 0.0), (0.0,) * 4, 100.0, 100.0, PEAK, 1.0) == (0.5,) * 4


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_axle_force_falls_back_to_the_load_share(bad):
    light, heavy = _front(bad)
    assert light == pytest.approx(LIGHT / (LIGHT + HEAVY)) and math.isfinite(heavy)
