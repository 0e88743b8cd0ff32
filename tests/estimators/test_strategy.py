"""The whole strategy on a short closed-loop run of the plant, and its validity flags."""
import math

import numpy as np
import pytest

from sim_ecu.validate import nrms_percent, run_strategy, score
from vehcan.estimators.strategy import Strategy
from vehcan.estimators.types import SensorSample

WHEELS = ("FL", "FR", "RL", "RR")


@pytest.fixture(scope="module")
def dlc(run_manoeuvre):
    result = run_manoeuvre("dlc-dry", 3)
    return result, run_strategy(result)


def test_closed_loop_estimates_track_the_plant(dlc):
    result, trace = dlc
    row = score(result, trace)
    for w in WHEELS:
        assert row["nrms_percent"]["Fx"][w] < 4.0
        assert row["nrms_percent"]["Fy"][w] < 14.0
        assert row["nrms_percent"]["Fz"][w] < 5.0
    assert row["nrms_percent"]["Vx"] < 1.5
    assert row["nrms_percent"]["Vx"] < row["nrms_percent"]["Vx_baseline"]
    assert row["mass_error_percent"] < 1.0
    assert row["mass_converge_s"] < 4.0


def test_nrms_counts_missing_estimates_as_errors():
    actual = np.array([0.0, 1.0, 2.0, 1.0])
    assert nrms_percent(actual, actual) == 0.0
    # one of four samples missing: error 1 -> rms 0.5, over max |actual| 2 -> 25 %
    assert nrms_percent(actual, np.array([0.0, np.nan, 2.0, 1.0])) == pytest.approx(25.0)


def _sample(t, **overrides):
    values = dict(t=t, torque=np.full(4, 100.0), omega=np.full(4, 40.0), steer_wheel_angle=0.0,
                  accel=np.array([1.0, 0.0, 9.81]), gyro=np.zeros(3))
    values.update(overrides)
    return SensorSample(**values)


def test_validity_drops_with_nan_or_missing_inputs_and_recovers():
    s = Strategy()
    for k in range(200):
        e = s.step(_sample(k * 0.01), 0.01)
    assert np.all(e.fx_valid) and np.all(e.fz_valid) and e.vx_valid and e.roll_valid
    # one wheel speed NaN: that wheel's force goes invalid and no NaN reaches a valid output
    e = s.step(_sample(2.0, omega=np.array([40.0, math.nan, 40.0, 40.0])), 0.01)
    assert not e.fx_valid[1] and e.fx_valid[0] and math.isnan(e.fx[1])
    # IMU flagged invalid: vertical and lateral forces and angles invalid, Fx continues
    e = s.step(_sample(2.01, accel_valid=False), 0.01)
    assert not np.any(e.fz_valid) and not np.any(e.fy_valid) and not e.roll_valid
    assert np.all(e.fx_valid[[0, 2, 3]])
    for name in ("fx", "fy", "fz", "slip"):
        values, flags = getattr(e, name), getattr(e, name + "_valid")
        assert np.all(np.isfinite(values[flags]))
    # inputs back: everything recovers within a second
    for k in range(100):
        e = s.step(_sample(2.02 + k * 0.01), 0.01)
    assert np.all(e.fx_valid) and np.all(e.fz_valid) and e.roll_valid and e.vx_valid
    assert math.isfinite(e.mass) and e.mass_valid
