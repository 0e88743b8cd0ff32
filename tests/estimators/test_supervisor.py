"""The physics supervisor (vehcan/estimators/supervisor.py): the tyre forces against the body they
push, alone and in the strategy with frames that pass their checks and carry nonsense."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim_ecu.validate import sensor_samples
from vehcan.errors import VehcanError
from vehcan.estimators.strategy import Strategy
from vehcan.estimators.supervisor import PhysicsSupervisor, SupervisorConfig

M = 1720.0


def _check(sup, fx, ax, speed=20.0, ay=0.0):
    return sup.forces_agree(fx, (True,) * 4, (1.0, 1.0), M, 30.0, ax, ay, speed, True)


def test_forces_that_push_the_car_as_it_accelerates_agree():
    sup = PhysicsSupervisor(0.5 * 1.2 * 0.7)
    drag = 0.5 * 1.2 * 0.7 * 20.0 ** 2
    share = (M * 2.0 + drag) / 4.0
    assert _check(sup, (share,) * 4, 2.0)
    assert sup.disagreements == 0 and abs(sup.residual) < 1.0


def test_a_brake_frame_against_a_positive_ax_disagrees_and_is_counted():
    """A real drive: one brake-pressure frame gave sum F_x = -8.6 kN while a_x was +0.7."""
    sup = PhysicsSupervisor(0.5 * 1.2 * 0.7)
    assert not _check(sup, (-2150.0,) * 4, 0.7)
    assert sup.disagreements == 1 and sup.residual < -8000.0
    assert abs(sup.residual) > sup.config.k_sigma * sup.sigma


def test_nothing_is_checked_without_all_forces_or_the_accelerometer():
    sup = PhysicsSupervisor(0.0)
    assert sup.forces_agree((-2150.0,) * 4, (True, True, True, False), (1.0, 1.0), M, 30.0, 0.7,
                            0.0, 20.0, True)
    assert sup.forces_agree((-2150.0,) * 4, (True,) * 4, (1.0, 1.0), M, 30.0, 0.7, 0.0, 20.0, False)
    assert sup.forces_agree((math.nan,) * 4, (True,) * 4, (1.0, 1.0), M, 30.0, 0.7, 0.0, 20.0, True)
    assert sup.forces_agree((-2150.0,) * 4, (True,) * 4, (math.nan, 1.0), M, 30.0, 0.7, 0.0, 20.0,
                            True)
    assert sup.disagreements == 0


def test_config_rejects_nonsense():
    with pytest.raises(VehcanError, match="k_sigma"):
        SupervisorConfig(k_sigma=0.0)


@pytest.fixture(scope="module")
def dlc(run_manoeuvre):
    return run_manoeuvre("dlc-dry", 0)


def test_clean_data_costs_nothing(dlc):
    """The paper's lane change: not one sample's forces contradict the body."""
    strategy = Strategy()
    for s in sensor_samples(dlc):
        strategy.step(s, 0.01)
    assert strategy.supervisor.disagreements == 0


def test_torque_on_standing_wheels_is_no_valid_force_and_teaches_the_mass_nothing(dlc):
    """1000 N m on every wheel with the wheels at 0 (frames with a valid CRC and
    counter) gave Fx valid in 1200 of 1200 wheel-ticks, 1-8.5 kN off, and moved the mass."""
    strategy = Strategy()
    samples = list(sensor_samples(dlc))
    for s in samples[:900]:
        e = strategy.step(s, 0.01)
    mass_before, n_before = e.mass, strategy.mass.updates
    forged_valid = 0
    for s in samples[900:1200]:
        forged = dataclasses.replace(s, torque=np.full(4, 1000.0), omega=np.zeros(4))
        e = strategy.step(forged, 0.01)
        forged_valid += int(np.count_nonzero(e.fx_valid))
    assert forged_valid == 0
    assert strategy.mass.updates == n_before and e.mass == pytest.approx(mass_before, abs=1e-6)


def test_a_forged_braking_torque_on_turning_wheels_is_caught_by_the_force_balance(dlc):
    """-1500 N m on every wheel (in range, valid frames) while the car cruises: each wheel's force
    observer reads a plausible braking force, the accelerometer no deceleration. The supervisor
    flags every such sample: no force goes out valid, the mass learns nothing."""
    strategy = Strategy()
    samples = list(sensor_samples(dlc))
    for s in samples[:900]:
        e = strategy.step(s, 0.01)
    mass_before, n_before = e.mass, strategy.mass.updates
    flagged, forged_valid = strategy.supervisor.disagreements, 0
    for s in samples[900:960]:
        e = strategy.step(dataclasses.replace(s, torque=np.full(4, -1500.0)), 0.01)
        forged_valid += int(np.count_nonzero(e.fx_valid))
    assert strategy.supervisor.disagreements - flagged >= 50
    assert forged_valid <= 4      # the first forged sample, the observer not yet moved far
    assert strategy.mass.updates <= n_before + 1 and abs(e.mass - mass_before) < 1e-3 * mass_before
