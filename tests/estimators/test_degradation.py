"""The strategy against the degradation table (vehcan/degradation.py), one lost input at a time,
on a closed-loop double lane change: what must go invalid does, what must keep working does (and
stays accurate), and everything is valid again soon after the input returns."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim_ecu.params import WHEELS
from sim_ecu.validate import sensor_samples
from vehcan.degradation import OUTPUTS, TABLE, flags_of
from vehcan.estimators.strategy import Strategy
from vehcan.estimators.types import SensorSample

LOST = (700, 760)          # samples: 7.0-7.6 s, in the middle of the lane change


def _as_valid_as(flags: dict, reference: dict) -> bool:
    """Every output but the slips valid that is valid in ``reference`` (the nominal run's
    sample). A slip goes out invalid on an unknown road wherever its force could be past ice's
    peak: in this lane change its force hovers about that line, and its flag with it,
    in the nominal run as in any other; its honesty is `test_slip`'s and the campaign's."""
    return all(flags[o] or not reference[o] for o in flags if not o.startswith("Slip"))


def _without(sample: SensorSample, message: str) -> SensorSample:
    """The sample as ingest releases it while ``message`` is lost: its signals invalid (and NaN)."""
    nan2, nan3 = np.full(2, np.nan), np.full(3, np.nan)
    if message == "WheelSpeedsFront":
        return dataclasses.replace(sample, omega=np.r_[nan2, sample.omega[2:]],
                                   omega_valid=np.array([False, False, True, True]))
    if message == "WheelSpeedsRear":
        return dataclasses.replace(sample, omega=np.r_[sample.omega[:2], nan2],
                                   omega_valid=np.array([True, True, False, False]))
    if message == "MotorTorques":
        return dataclasses.replace(sample, torque=np.full(4, np.nan), torque_valid=np.zeros(4, bool))
    if message == "ImuAccel":
        return dataclasses.replace(sample, accel=nan3, accel_valid=False)
    if message == "ImuRates":
        return dataclasses.replace(sample, gyro=nan3, gyro_valid=False)
    if message == "Steering":
        return dataclasses.replace(sample, steer_wheel_angle=np.nan, steer_valid=False)
    raise AssertionError(message)


@pytest.fixture(scope="module")
def dlc(run_manoeuvre):
    return run_manoeuvre("dlc-dry", 0)


@pytest.fixture(scope="module")
def nominal(dlc):
    strategy = Strategy()
    return [strategy.step(s, 0.01) for s in sensor_samples(dlc)]


@pytest.mark.parametrize("message", list(TABLE))
def test_losing_an_input_degrades_as_the_table_says(dlc, nominal, message):
    row = TABLE[message]
    strategy = Strategy()
    run = []
    for k, s in enumerate(sensor_samples(dlc)):
        run.append(strategy.step(_without(s, message) if LOST[0] <= k < LOST[1] else s, 0.01))
    before = flags_of(nominal[LOST[0] - 1])
    assert all(v for o, v in before.items() if not o.startswith("Slip")), \
        "every output but the slips is valid in the nominal run before the loss"
    for k in range(LOST[0], LOST[1]):
        flags, ref = flags_of(run[k]), flags_of(nominal[k])
        assert not any(flags[o] for o in row.invalid), (k, [o for o in row.invalid if flags[o]])
        assert _as_valid_as({o: flags[o] for o in row.kept}, ref), \
            (k, [o for o in row.kept if not flags[o]])
        e = run[k]
        for name in ("fx", "fy", "fz", "slip"):          # an invalid value never looks like one
            values, valid = getattr(e, name), getattr(e, f"{name}_valid")
            assert np.all(np.isnan(values[~valid])) and np.all(np.isfinite(values[valid]))
    # what keeps working stays close to the nominal run
    c = dlc.columns
    gap = slice(LOST[0], LOST[1])
    u = c["u"][gap]
    vx = np.array([e.vx for e in run[gap]])
    vxb = np.array([e.vx_baseline for e in run[gap]])
    assert np.max(np.abs(vx - u)) < 0.25 and np.max(np.abs(vxb - u)) < 0.4
    if "Fz_FL_Valid" in row.kept:
        fz = np.array([e.fz for e in run[gap]])
        fz_true = np.column_stack([c[f"Fz_{w}"][gap] for w in WHEELS])
        assert np.max(np.abs(fz - fz_true)) < 0.1 * np.max(fz_true)
    assert run[LOST[1] + 50].mass == pytest.approx(nominal[LOST[1] + 50].mass, rel=2e-3)
    # recovery: every output valid again within 0.5 s of the input's return, and for good
    back = next(k for k in range(LOST[1], len(run))
                if _as_valid_as(flags_of(run[k]), flags_of(nominal[k])))
    assert back - LOST[1] <= 50, back - LOST[1]
    assert all(_as_valid_as(flags_of(run[k]), flags_of(nominal[k])) for k in range(back, back + 200))
    # ... and as accurate as without the loss, 1-3 s later (RMS error against the plant)
    late = slice(LOST[1] + 100, LOST[1] + 300)
    for name, label in (("fx", "Fx"), ("fy", "Fy"), ("fz", "Fz")):
        true = np.column_stack([c[f"{label}_{w}"][late] for w in WHEELS])
        err = np.sqrt(np.mean((np.array([getattr(e, name) for e in run[late]]) - true) ** 2))
        ref = np.sqrt(np.mean((np.array([getattr(e, name) for e in nominal[late]]) - true) ** 2))
        assert err < 1.25 * ref + 20.0, (label, err, ref)


def test_the_table_names_only_published_outputs():
    for row in TABLE.values():
        assert set(row.invalid) <= set(OUTPUTS) and row.fallback


def test_the_docs_show_the_table_as_it_is():
    from pathlib import Path

    from vehcan.degradation import markdown

    page = (Path(__file__).resolve().parents[2] / "docs" / "faults.md").read_text()
    assert markdown() in page, "docs/faults.md's degradation table is stale: paste vehcan.degradation.markdown()"


def test_a_silent_gap_restarts_every_module_cleanly(dlc, nominal):
    """No sample at all for 0.3 s (a silent bus), then the data comes back with dt = 0.31 s:
    nothing published as valid is off, and everything is valid and accurate again soon."""
    strategy = Strategy()
    c = dlc.columns
    run = {}
    last_t = None
    for k, s in enumerate(sensor_samples(dlc)):
        if LOST[0] <= k < LOST[0] + 30:
            continue
        run[k] = strategy.step(s, 0.01 if last_t is None else s.t - last_t)
        last_t = s.t
    after = [k for k in sorted(run) if k >= LOST[0] + 30]
    nominal_err = {label: max(np.max(np.abs(getattr(nominal[k], name) - np.array(
        [c[f"{label}_{w}"][k] for w in WHEELS]))) for k in after) for name, label in (("fx", "Fx"), ("fz", "Fz"))}
    for k in after:
        e = run[k]
        if e.vx_valid:
            assert abs(e.vx - c["u"][k]) < 0.25, (k, e.vx, c["u"][k])
        if e.vx_baseline_valid:
            assert abs(e.vx_baseline - c["u"][k]) < 0.4, k
        for name, label in (("fx", "Fx"), ("fz", "Fz")):
            true = np.array([c[f"{label}_{w}"][k] for w in WHEELS])
            valid = getattr(e, f"{name}_valid")
            err = np.abs(getattr(e, name)[valid] - true[valid])
            assert np.all(err < 1.5 * nominal_err[label] + 50.0), (k, label, err, nominal_err[label])
        assert abs(e.mass - nominal[k].mass) < 0.002 * nominal[k].mass
    back = next(k for k in after if _as_valid_as(flags_of(run[k]), flags_of(nominal[k])))
    assert back - after[0] <= 50
    assert all(_as_valid_as(flags_of(run[k]), flags_of(nominal[k]))
               for k in after if back <= k < back + 200)


def test_mask_clears_exactly_the_table_bits(nominal):
    from vehcan.degradation import mask

    e = nominal[LOST[0]]
    ref = flags_of(e)
    for message, row in TABLE.items():
        flags = flags_of(mask(e, [message]))
        assert [o for o in OUTPUTS if not flags[o]] == [o for o in OUTPUTS
                                                        if o in row.invalid or not ref[o]]
    both = flags_of(mask(e, ["ImuAccel", "Steering"]))
    assert not any(both[o] for o in set(TABLE["ImuAccel"].invalid) | set(TABLE["Steering"].invalid))
    masked = mask(e, ["MotorTorques"])
    assert np.all(np.isnan(masked.fx)) and np.all(np.isfinite(e.fx)), "a copy, the original untouched"
