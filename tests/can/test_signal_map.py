"""A car's own DBC through the [inputs] signal map (issue 14 items 2 and 3): the map's checks, the
unit conversions, staleness, and the daemon on such a bus end to end."""
import math
import shutil
import subprocess
import sys
from pathlib import Path

import cantools
import numpy as np
import pytest

from vehcan.can.codec import Codec
from vehcan.can.mapped_ingest import MappedIngest
from vehcan.can.signal_map import load_signal_map
from vehcan.config import ConfigError, load_config

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "config" / "example_oem_bus.toml"
OEM_DBC = ROOT / "dbc" / "examples" / "oem_example.dbc"
DB = cantools.database.load_file(str(OEM_DBC))
CONFIG = load_config(EXAMPLE)
R_DYN = CONFIG.vehicle.wheel_radius_dynamic
G0 = 9.80665


def _inputs(**changes):
    """The example's [inputs] with entries replaced (None: removed)."""
    table = {k: (dict(v) if isinstance(v, dict) else v) for k, v in CONFIG.inputs.items()}
    for key, value in changes.items():
        if value is None:
            table.pop(key, None)
        else:
            table[key] = value
    return table


def _map(**changes):
    return load_signal_map(_inputs(**changes), base_dir=EXAMPLE.parent, wheel_radius=R_DYN)


def test_the_example_maps_every_input_of_the_car_bus():
    m = CONFIG.signal_map()
    assert len(m.inputs) == 15 and not m.absent and len(m.messages) == 5
    speed = {i.name: i for i in m.inputs}["wheel_speed_FL"]
    assert speed.factor == pytest.approx(1 / 3.6 / R_DYN)
    assert speed.stale_s == pytest.approx(0.06)            # three of its 20 ms cycles
    assert {i.name: i for i in m.inputs}["yaw_rate"].factor == pytest.approx(-math.pi / 180)


@pytest.mark.parametrize("change, message", [
    ({"wheel_speed_FL": {"signal": "ESP_Wheels.WHEEL_SPEED_FL", "unit": "km/h"}},
     r"\[inputs.wheel_speed_FL\] signal 'ESP_Wheels.WHEEL_SPEED_FL': the DBC has no message 'ESP_Wheels'"),
    ({"yaw_rate": {"signal": "ESP_Motion.YAW", "unit": "deg/s"}},
     r"message ESP_Motion has no signal 'YAW' \(it has: YAW_RATE, LAT_ACCEL, LONG_ACCEL\)"),
    ({"wheel_speed_RR": {"signal": "ESP_WheelSpeeds.WHEEL_SPEED_RR", "unit": "bar"}},
     r"unit 'bar' does not fit a wheel speed \(units: rad/s, rpm, deg/s, km/h, m/s\)"),
    ({"accel_x": {"signal": "ESP_Motion.LONG_ACCEL", "unit": "deg"}},
     r"\[inputs.accel_x\] unit 'deg' does not fit an acceleration"),
    ({"accel_z": None}, r"\[inputs.accel_z\] is missing: map it .* or declare it absent = true"),
    ({"yaw_rat": {"absent": True}}, r"unknown input 'yaw_rat'"),
    ({"roll_rate": {"signal": "IMU_Aux.ROLL_RATE", "unit": "deg/s", "scale": 0}}, r"scale must not be 0"),
    ({"protection": "crc"}, r"protection = 'crc': one of none, vehcan"),
])
def test_a_map_that_does_not_fit_its_dbc_is_one_named_error(change, message):
    with pytest.raises(ConfigError, match=message):
        _map(**change)


def test_check_config_rejects_a_bad_map_in_one_line(tmp_path):
    text = EXAMPLE.read_text().replace('signal = "ESP_Motion.YAW_RATE"', 'signal = "ESP_Motion.YAWRATE"')
    text = text.replace('dbc = "../dbc/examples/oem_example.dbc"', f'dbc = "{OEM_DBC}"')
    bad = tmp_path / "car.toml"
    bad.write_text(text)
    vehcan = shutil.which("vehcan", path=str(Path(sys.executable).parent)) or "vehcan"
    out = subprocess.run([vehcan, "check-config", str(bad)], capture_output=True, text=True)
    assert out.returncode == 1
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "no signal 'YAWRATE'" in lines[0] and "[inputs.yaw_rate]" in lines[0]


def test_a_car_message_with_an_estimate_frames_identifier_is_refused(tmp_path):
    from vehcan.preflight import preflight

    text = OEM_DBC.read_text().replace("BO_ 480 EDU_Torques", f"BO_ {Codec().by_name['EstFx'].frame_id} EDU_Torques")
    text = text.replace(" BO_ 480 ", f" BO_ {Codec().by_name['EstFx'].frame_id} ")
    (tmp_path / "car.dbc").write_text(text)
    cfg = EXAMPLE.read_text().replace('dbc = "../dbc/examples/oem_example.dbc"', 'dbc = "car.dbc"')
    (tmp_path / "car.toml").write_text(cfg)
    with pytest.raises(ConfigError, match="EDU_Torques has the identifier of vehcan's output EstFx"):
        preflight(tmp_path / "car.toml", for_run=False)


def _frame(name, **values):
    msg = DB.get_message_by_name(name)
    full = {s.name: 0 for s in msg.signals}
    full.update(values)
    return msg.frame_id, msg.encode(full)


def _feed_all(ingest, t, over=None):
    over = over or {}
    frames = [_frame("ESP_WheelSpeeds", WHEEL_SPEED_FL=36.0, WHEEL_SPEED_FR=36.0,
                     WHEEL_SPEED_RL=36.0, WHEEL_SPEED_RR=36.0),
              _frame("ESP_Motion", YAW_RATE=-5.73, LAT_ACCEL=0.2, LONG_ACCEL=-0.1),
              _frame("IMU_Aux", ROLL_RATE=1.0, PITCH_RATE=0.0, VERT_ACCEL=1.0),
              _frame("SAS_Steering", STEER_ANGLE=-90.0),
              _frame("EDU_Torques", TORQUE_FL=50.0, TORQUE_FR=50.0, TORQUE_RL=-20.0, TORQUE_RR=0.0)]
    for fid, data in frames:
        if fid in over:
            data = over[fid]
            if data is None:
                continue
        ingest.feed(fid, data, t)


def test_values_arrive_in_si_units_with_the_maps_signs():
    ingest = MappedIngest(CONFIG.signal_map())
    assert ingest.due(0.0) == []                          # nothing seen yet: no sample
    for k in range(3):
        _feed_all(ingest, k * 0.01)
    (s,) = ingest.due(0.025)
    assert s.t == 0.025
    assert s.omega == pytest.approx(np.full(4, 10.0 / R_DYN))          # 36 km/h
    assert s.torque == pytest.approx([50.0, 50.0, -20.0, 0.0])
    assert s.accel == pytest.approx([-0.1 * G0, 0.2 * G0, G0], abs=1e-6)
    assert s.gyro[2] == pytest.approx(math.radians(5.73))               # clockwise -> left +
    assert s.gyro[0] == pytest.approx(math.radians(1.0))
    assert s.steer_wheel_angle == pytest.approx(math.radians(90.0))
    assert all(s.omega_valid) and all(s.torque_valid) and s.accel_valid and s.gyro_valid
    assert all(ingest.inputs_ok(0.025).values())


def test_each_input_is_held_until_it_is_stale_and_then_flagged():
    ingest = MappedIngest(CONFIG.signal_map())
    wheels = DB.get_message_by_name("ESP_WheelSpeeds").frame_id
    for k in range(5):
        _feed_all(ingest, k * 0.01)
    # the wheel speeds stop (50 Hz: 60 ms stale limit), everything else goes on at 100 Hz
    for k in range(5, 15):
        _feed_all(ingest, k * 0.01, {wheels: None})
        (s,) = ingest.due(k * 0.01 + 0.005)
        age = k * 0.01 + 0.005 - 0.04
        assert all(s.omega_valid) == (age <= 0.06), k
        assert s.accel_valid and s.gyro_valid and all(s.torque_valid)
    assert not ingest.inputs_ok(0.145)["WheelSpeedsFront"] and ingest.inputs_ok(0.145)["ImuRates"]


def test_a_not_available_code_or_a_short_frame_is_not_a_reading():
    ingest = MappedIngest(CONFIG.signal_map())
    wheels = DB.get_message_by_name("ESP_WheelSpeeds")
    for k in range(3):
        _feed_all(ingest, k * 0.01)
    sna = bytes([0xFF, 0xFF]) + wheels.encode({"WHEEL_SPEED_FL": 1, "WHEEL_SPEED_FR": 36,
                                              "WHEEL_SPEED_RL": 36, "WHEEL_SPEED_RR": 36})[2:]
    _feed_all(ingest, 0.03, {wheels.frame_id: sna})
    (s,) = ingest.due(0.035)
    assert list(s.omega_valid) == [False, True, True, True] and math.isnan(s.omega[0])
    _feed_all(ingest, 0.04, {wheels.frame_id: sna[:6]})
    assert ingest.stats.rejected == 1
    assert not ingest.inputs_ok(0.045)["WheelSpeedsFront"]      # unhealthy until it recovers


def test_an_absent_input_the_strategy_models_keeps_its_group_and_any_other_loses_it():
    """A production ESC cluster has no a_z: the strategy takes g for it, so ImuAccel stays usable
    (a_z NaN, told absent); a car without a steering-angle signal loses the Steering group."""
    m = _map(accel_z={"absent": True}, steering_wheel_angle={"absent": True})
    assert m.absent == {"accel_z", "steering_wheel_angle"}
    ingest = MappedIngest(m)
    for k in range(3):
        _feed_all(ingest, k * 0.01)
    (s,) = ingest.due(0.025)
    assert s.accel_valid and math.isnan(s.accel[2]) and s.gyro_valid
    assert not s.steer_valid and math.isnan(s.steer_wheel_angle)
    ok = ingest.inputs_ok(0.025)
    assert ok["ImuAccel"] and not ok["Steering"]
    cfg = load_config(EXAMPLE)
    text = EXAMPLE.read_text()
    assert cfg.absent_inputs == frozenset()
    assert "accel_z" in load_config_text(text.replace(
        '[inputs.accel_z]\nsignal = "IMU_Aux.VERT_ACCEL"\nunit = "g"', '[inputs.accel_z]\nabsent = true'),
        EXAMPLE.parent).absent_inputs


def load_config_text(text, directory):
    import tempfile

    with tempfile.NamedTemporaryFile("w", suffix=".toml", dir=directory, delete=False) as f:
        f.write(text)
    try:
        return load_config(f.name)
    finally:
        Path(f.name).unlink()


def _oem_frames(result, k, _bus={}):
    """The plant's sensors at sample k as the example car bus carries them, by the sim-ECU's own
    encoder (`sim_ecu.car_bus`): wheel speeds in km/h every other sample (50 Hz), the rest every
    sample; yaw rate and steering clockwise."""
    from sim_ecu.car_bus import CarBus

    bus = _bus.setdefault("bus", CarBus(CONFIG.signal_map()))
    return [(fid, data) for fid, data, _ in bus.frames(result, k)]


def test_the_daemon_on_a_car_bus_estimates_as_on_its_own(run_manoeuvre):
    """The paper's lane change played onto the example car bus (50 Hz km/h wheel speeds, g, deg,
    clockwise signs), the daemon with the map on a virtual bus: every NRMS cell within 0.3 point
    of the same run through vehcan's own pipeline (measured: within 0.02; a held instead of
    extrapolated 50 Hz wheel speed made V_x 36 %)."""
    from sim_ecu.validate import Trace, run_strategy, score
    from vehcan.can.bus import open_bus, send_frame
    from vehcan.daemon.loop import Service
    from vehcan.estimators.strategy import Strategy

    result = run_manoeuvre("dlc-dry", 0)
    native = score(result, run_strategy(result))

    class Clock:
        now = 0.0

        def __call__(self):
            return self.now

    clock = Clock()
    bus, feeder = open_bus("virtual", "vehcan-oem-test"), open_bus("virtual", "vehcan-oem-test")
    service = Service(bus, strategy=Strategy(CONFIG), clock=clock, sleep=lambda s: None,
                      ingest=MappedIngest(CONFIG.signal_map()))
    n = result.n
    out = {k: np.full((n, 4), np.nan) for k in ("fx", "fy", "fz", "slip")}
    out.update({k: np.full(n, np.nan) for k in ("mass", "vx", "vx_baseline", "roll", "pitch")})
    try:
        for k in range(n):
            for fid, data in _oem_frames(result, k):
                send_frame(feeder, fid, data)
            clock.now = k * 0.01 + 0.005
            service.tick()
            e = service.latest
            for name in ("fx", "fy", "fz", "slip"):
                out[name][k] = np.where(getattr(e, f"{name}_valid"), getattr(e, name), np.nan)
            out["mass"][k] = e.mass if e.mass_valid else np.nan
            out["vx"][k] = e.vx if e.vx_valid else np.nan
            while feeder.recv(timeout=0.0) is not None:
                pass
    finally:
        bus.shutdown()
        feeder.shutdown()
    mapped = score(result, Trace(t=result.columns["t"], **out))
    for quantity in ("Fx", "Fy", "Fz"):
        for w in ("FL", "FR", "RL", "RR"):
            a, b = native["nrms_percent"][quantity][w], mapped["nrms_percent"][quantity][w]
            assert b <= a + 0.3, (quantity, w, a, b)
    assert mapped["nrms_percent"]["Vx"] <= native["nrms_percent"]["Vx"] + 0.3
    assert abs(mapped["mass_error_percent"]) <= abs(native["mass_error_percent"]) + 0.1


def test_vehcans_own_bus_is_one_such_map_and_reads_the_same(run_manoeuvre):
    """dbc/vehcan_inputs.toml is vehcan's bus as a signal map: the counter-assembling ingest takes
    its messages and signal order from it, and read through `MappedIngest` (CRC and counter
    checked as 'vehcan' protection) the same frames give the same readings."""
    from sim_ecu.ecu import sample_frames
    from vehcan.can.ingest import Ingest
    from vehcan.can.signal_map import load_map_file
    from vehcan.data import NATIVE_INPUTS

    codec = Codec()
    native_map = load_map_file(NATIVE_INPUTS, wheel_radius=R_DYN)
    assert {m.protection for m in native_map.messages} == {"vehcan"}
    assert {m.name for m in native_map.messages} == {"WheelSpeedsFront", "WheelSpeedsRear",
                                                     "MotorTorques", "ImuAccel", "ImuRates",
                                                     "Steering"}
    result = run_manoeuvre("dlc-dry", 0)
    counter, mapped = Ingest(codec), MappedIngest(native_map)
    for k in range(60):
        frames = list(sample_frames(result, k, codec, truth=False))
        if k == 40:                       # one corrupted IMU frame: both drop it
            frames = [(f, bytes([d[0] ^ 0xFF]) + d[1:] if f == codec.by_name["ImuAccel"].frame_id
                       else d) for f, d in frames]
        released = []
        for fid, data in frames:
            released += counter.feed(fid, data, k * 0.01)
            mapped.feed(fid, data, k * 0.01)
        (tick,) = mapped.due(k * 0.01)
        if k < 3 or k == 40 or not released:
            continue
        s = released[-1]
        same = lambda a, b: a == pytest.approx(b, nan_ok=True)  # noqa: E731
        assert same(tick.omega, s.omega) and same(tick.torque, s.torque), k
        assert same(tick.accel, s.accel) and same(tick.gyro, s.gyro), k
        assert same(tick.steer_wheel_angle, s.steer_wheel_angle), k
        assert (tick.accel_valid, tick.gyro_valid) == (s.accel_valid, s.gyro_valid), k
    assert mapped.stats.rejected == counter.stats.rejected == 1


def test_a_candump_log_of_the_car_bus_replays_through_the_map(run_manoeuvre, tmp_path):
    """`sim-ecu record --config` writes the car's bus, `vehcan replay --config` reads it back: the
    daemon's ticks replayed on the log's clock; the estimates match the truth as on vehcan's own
    bus (Fx within 0.3 point, V_x within 0.05)."""
    import csv

    from sim_ecu.validate import nrms_percent, run_strategy, score
    from vehcan.replay import run_replay

    from sim_ecu.car_bus import write_car_log

    result = run_manoeuvre("dlc-dry", 0)
    log = tmp_path / "car.log"
    write_car_log(result, CONFIG.signal_map(), log)          # what `sim-ecu record --config` writes
    out = tmp_path / "e.csv"
    r = run_replay(log, out, CONFIG, jobs=1)
    assert r.restarts == 0 and abs(r.samples - result.n) <= 2
    rows = list(csv.DictReader(out.open()))[1:]      # after the row of units
    native = score(result, run_strategy(result))
    n = min(len(rows), result.n)
    c = result.columns
    for w in ("FL", "RR"):
        fx = np.array([float(row[f"Fx_{w}"]) if row[f"Fx_{w}_valid"] == "1" else np.nan
                       for row in rows[:n]])
        assert nrms_percent(c[f"Fx_{w}"][:n], fx) <= native["nrms_percent"]["Fx"][w] + 0.3
    vx = np.array([float(row["Vx"]) if row["Vx_valid"] == "1" else np.nan for row in rows[:n]])
    assert nrms_percent(c["u"][:n], vx) <= native["nrms_percent"]["Vx"] + 0.05


def test_a_held_reading_is_not_a_sample_of_the_sensors_noise():
    """An IMU message slower than the tick (here the ESC cluster every other tick): its held or
    extrapolated values are flagged not fresh, and the learnt noise of those channels stays at
    the configured variance instead of reading the hold as a quiet sensor."""
    from vehcan.estimators.sensor_noise import SensorNoise

    ingest = MappedIngest(CONFIG.signal_map())
    motion = DB.get_message_by_name("ESP_Motion").frame_id
    rng = np.random.default_rng(0)
    fresh_y, noise = [], SensorNoise(accel_var=CONFIG.sensors.accel_var, gyro_var=CONFIG.sensors.gyro_var)
    for k in range(2000):
        frames = {}
        if k % 2:
            frames[motion] = None                          # ESP_Motion at 50 Hz
        else:
            frames[motion] = _frame("ESP_Motion", YAW_RATE=0.0, LAT_ACCEL=float(rng.normal(0, 0.02)),
                                    LONG_ACCEL=0.0)[1]
        _feed_all(ingest, k * 0.01, frames)
        (s,) = ingest.due(k * 0.01 + 0.005)
        fresh_y.append(bool(s.imu_fresh[1]))
        noise.step(s.accel, s.accel_valid, s.gyro, s.gyro_valid, 0.01, tuple(s.imu_fresh))
    assert fresh_y[:6] == [True, False, True, False, True, False]
    (_, ay, _), _ = noise.variances()
    assert ay == pytest.approx(CONFIG.sensors.accel_var)   # never learnt from the hold
