"""Car profiles (issue 14 item 7): the shipped production cars as vehcan configurations, the
plant's twin of each, and the CLI that lists and loads them."""
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from sim_ecu.cars import estimator_vehicle, load_car, names
from sim_ecu.params import load_tyre
from vehcan import cars
from vehcan.config import ConfigError, load_config

pytest.importorskip("opendbc", reason="the car profiles' DBCs come from opendbc (vehcan[cars])")

SHIPPED = tuple(cars.shipped())


def test_two_cars_ship_and_the_bench_plays_each():
    assert {"vw_egolf", "hyundai_kona_ev"} <= set(SHIPPED)
    assert set(names()) == set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_a_profile_is_a_whole_configuration_on_an_opendbc_bus(name):
    config = load_config(cars.resolve(name))
    assert config.signal_map() is not None
    assert str(config.signal_map().dbc).startswith("opendbc:")
    used = set(config.signal_map().used)
    # what the issue asks of a production bus: wheel speeds, yaw rate, a_x, a_y, steering, torque
    assert {f"wheel_speed_{w}" for w in ("FL", "FR", "RL", "RR")} <= used
    assert {"yaw_rate", "accel_x", "accel_y", "steering_wheel_angle", "motor_torque_front",
            "brake_pressure"} <= used
    assert {"accel_z", "roll_rate", "pitch_rate"} <= set(config.absent_inputs)
    info = cars.info(cars.resolve(name))
    assert info.title and info.summary and info.drivetrain.startswith("front_axle")
    raw = tomllib.loads(cars.resolve(name).read_text())
    assert raw["car"]["sources"], "a profile names the sources of its figures"


@pytest.mark.parametrize("name", SHIPPED)
def test_the_profile_tells_vehcan_of_the_car_the_plant_drives(name):
    """The profile's [vehicle] is the plant car's spec sheet as an estimator takes it (whole-vehicle
    CG and yaw inertia; the tyre's radii are the profile's, being the tyre's)."""
    car = load_car(name)
    profile = load_config(car.profile).vehicle
    tyre = load_tyre(wheel_spin_inertia=car.spec.wheel_spin_inertia)
    want = estimator_vehicle(car.spec, tyre, loaded_radius=profile.wheel_radius_loaded,
                             dynamic_radius=profile.wheel_radius_dynamic)
    for key, value in want.items():
        assert getattr(profile, key) == pytest.approx(value, rel=2e-3, abs=1e-4), key


def test_the_bench_vehicle_reproduces_the_native_configuration():
    """The same rule gives the native configuration's figures from the bench car."""
    from sim_ecu.params import load_vehicle

    spec = load_vehicle()
    native = load_config().vehicle
    got = estimator_vehicle(spec, load_tyre(wheel_spin_inertia=spec.wheel_spin_inertia),
                            loaded_radius=native.wheel_radius_loaded,
                            dynamic_radius=native.wheel_radius_dynamic)
    for key in ("cg_to_front_axle", "cg_height", "yaw_inertia", "mass_nominal"):
        assert got[key] == pytest.approx(getattr(native, key), rel=2e-3), key


def test_an_unknown_car_names_the_shipped_ones():
    with pytest.raises(ConfigError, match="vw_egolf"):
        cars.resolve("trabant")


def test_a_users_profile_is_a_file_and_its_car_table_is_checked(tmp_path):
    text = cars.resolve("vw_egolf").read_text()
    mine = tmp_path / "mine.toml"
    mine.write_text(text.replace('title = "', 'colour = "red"\ntitle = "', 1))
    with pytest.raises(ConfigError, match=r"\[car\] unknown key 'colour'"):
        load_config(cars.resolve(str(mine)))
    mine.write_text(text)
    assert cars.resolve(str(mine)) == mine
    assert load_config(mine).signal_map() is not None


def _vehcan(*args):
    return subprocess.run([sys.executable, "-m", "vehcan.cli", *args], capture_output=True,
                          text=True, timeout=120)


def test_vehcan_cars_lists_the_profiles_and_check_config_takes_a_car():
    out = _vehcan("cars")
    assert out.returncode == 0, out.stderr
    for name in SHIPPED:
        assert name in out.stdout
    out = _vehcan("check-config", "--car", "hyundai_kona_ev")
    assert out.returncode == 0, out.stderr
    out = _vehcan("check-config", "--car", "vw_egolf", "config/vehcan.toml")
    assert out.returncode == 2 and "--car" in out.stderr and len(out.stderr.strip().splitlines()) <= 2


@pytest.mark.parametrize("name", SHIPPED)
def test_the_car_on_the_paper_wet_slalom_is_within_the_paper(name):
    """The paper's hardest manoeuvre for a front-driven car (its driven wheels at the slip limiter
    throughout the run-up, the payload to learn without braking data): every cell within Table 3."""
    from sim_ecu.validate import PAPER_TABLES, validate

    doc = validate(["slalom-wet"], [0], car=load_car(name))
    row, paper = doc["manoeuvres"]["slalom-wet"], PAPER_TABLES["slalom-wet"]
    for label in ("Fx", "Fy", "Fz"):
        ours = np.array([row["nrms_percent"][label][w] for w in ("FL", "FR", "RL", "RR")])
        assert np.all(ours <= np.array(paper[label])), (label, ours)
    assert row["nrms_percent"]["Vx"] <= paper["Vx"]
    assert row["mass_error_percent"] <= paper["mass"]
