"""The production sensor set (issue 14 item 6): yaw rate, a_x and a_y only, as an ESC cluster
gives them; every estimate still out, roll and pitch on their models with an honest 1-sigma."""
import dataclasses

import numpy as np
import pytest

from sim_ecu.validate import run_strategy, score, sensor_samples
from vehcan.config import ConfigError, load_config
from vehcan.estimators.strategy import Strategy

WHEELS = ("FL", "FR", "RL", "RR")


@pytest.fixture(scope="module")
def slalom(run_manoeuvre):
    return run_manoeuvre("slalom-dry", 0)


def test_without_roll_rate_pitch_rate_and_a_z_every_estimate_is_still_given(slalom):
    full = score(slalom, run_strategy(slalom))
    production = score(slalom, run_strategy(slalom, sensor_set="production"))
    for quantity in ("Fx", "Fy", "Fz"):
        for w in WHEELS:
            assert production["nrms_percent"][quantity][w] <= full["nrms_percent"][quantity][w] + 0.3
    assert production["nrms_percent"]["Vx"] <= full["nrms_percent"]["Vx"] + 0.05
    assert abs(production["mass_error_percent"]) < 0.13          # the paper's slalom: 0.13 %


def _run(result, absent):
    config = load_config()
    config = dataclasses.replace(config, sensors=dataclasses.replace(config.sensors, absent=absent))
    s = Strategy(config)
    t = result.columns["t"]
    out = []
    for k, sample in enumerate(sensor_samples(result, absent)):
        out.append(s.step(sample, float(t[k] - t[k - 1]) if k else 0.01))
    return out


def test_the_model_only_angles_are_published_and_their_sigma_is_honest(slalom):
    """Without the roll and pitch gyros the planes run on their models and are published; the
    published 1-sigma (the filter's plus the model's spec tolerances) holds the plant's angles
    within 2 sigma in >= 90 % of the samples, with or without the gyros."""
    late = slice(200, None)
    for absent in ((), ("accel_z", "roll_rate", "pitch_rate")):
        out = _run(slalom, absent)
        assert all(e.roll_valid and e.pitch_valid and all(e.fz_valid) for e in out[late])
        for angle, truth in (("roll", "phi"), ("pitch", "theta")):
            err = np.array([getattr(e, angle) for e in out[late]]) - slalom.columns[truth][late]
            sigma = np.array([getattr(e, f"{angle}_std") for e in out[late]])
            assert np.mean(np.abs(err) <= 2 * sigma) >= 0.9, (absent, angle)


def test_a_lost_roll_gyro_on_a_car_that_has_one_still_invalidates_the_roll(slalom):
    """Absent by design is modelled; lost (a fitted sensor gone) is a fault, as the degradation
    table says."""
    s = Strategy()
    t = slalom.columns["t"]
    for k, sample in enumerate(sensor_samples(slalom)):
        if k >= 300:
            sample = dataclasses.replace(sample, gyro_valid=False)
        e = s.step(sample, float(t[k] - t[k - 1]) if k else 0.01)
        if k == 310:
            assert not e.roll_valid and not e.pitch_valid
            return


def test_sensors_absent_names_inputs_or_is_refused(tmp_path):
    base = (load_config.__defaults__[0]).read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(base.replace("[sensors]\n", '[sensors]\nabsent = ["accel_w"]\n', 1))
    with pytest.raises(ConfigError, match="absent: unknown input 'accel_w'"):
        load_config(bad)
    bad.write_text(base.replace("[sensors]\n", '[sensors]\nabsent = "accel_z"\n', 1))
    with pytest.raises(ConfigError, match=r"\[sensors\] absent must be a list of input names"):
        load_config(bad)
    good = tmp_path / "good.toml"
    good.write_text(base.replace("[sensors]\n", '[sensors]\nabsent = ["accel_z", "roll_rate", "pitch_rate"]\n', 1))
    assert load_config(good).absent_inputs == {"accel_z", "roll_rate", "pitch_rate"}
    assert Strategy(load_config(good)).absent == {"accel_z", "roll_rate", "pitch_rate"}
