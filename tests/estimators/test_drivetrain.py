"""Drivetrains other than in-wheel motors (issue 14 item 5): an axle motor through an open
differential, friction brakes known as a pressure, and the brake gain learnt online."""
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from vehcan.config import ConfigError, load_config
from vehcan.errors import VehcanError
from vehcan.estimators.brake_gain import BrakeGain, BrakeGainConfig
from vehcan.estimators.drivetrain import Drivetrain, DrivetrainConfig

ROOT = Path(__file__).resolve().parents[2]
STAND_IN = "the example DBC has no pressure signal: another signal stands in for it"


def test_an_axle_motor_splits_equally_and_a_brake_opposes_the_rotation():
    box = Drivetrain(DrivetrainConfig(kind="front_axle", gear_ratio=9.0, brake_gain_front=20.0,
                                      brake_gain_rear=10.0))
    torque, ok, brake = box.wheel_torques((100.0, math.nan), (True, False), (0.0, 2.0, 1.0, 0.0),
                                          (True,) * 4, (40.0, 40.0, -40.0, 40.0))
    assert ok == (True, True, True, True)         # the rear motor's torque is not needed (FWD)
    assert torque[0] == pytest.approx(450.0)
    assert torque[1] == pytest.approx(450.0 - 40.0 * math.tanh(80.0))
    assert torque[2] == pytest.approx(10.0 * math.tanh(80.0))     # rolling backwards: +
    assert torque[3] == 0.0 and brake[1] == pytest.approx(40.0 * math.tanh(80.0))
    torque, ok, _ = box.wheel_torques((100.0, 0.0), (False, True), (0.0,) * 4, (True,) * 4,
                                      (40.0,) * 4)
    assert ok == (False, False, True, True) and math.isnan(torque[0])
    torque, ok, _ = box.wheel_torques((100.0, 0.0), (True, True), (0.0, math.nan, 0.0, 0.0),
                                      (True, True, True, True), (40.0,) * 4)
    assert ok == (True, False, True, True)


@pytest.mark.parametrize("section, message", [
    ('[drivetrain]\nkind = "awd"\n', "kind = 'awd': one of in_wheel, front_axle, rear_axle"),
    ('[drivetrain]\nkind = "front_axle"\ngear = 9\n', "unknown key 'gear'"),
    ('[drivetrain]\nkind = "front_axle"\nbrake_gain_front = 0\n', "brake_gain_front = 0 is outside"),
])
def test_a_bad_drivetrain_section_is_one_named_error(tmp_path, section, message):
    path = tmp_path / "car.toml"
    path.write_text((ROOT / "config" / "vehicle_midsize.toml").read_text() + "\n" + section)
    with pytest.raises(ConfigError, match=message):
        load_config(path)


def test_the_map_of_an_axle_car_asks_for_its_own_torque_inputs():
    from vehcan.can.signal_map import load_signal_map

    cfg = load_config(ROOT / "config" / "example_oem_bus.toml")
    fwd = DrivetrainConfig(kind="front_axle")
    with pytest.raises(ConfigError, match="drive_torque_FL is not an input of a front_axle drivetrain"):
        load_signal_map(cfg.inputs, base_dir=cfg.base_dir, wheel_radius=0.3, drivetrain=fwd)
    table = {k: v for k, v in cfg.inputs.items() if not k.startswith("drive_torque")}
    with pytest.raises(ConfigError, match=r"\[inputs.motor_torque_front\] is missing"):
        load_signal_map(table, base_dir=cfg.base_dir, wheel_radius=0.3, drivetrain=fwd)


def _learn(true_scale, *, mass_converged=True, seconds=2.0, onset=True):
    """A braking of 0.4 g at 20 m/s on a 1720 kg car: the wheel forces at the learner's scale."""
    r, m, g = 0.31, 1720.0, 9.81
    gain = BrakeGain(tolerance=0.1, accel_var=3.5e-4, loaded_radius=r, drag_area=0.0,
                     air_density=1.2)
    rng = np.random.default_rng(1)
    decel = 0.4 * g
    brake_total = m * decel * r                 # N m at the spec's gain giving decel if s = 1
    for k in range(int(seconds / 0.01)):
        ramp = min(1.0, k * 0.01 / 0.2) if onset else 1.0
        b = brake_total * ramp / true_scale     # the driver brakes for decel at the true gain
        brake = (0.3 * b, 0.3 * b, 0.2 * b, 0.2 * b)
        true_force = -true_scale * b / r
        ax = true_force / m + rng.normal(0.0, math.sqrt(3.5e-4))
        forces = tuple(-gain.scale * x / r for x in brake)
        gain.step(forces=forces, cos_delta=(1.0, 1.0), brake=brake, mass=m, mass_std=10.0,
                  mass_converged=mass_converged, ax=ax, ay=0.0, speed=20.0, ok=True)
    return gain


@pytest.mark.parametrize("true_scale", [0.85, 1.0, 1.15])
def test_the_brake_gain_is_learnt_from_the_force_balance(true_scale):
    gain = _learn(true_scale)
    assert abs(gain.scale - true_scale) <= 2 * gain.std and gain.std < 0.03


def test_no_brake_gain_is_learnt_before_the_mass_is_known():
    gain = _learn(1.15, mass_converged=False)
    assert gain.scale == 1.0 and gain.updates == 0 and gain.std >= 0.1


def test_a_bad_brake_gain_setting_is_named():
    with pytest.raises(VehcanError, match="settle_s"):
        BrakeGainConfig(settle_s=-1.0)


@pytest.fixture(scope="module")
def dlc_fwd():
    from sim_ecu.drivetrain import Drivetrain as PlantDrivetrain, driven_manoeuvre
    from sim_ecu.manoeuvres import get_manoeuvre
    from sim_ecu.simulate import simulate

    out = {}
    for scale in (1.0, 1.1):
        d = PlantDrivetrain("front_axle", gain_scale=scale)
        out[scale] = (d, simulate(driven_manoeuvre(get_manoeuvre("dlc-dry"), d), seed=0))
    return out


def test_on_the_plant_a_fwd_car_with_a_wrong_brake_gain_is_estimated_as_one_with_the_right(dlc_fwd):
    """The paper's lane change on a front-wheel-drive car (motor torque and four brake
    pressures), its true brake gain 10 % above the spec: the brake gain is learnt and the
    worst wheel's Fx comes out within 0.7 point of the exact-gain car's (measured 1.50 -> 2.08;
    unlearnt 3.87), every wheel within 1.2; the mass does not learn from the brakes at all (the
    same error either way)."""
    from sim_ecu.validate import run_strategy, score

    rows = {s: score(r, run_strategy(r, drivetrain=d)) for s, (d, r) in dlc_fwd.items()}
    fx = {s: row["nrms_percent"]["Fx"] for s, row in rows.items()}
    assert max(fx[1.1].values()) <= max(fx[1.0].values()) + 0.7
    for w in ("FL", "FR", "RL", "RR"):
        assert fx[1.1][w] <= fx[1.0][w] + 1.2
    assert rows[1.1]["mass_error_percent"] == pytest.approx(rows[1.0]["mass_error_percent"], abs=0.01)
    assert max(rows[1.0]["nrms_percent"]["Fx"].values()) < 1.6


def test_a_mapped_fwd_bus_composes_the_wheel_torques():
    """MappedIngest on a map of motor torque and brake pressures gives the wheel torques and the
    brakes' part of them."""
    import cantools

    from vehcan.can.mapped_ingest import MappedIngest
    from vehcan.can.signal_map import load_signal_map

    cfg = load_config(ROOT / "config" / "example_oem_bus.toml")
    db = cantools.database.load_file(str(ROOT / "dbc" / "examples" / "oem_example.dbc"))
    table = {k: v for k, v in cfg.inputs.items() if not k.startswith("drive_torque")}
    table["motor_torque_front"] = {"signal": "EDU_Torques.TORQUE_FL", "unit": "N.m"}
    # the example DBC has no pressure signal: three torques and the pitch rate stand in
    table["pitch_rate"] = {"absent": True}
    for w, sig in zip(("FL", "FR", "RL", "RR"), ("EDU_Torques.TORQUE_FR", "EDU_Torques.TORQUE_RL",
                                                 "EDU_Torques.TORQUE_RR", "IMU_Aux.PITCH_RATE")):
        table[f"brake_pressure_{w}"] = {"signal": sig, "unit": "bar",
                                        "unit_override_reason": STAND_IN}
    m = load_signal_map(table, base_dir=cfg.base_dir, wheel_radius=0.3043,
                        drivetrain=DrivetrainConfig(kind="front_axle", gear_ratio=9.0))
    ingest = MappedIngest(m)
    msgs = {name: db.get_message_by_name(name) for name in
            ("ESP_WheelSpeeds", "ESP_Motion", "IMU_Aux", "SAS_Steering", "EDU_Torques")}
    for k in range(3):
        for name, values in (("ESP_WheelSpeeds", {f"WHEEL_SPEED_{w}": 36.0 for w in ("FL", "FR", "RL", "RR")}),
                             ("ESP_Motion", {"YAW_RATE": 0, "LAT_ACCEL": 0, "LONG_ACCEL": 0}),
                             ("IMU_Aux", {"ROLL_RATE": 0, "PITCH_RATE": 0, "VERT_ACCEL": 1.0}),
                             ("SAS_Steering", {"STEER_ANGLE": 0}),
                             ("EDU_Torques", {"TORQUE_FL": 50.0, "TORQUE_FR": 0.0, "TORQUE_RL": 2.0,
                                              "TORQUE_RR": 1.0})):
            ingest.feed(msgs[name].frame_id, msgs[name].encode(values), k * 0.01)
    (s,) = ingest.due(0.025)
    assert all(s.torque_valid)
    assert s.torque[0] == pytest.approx(225.0) and s.torque[1] == pytest.approx(225.0 - 40.0, abs=1e-3)
    assert s.torque[2] == pytest.approx(-10.0, abs=1e-3) and s.brake_torque[2] == pytest.approx(10.0, abs=1e-3)
    assert dataclasses.is_dataclass(s)


@pytest.mark.parametrize("pressures, inputs", [
    ("axle", ("brake_pressure_front", "brake_pressure_rear")), ("master", ("brake_pressure",))])
def test_a_car_may_measure_its_brake_pressure_per_axle_or_at_the_master_cylinder(pressures, inputs):
    from vehcan.inputs import inputs_of

    used = inputs_of("front_axle", pressures)
    assert all(name in used for name in inputs)
    assert not any(name.startswith("brake_pressure_F") or name == "brake_pressure_RL"
                   for name in used if name not in inputs)
    with pytest.raises(VehcanError, match="brake_pressures = 'pedal'"):
        DrivetrainConfig(kind="front_axle", brake_pressures="pedal")


def test_a_master_cylinder_pressure_brakes_every_wheel():
    import cantools

    from vehcan.can.mapped_ingest import MappedIngest
    from vehcan.can.signal_map import load_signal_map

    cfg = load_config(ROOT / "config" / "example_oem_bus.toml")
    db = cantools.database.load_file(str(ROOT / "dbc" / "examples" / "oem_example.dbc"))
    table = {k: v for k, v in cfg.inputs.items() if not k.startswith("drive_torque")}
    table["motor_torque_front"] = {"signal": "EDU_Torques.TORQUE_FL", "unit": "N.m"}
    table["brake_pressure"] = {"signal": "EDU_Torques.TORQUE_RL", "unit": "bar",
                               "unit_override_reason": STAND_IN}
    m = load_signal_map(table, base_dir=cfg.base_dir, wheel_radius=0.3043,
                        drivetrain=DrivetrainConfig(kind="front_axle", brake_pressures="master"))
    ingest = MappedIngest(m)
    frames = {"ESP_WheelSpeeds": {f"WHEEL_SPEED_{w}": 36.0 for w in ("FL", "FR", "RL", "RR")},
              "ESP_Motion": {"YAW_RATE": 0, "LAT_ACCEL": 0, "LONG_ACCEL": 0},
              "IMU_Aux": {"ROLL_RATE": 0, "PITCH_RATE": 0, "VERT_ACCEL": 1.0},
              "SAS_Steering": {"STEER_ANGLE": 0},
              "EDU_Torques": {"TORQUE_FL": 0.0, "TORQUE_FR": 0.0, "TORQUE_RL": 2.0, "TORQUE_RR": 0.0}}
    for k in range(3):
        for name, values in frames.items():
            msg = db.get_message_by_name(name)
            ingest.feed(msg.frame_id, msg.encode(values), k * 0.01)
    (s,) = ingest.due(0.025)
    assert s.torque == pytest.approx([-40.0, -40.0, -20.0, -20.0], abs=1e-3)
    assert all(s.torque_valid)


def test_the_brake_gain_is_never_known_better_than_the_mass_nor_worse_than_the_spec():
    r, m = 0.31, 1720.0
    gain = BrakeGain(tolerance=0.1, accel_var=3.5e-4, loaded_radius=r, drag_area=0.0,
                     air_density=1.2)
    for _ in range(360000):                 # an hour without braking: back to the prior, no more
        gain.step(forces=(0.0,) * 4, cos_delta=(1.0, 1.0), brake=(0.0,) * 4, mass=m,
                  mass_std=34.4, mass_converged=True, ax=0.0, ay=0.0, speed=20.0, ok=True)
    assert gain.std == pytest.approx(0.1)
    brake = (600.0, 600.0, 400.0, 400.0)
    for _ in range(2000):                   # 20 s of steady braking, mass known to 2 %
        forces = tuple(-gain.scale * b / r for b in brake)
        gain.step(forces=forces, cos_delta=(1.0, 1.0), brake=brake, mass=m, mass_std=34.4,
                  mass_converged=True, ax=-sum(brake) / r / m, ay=0.0, speed=20.0, ok=True)
    assert gain.std >= 0.02 - 1e-9 and gain.updates > 0


def test_an_axle_drivetrain_without_a_signal_map_is_refused(tmp_path):
    from vehcan.preflight import preflight

    path = tmp_path / "fwd.toml"
    path.write_text((ROOT / "config" / "vehicle_midsize.toml").read_text()
                    + '\n[drivetrain]\nkind = "front_axle"\n')
    with pytest.raises(ConfigError, match=r'kind = "front_axle" needs its motor torque and brake '
                                          r"pressures mapped in \[inputs\]"):
        preflight(path, for_run=False)


def test_a_brake_gain_scale_for_in_wheel_motors_is_a_usage_error():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "sim_ecu.cli", "validate", "--manoeuvre", "all",
                          "--seeds", "0", "--brake-gain-scale", "1.1", "--json", "/tmp/never.json"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2 and "--brake-gain-scale needs --drivetrain" in out.stderr
