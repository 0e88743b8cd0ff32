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


def test_the_road_friction_is_not_told_a_heading_it_does_not_have():
    """Without a valid steering angle the strategy reads the front wheels as straight ahead
    (for V_x it uses the rear ones); the friction module gets no front-wheel heading at all."""
    s, seen = Strategy(), []
    step = s.friction.step
    s.friction.step = lambda *a: (seen.append(a[8]), step(*a))
    for k in range(50):
        s.step(_sample(k * 0.01, steer_wheel_angle=0.5), 0.01)
    assert seen[-1] != (0.0, 0.0) and all(map(math.isfinite, seen[-1]))
    for k in range(5):
        s.step(_sample(0.5 + k * 0.01, steer_wheel_angle=0.5, steer_valid=False), 0.01)
    assert not any(map(math.isfinite, seen[-1]))


def test_the_slip_curve_is_the_road_the_friction_module_knows():
    """Issue 13 item 1: the slip filter's curve and gate follow the road friction once that is
    valid (`FrictionEstimator.road`, one step behind), and the dry curve while it is not."""
    s = Strategy()
    for k in range(20):
        s.step(_sample(k * 0.01), 0.01)
    assert s.friction.road() is None and s.slip._road is None
    s.friction.road = lambda: (0.4, 0.34)
    for k in range(2):
        s.step(_sample(0.2 + k * 0.01), 0.01)
    assert s.slip._road == (0.4, 0.34)


def test_step_values_are_the_estimates_in_value_fields_order():
    """`Strategy.step_values` (replay's path) and `Strategy.step` give the same outputs, field by
    field, through lost inputs, a silent gap and recovery; and replay's CSV columns are the first
    `VALUE_FIELDS`."""
    from vehcan.estimators.strategy import VALUE_FIELDS
    from vehcan.replay import COLUMNS

    n = COLUMNS.index("sample_counter")
    assert [c.lower() for c in COLUMNS[:n]] == [f.lower() for f in VALUE_FIELDS[:n]]
    # then the 1-sigmas of those values, in the same order, and mu-hat
    std = [c.lower() for c in COLUMNS[n + 1:] if c.endswith("_std") and c != "mu_std"]
    assert std == [f.lower() for f in VALUE_FIELDS if f.endswith("_std") and not f.startswith("mu")]
    assert COLUMNS[-3:] == ["mu", "mu_valid", "mu_std"]
    rng = np.random.default_rng(0)
    a, b = Strategy(), Strategy()
    checked_invalid = 0
    for k in range(400):
        over = {}
        if 150 <= k < 160:
            over["omega"] = np.array([40.0, math.nan, 40.0, 40.0])
        if 200 <= k < 210:
            over.update(accel_valid=False, steer_valid=False)
        over["torque"] = 100.0 + 20.0 * rng.standard_normal(4)
        sample = _sample(k * 0.01, **over)
        dt = 0.2 if k == 300 else 0.01            # a silent gap (stepped over first)
        e, v = a.step(sample, dt), b.step_values(sample, dt)
        assert len(v) == len(VALUE_FIELDS)
        for i, name in enumerate(VALUE_FIELDS):
            if name in ("vx_baseline", "vx_baseline_valid", "mass_valid", "mass_std", "vx_std", "roll_valid",
                        "pitch_valid", "roll_std", "pitch_std", "mass_converged", "vx_valid",
                        "t", "mass", "vx", "roll", "pitch") or name.startswith("mu"):
                got = getattr(e, name)
            else:
                base, w, *rest = name.split("_")
                got = getattr(e, base + ("_" + rest[0] if rest else ""))[WHEELS.index(w)]
            assert got == v[i] or (math.isnan(got) and math.isnan(v[i])), (k, name)
        checked_invalid += not all(e.fx_valid)
    assert checked_invalid >= 10            # the lost wheel speed was seen
