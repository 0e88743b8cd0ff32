"""A mapped signal's plausibility range (`vehcan.can.signal_ranges`): a DBC range that is a
placeholder (a signed yaw rate given [0|65535], as opendbc's Toyota DBC gives it) rejects every
negative reading; the map's ``range`` replaces it or drops it; check-config warns of it; every
rejected reading is counted per signal and listed in the replay's summary."""
import math
import shutil
import subprocess
import sys
from pathlib import Path

import cantools
import pytest

from vehcan.can.mapped_ingest import MappedIngest
from vehcan.can.signal_ranges import decodable, placeholder
from vehcan.config import ConfigError, load_config

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "config" / "example_oem_bus.toml"
VEHCAN = shutil.which("vehcan", path=str(Path(sys.executable).parent)) or "vehcan"

#: the example car's bus (config/example_oem_bus.toml), its yaw rate with a placeholder range:
#: a signed 16-bit field of 0.01 deg/s (it decodes to -327.68..327.67) given [0|65535]
_DBC = """VERSION ""
NS_ :
BS_:
BU_: ESC IMU SAS EDU VEHCAN
BO_ 416 ESP_WheelSpeeds: 8 ESC
 SG_ WHEEL_SPEED_FL : 0|16@1+ (0.01,0) [0|655.34] "km/h" VEHCAN
 SG_ WHEEL_SPEED_FR : 16|16@1+ (0.01,0) [0|655.34] "km/h" VEHCAN
 SG_ WHEEL_SPEED_RL : 32|16@1+ (0.01,0) [0|655.34] "km/h" VEHCAN
 SG_ WHEEL_SPEED_RR : 48|16@1+ (0.01,0) [0|655.34] "km/h" VEHCAN
BO_ 432 ESP_Motion: 8 ESC
 SG_ YAW_RATE : 0|16@1- (0.01,0) [0|65535] "deg/s" VEHCAN
 SG_ LAT_ACCEL : 16|16@1- (0.001,0) [-2|2] "g" VEHCAN
 SG_ LONG_ACCEL : 32|16@1- (0.001,0) [-2|2] "g" VEHCAN
BO_ 448 IMU_Aux: 8 IMU
 SG_ ROLL_RATE : 0|16@1- (0.01,0) [-300|300] "deg/s" VEHCAN
 SG_ PITCH_RATE : 16|16@1- (0.01,0) [-300|300] "deg/s" VEHCAN
 SG_ VERT_ACCEL : 32|16@1- (0.001,0) [-3|3] "g" VEHCAN
BO_ 464 SAS_Steering: 8 SAS
 SG_ STEER_ANGLE : 0|16@1- (0.1,0) [-3000|3000] "deg" VEHCAN
BO_ 480 EDU_Torques: 8 EDU
 SG_ TORQUE_FL : 0|16@1- (0.1,0) [-3000|3000] "Nm" VEHCAN
 SG_ TORQUE_FR : 16|16@1- (0.1,0) [-3000|3000] "Nm" VEHCAN
 SG_ TORQUE_RL : 32|16@1- (0.1,0) [-3000|3000] "Nm" VEHCAN
 SG_ TORQUE_RR : 48|16@1- (0.1,0) [-3000|3000] "Nm" VEHCAN
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 10000;
BA_DEF_DEF_ "GenMsgCycleTime" 10;
BA_ "GenMsgCycleTime" BO_ 416 20;
BA_ "GenMsgCycleTime" BO_ 432 10;
BA_ "GenMsgCycleTime" BO_ 448 10;
BA_ "GenMsgCycleTime" BO_ 464 10;
BA_ "GenMsgCycleTime" BO_ 480 10;
"""
_YAW = '[inputs.yaw_rate]\nsignal = "ESP_Motion.YAW_RATE"\nunit = "deg/s"\nscale = -1.0'


def _config_file(tmp_path: Path, yaw_range: str | None = None) -> Path:
    """The example car on the hand-written DBC; ``yaw_range``: the yaw input's ``range`` as
    TOML (None: the DBC's)."""
    (tmp_path / "car.dbc").write_text(_DBC)
    text = EXAMPLE.read_text().replace('dbc = "../dbc/examples/oem_example.dbc"', 'dbc = "car.dbc"')
    assert _YAW in text
    if yaw_range is not None:
        text = text.replace(_YAW, f"{_YAW}\nrange = {yaw_range}")
    path = tmp_path / "car.toml"
    path.write_text(text)
    return path


def _frames(db, t: float, yaw_deg_s: float) -> list[tuple[int, bytes]]:
    """One frame of each message at ``t``; 36 km/h, the yaw rate as given (not checked against
    the DBC's range: that is what the ingest does)."""
    def frame(name, **values):
        msg = db.get_message_by_name(name)
        full = {s.name: 0 for s in msg.signals}
        full.update(values)
        return msg.frame_id, msg.encode(full, strict=False)
    return [frame("ESP_WheelSpeeds", WHEEL_SPEED_FL=36.0, WHEEL_SPEED_FR=36.0,
                  WHEEL_SPEED_RL=36.0, WHEEL_SPEED_RR=36.0),
            frame("ESP_Motion", YAW_RATE=yaw_deg_s, LAT_ACCEL=0.0, LONG_ACCEL=0.0),
            frame("IMU_Aux", ROLL_RATE=0.0, PITCH_RATE=0.0, VERT_ACCEL=1.0),
            frame("SAS_Steering", STEER_ANGLE=0.0),
            frame("EDU_Torques", TORQUE_FL=20.0, TORQUE_FR=20.0, TORQUE_RL=20.0, TORQUE_RR=20.0)]


def _yaw_after(ingest: MappedIngest, db, yaw_deg_s: float):
    """The sample after one frame of each message with this yaw rate."""
    for fid, data in _frames(db, 0.0, yaw_deg_s):
        ingest.feed(fid, data, 0.0)
    (sample,) = ingest.due(0.005)
    return sample


def test_a_placeholder_dbc_range_drops_every_negative_reading_and_counts_it(tmp_path):
    config = load_config(_config_file(tmp_path))
    ingest = MappedIngest(config.signal_map())
    db = ingest.db
    positive = _yaw_after(ingest, db, 5.0)
    assert positive.gyro_valid and positive.gyro[2] == pytest.approx(-math.radians(5.0))
    negative = _yaw_after(MappedIngest(config.signal_map()), db, -5.0)
    assert not negative.gyro_valid and math.isnan(negative.gyro[2])
    for fid, data in _frames(db, 0.01, -5.0):
        ingest.feed(fid, data, 0.01)
    rejections = ingest.range_rejections()
    assert rejections["ESP_Motion.YAW_RATE"] == (1, 2)           # one of its two readings
    assert rejections["ESP_Motion.LAT_ACCEL"] == (0, 2)


@pytest.mark.parametrize("yaw_range", ['"none"', "[-100, 100]", "[-100.0, 100.5]"])
def test_the_maps_own_range_replaces_the_dbcs(tmp_path, yaw_range):
    config = load_config(_config_file(tmp_path, yaw_range))
    ingest = MappedIngest(config.signal_map())
    sample = _yaw_after(ingest, ingest.db, -5.0)
    assert sample.gyro_valid and sample.gyro[2] == pytest.approx(math.radians(5.0))
    assert ingest.range_rejections()["ESP_Motion.YAW_RATE"] == (0, 1)


def test_the_maps_own_range_rejects_what_is_outside_it(tmp_path):
    config = load_config(_config_file(tmp_path, "[-100, 100]"))
    ingest = MappedIngest(config.signal_map())
    sample = _yaw_after(ingest, ingest.db, -150.0)        # within the DBC's field, not the map's
    assert not sample.gyro_valid
    assert ingest.range_rejections()["ESP_Motion.YAW_RATE"] == (1, 1)


@pytest.mark.parametrize("yaw_range", ["[100]", "[100, -100]", "[5, 5]", "[-inf, 100]",
                                       "[0, nan]", '"all"', '["-1", "1"]', "[true, false]",
                                       "[1, 2, 3]", "100"])
def test_a_bad_range_is_one_error_naming_the_key(tmp_path, yaw_range):
    with pytest.raises(ConfigError) as caught:
        load_config(_config_file(tmp_path, yaw_range)).signal_map()
    message = str(caught.value)
    assert "\n" not in message
    assert "[inputs.yaw_rate] range = " in message and '"none"' in message


def test_placeholder_is_a_range_shifted_against_the_field():
    db = cantools.database.load_string(_DBC, "dbc")
    motion = db.get_message_by_name("ESP_Motion")
    yaw = motion.get_signal_by_name("YAW_RATE")
    assert decodable(yaw) == pytest.approx((-327.68, 327.67))
    assert placeholder(yaw)
    # narrower than the field on both sides: a plausibility limit on purpose, not a placeholder
    assert not placeholder(motion.get_signal_by_name("LAT_ACCEL"))
    # an unsigned field whose range is its codes less the 'not available' one
    speeds = db.get_message_by_name("ESP_WheelSpeeds")
    assert not placeholder(speeds.get_signal_by_name("WHEEL_SPEED_FL"))


def test_check_config_warns_of_a_placeholder_range_and_names_the_fix(tmp_path):
    out = subprocess.run([VEHCAN, "check-config", str(_config_file(tmp_path))],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    warnings = [line for line in out.stderr.splitlines() if "placeholder" in line]
    assert len(warnings) == 1, out.stderr
    (line,) = warnings
    assert line.startswith("vehcan: warning: ")
    assert ("[inputs.yaw_rate]: the DBC's range [0|65535] of ESP_Motion.YAW_RATE looks like a "
            "placeholder: the field decodes to [-327.68, 327.67] deg/s, so every reading below 0 "
            "would be rejected; give the input its own range = [-327.68, 327.67] (or narrower) "
            "or range = \"none\"") in line


def test_check_config_is_quiet_once_the_map_sets_the_range(tmp_path):
    out = subprocess.run([VEHCAN, "check-config", str(_config_file(tmp_path, "[-150, 150]"))],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "placeholder" not in out.stderr


def _log(tmp_path: Path, seconds: float = 4.0) -> tuple[Path, int, int]:
    """A candump -L log of the car's bus: yaw rate 5 deg/s, its sign flipping each second
    (wheel speeds at 50 Hz, the rest at 100 Hz). Returns the log, the yaw readings in it and
    the negative ones."""
    db = cantools.database.load_string(_DBC, "dbc")
    lines, total, negative = [], 0, 0
    for k in range(round(seconds / 0.01)):
        t = 1000.0 + k * 0.01
        yaw = 5.0 if int(k * 0.01) % 2 == 0 else -5.0
        for fid, data in _frames(db, t, yaw):
            if fid == 416 and k % 2:
                continue
            lines.append(f"({t:.6f}) can0 {fid:03X}#{data.hex().upper()}")
            if fid == 432:
                total += 1
                negative += yaw < 0
    path = tmp_path / "car.log"
    path.write_text("\n".join(lines) + "\n")
    return path, total, negative


def test_replay_lists_the_rejections_per_signal(tmp_path):
    from vehcan.replay import run_replay

    log, total, negative = _log(tmp_path)
    config = load_config(_config_file(tmp_path))
    r = run_replay(log, tmp_path / "e.csv", config, jobs=1)
    assert r.range_rejected["ESP_Motion.YAW_RATE"] == (negative, total)
    assert negative == 200 and total == 400
    assert r.summary().splitlines()[1] == \
        f"out of range (rejected): ESP_Motion.YAW_RATE {negative} of {total}"
    out = subprocess.run([VEHCAN, "replay", str(log), "--config", str(tmp_path / "car.toml"),
                          "--out", str(tmp_path / "cli.csv"), "--jobs", "1"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert f"out of range (rejected): ESP_Motion.YAW_RATE {negative} of {total}" in out.stdout


def test_replay_with_the_maps_range_rejects_nothing_and_says_nothing(tmp_path):
    from vehcan.replay import run_replay

    log, total, _ = _log(tmp_path)
    config = load_config(_config_file(tmp_path, '"none"'))
    r = run_replay(log, tmp_path / "e.csv", config, jobs=1)
    assert r.range_rejected["ESP_Motion.YAW_RATE"] == (0, total)
    assert len(r.summary().splitlines()) == 1 and "out of range" not in r.summary()
