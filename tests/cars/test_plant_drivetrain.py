"""The plant's axle drivetrain as a production car measures it (issue 14 items 5 and 8): the
motor's shaft torque, the master cylinder's pressure, and traction control; and the mass
supervisor on such a car."""
import math

import numpy as np
import pytest

from sim_ecu.drivetrain import Drivetrain, readings

WHEELS = ("FL", "FR", "RL", "RR")


def _columns(applied, demand):
    applied, demand = np.atleast_2d(applied), np.atleast_2d(demand)
    c = {f"T_{w}": applied[:, i] for i, w in enumerate(WHEELS)}
    c.update({f"T_demand_{w}": demand[:, i] for i, w in enumerate(WHEELS)})
    return c


FWD = Drivetrain(kind="front_axle", gear_ratio=10.0, brake_gain_front=20.0, brake_gain_rear=10.0,
                 pressure_noise_std=0.0, brake_pressures="master")


def test_a_pair_that_spins_together_gets_a_motor_cut_and_no_brake():
    out = readings(_columns([300.0, 300.0, 0.0, 0.0], [500.0, 500.0, 0.0, 0.0]), FWD, seed=0)
    assert out["motor_torque_m_front"][0] == pytest.approx(60.0)     # 2 x 300 / 10
    assert out["brake_torque_FL"][0] == 0.0 and out["brake_torque_FR"][0] == 0.0
    assert out["brake_pressure_m"][0] == 0.0


def test_the_wheel_that_spins_more_is_braked_by_the_difference():
    out = readings(_columns([400.0, 250.0, 0.0, 0.0], [500.0, 500.0, 0.0, 0.0]), FWD, seed=0)
    assert out["motor_torque_m_front"][0] == pytest.approx(80.0)     # what both lost is cut
    assert out["brake_torque_FL"][0] == 0.0
    assert out["brake_torque_FR"][0] == pytest.approx(150.0)
    # invisible on the bus: the master cylinder holds the driver's (no) braking demand
    assert out["brake_pressure_m"][0] == 0.0
    # each wheel then gets what the plant applied: motor half minus its brake
    assert 0.5 * 80.0 * 10.0 - out["brake_torque_FR"][0] == pytest.approx(250.0)


def test_the_master_pressure_is_the_drivers_demand_at_the_spec_gains():
    demand = [-400.0, -400.0, -150.0, -150.0]
    true_scale = Drivetrain(**{**FWD.__dict__, "gain_scale": 1.2})
    out = readings(_columns(demand, demand), true_scale, seed=0)
    assert out["brake_pressure_m"][0] == pytest.approx(1100.0 / (60.0 * 1.2))
    # an ABS cut on one wheel does not change it (the ESC's valves sit after the master cylinder)
    cut = readings(_columns([-200.0, -400.0, -150.0, -150.0], demand), true_scale, seed=0)
    assert cut["brake_pressure_m"][0] == pytest.approx(out["brake_pressure_m"][0])
    assert cut["brake_pressure_m_FL"][0] < cut["brake_pressure_m_FR"][0]


def test_a_pressure_layout_other_than_wheel_or_master_is_refused():
    from sim_ecu.errors import SimEcuError

    with pytest.raises(SimEcuError, match="wheel or master"):
        Drivetrain(kind="front_axle", brake_pressures="axle")


def test_the_mass_supervisor_gates_a_driven_pair_on_its_spin_against_each_other():
    """The slip filter cannot say a driven wheel's slip near its friction peak (inf); the pair's
    spin against each other says whether the ESC may be braking one of them unseen."""
    pytest.importorskip("opendbc", reason="the car profile's DBC comes from opendbc (vehcan[cars])")
    from vehcan.cars import resolve
    from vehcan.config import load_config
    from vehcan.estimators.strategy import Strategy

    strategy = Strategy(load_config(resolve("vw_egolf")))
    v, spin = strategy.vehicle, strategy.pair_spin
    slips = (math.inf, math.inf, 0.01, 0.01)
    r = v.wheel_radius_dynamic
    together = (12.0 / r, 12.0 / r, 10.0 / r, 10.0 / r)
    assert spin.max_abs_slip(slips, together, (True,) * 4, 0.0, 10.0) == pytest.approx(0.01)
    one = (14.0 / r, 12.0 / r, 10.0 / r, 10.0 / r)
    assert spin.max_abs_slip(slips, one, (True,) * 4, 0.0, 10.0) == pytest.approx(0.2)
    # turning left, the right wheel runs faster by yaw rate x track: no spin
    yaw = 0.1
    turning = ((10.0 - yaw * v.track_front / 2) / r, (10.0 + yaw * v.track_front / 2) / r,
               10.0 / r, 10.0 / r)
    assert spin.max_abs_slip(slips, turning, (True,) * 4, yaw, 10.0) == pytest.approx(0.01)
    # a wheel speed missing, or no yaw rate: unknown
    assert spin.max_abs_slip(slips, together, (False, True, True, True), 0.0, 10.0) == math.inf
    assert spin.max_abs_slip(slips, together, (True,) * 4, math.inf, 10.0) == math.inf
    # in-wheel motors (each wheel's torque measured): each wheel's own slip, as before
    native = Strategy(load_config()).pair_spin
    assert native.max_abs_slip((math.inf, 0.0, 0.0, 0.0), together, (True,) * 4, 0.0, 10.0) == math.inf
