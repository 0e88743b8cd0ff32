"""A signal map that contradicts its DBC is refused in one line naming the key
(`vehcan.can.signal_map_checks`): a unit other than the DBC's, a negated wheel speed, a sign bit
that is the signal itself, one signal read as two inputs, an absurd scale or offset, a cycle or
staleness limit no car message has; and every shipped profile and configuration still loads."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from vehcan.can.signal_map import UNITS, load_map_file, load_signal_map
from vehcan.can.signal_map_checks import canonical_unit
from vehcan.cars import shipped
from vehcan.config import ConfigError, load_config
from vehcan.data import NATIVE_INPUTS

ROOT = Path(__file__).resolve().parents[2]
R_DYN = 0.3

_DBC = """VERSION ""
NS_ :
BS_:
BU_: ESC
BO_ 256 WHEELS: 8 ESC
 SG_ WS_FL : 0|16@1+ (0.01,0) [0|300] "km/h" ESC
 SG_ WS_FR : 16|16@1+ (0.01,0) [0|300] "kph" ESC
 SG_ WS_RL : 32|16@1+ (0.01,0) [0|300] "Unit_KiloMeterPerHour" ESC
 SG_ WS_RR : 48|16@1+ (0.01,0) [0|300] "km / h" ESC
BO_ 257 MOTION: 8 ESC
 SG_ YAW : 0|16@1+ (0.01,0) [0|180] "{yaw_unit}" ESC
 SG_ YAW_SIGN : 16|1@1+ (1,0) [0|1] "" ESC
 SG_ LAT : 24|16@1- (0.001,0) [-2|2] "g" ESC
 SG_ LONG : 40|16@1- (0.01,0) [-20|20] "m/s{sq}" ESC
BO_ 258 STEER: 8 ESC
 SG_ ANGLE : 0|16@1- (0.1,0) [-800|800] "Deg" ESC
BO_ 259 TORQUE: 8 ESC
 SG_ TQ_FL : 0|16@1- (1,0) [-2000|2000] "Nm" ESC
 SG_ TQ_FR : 16|16@1- (1,0) [-2000|2000] "N m" ESC
 SG_ TQ_RL : 32|16@1- (1,0) [-2000|2000] "Unit_NewtoMeter" ESC
 SG_ TQ_RR : 48|16@1- (1,0) [-2000|2000] "V" ESC
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 10000;
BA_DEF_DEF_ "GenMsgCycleTime" 10;
BA_ "GenMsgCycleTime" BO_ 256 20;
BA_ "GenMsgCycleTime" BO_ 257 10;
BA_ "GenMsgCycleTime" BO_ 258 10;
BA_ "GenMsgCycleTime" BO_ 259 10;
"""


def _table(dbc: Path, **changes) -> dict:
    """A map of the hand-written DBC: every input as that DBC gives it (the TQ_RR's unit "V"
    is one vehcan does not know, so it is not checked), entries replaced by ``changes``."""
    table = {
        "dbc": str(dbc), "protection": "none",
        **{f"wheel_speed_{w}": {"signal": f"WHEELS.WS_{w}", "unit": "km/h"}
           for w in ("FL", "FR", "RL", "RR")},
        **{f"drive_torque_{w}": {"signal": f"TORQUE.TQ_{w}", "unit": "N.m"}
           for w in ("FL", "FR", "RL", "RR")},
        "steering_wheel_angle": {"signal": "STEER.ANGLE", "unit": "deg"},
        "accel_x": {"signal": "MOTION.LONG", "unit": "m/s^2"},
        "accel_y": {"signal": "MOTION.LAT", "unit": "g"},
        "yaw_rate": {"signal": "MOTION.YAW", "unit": "deg/s", "sign_signal": "YAW_SIGN"},
        "accel_z": {"absent": True}, "roll_rate": {"absent": True}, "pitch_rate": {"absent": True},
    }
    for key, value in changes.items():
        table[key] = value
    return table


def _dbc(tmp_path: Path, yaw_unit: str = "\u00b0/s", sq: str = "\u00b2") -> Path:
    path = tmp_path / "car.dbc"
    path.write_text(_DBC.format(yaw_unit=yaw_unit, sq=sq), encoding="cp1252")
    return path


def _map(tmp_path: Path, dbc: Path | None = None, **changes):
    dbc = dbc or _dbc(tmp_path)
    return load_signal_map(_table(dbc, **changes), base_dir=tmp_path, wheel_radius=R_DYN)


def test_the_hand_written_map_loads_with_the_dbcs_spellings_of_its_units(tmp_path):
    m = _map(tmp_path)
    assert len(m.inputs) == 12
    # the spellings the shipped DBCs use, and the map's own, name the same unit
    for spelling, unit in [("m/s²", "m/s^2"), ("m/s2", "m/s^2"),
                           ("Unit_MeterPerSeconSquar", "m/s^2"),
                           ("°/s", "deg/s"), ("Unit_DegreOfArcPerSecon", "deg/s"), ("Deg", "deg"),
                           ("kph", "km/h"), ("N m", "N.m"), ("Nm", "N.m"), ("Bar", "bar"),
                           ("Unit_ForceOfGravi", "g"), ("Unit_PerCent", "%"), ("1/min", "rpm")]:
        assert canonical_unit(spelling) == unit, spelling
    # every unit a map may write has its spellings, and names itself
    for units in UNITS.values():
        assert all(canonical_unit(u) in units for u in units)
    assert canonical_unit("V") is None and canonical_unit("") is None
    assert canonical_unit(None) is None


def test_a_unit_other_than_the_dbcs_is_refused_unless_a_reason_is_given(tmp_path):
    with pytest.raises(ConfigError, match=r"^\[inputs.accel_y\] unit = \"m/s\^2\" contradicts the "
                       r"DBC, which gives MOTION.LAT in 'g': write unit = \"g\""):
        _map(tmp_path, accel_y={"signal": "MOTION.LAT", "unit": "m/s^2"})
    # a unit of another quantity altogether: a yaw rate mapped onto a signal in degrees
    with pytest.raises(ConfigError, match=r"^\[inputs.yaw_rate\] unit = \"deg/s\" contradicts the "
                       r"DBC, which gives STEER.ANGLE in 'Deg', not an angular rate"):
        _map(tmp_path, yaw_rate={"signal": "STEER.ANGLE", "unit": "deg/s"})
    m = _map(tmp_path, accel_y={"signal": "MOTION.LAT", "unit": "m/s^2",
                                "unit_override_reason": "the supplier's DBC says g; it is m/s^2"})
    assert {i.name: i for i in m.inputs}["accel_y"].factor == 1.0
    with pytest.raises(ConfigError, match=r"\[inputs.accel_y\] unit_override_reason must be"):
        _map(tmp_path, accel_y={"signal": "MOTION.LAT", "unit": "m/s^2",
                                "unit_override_reason": ""})
    # a DBC unit vehcan does not know ("V") or an empty one is not checked
    assert _map(tmp_path, _dbc(tmp_path, yaw_unit=""))


def test_a_negated_wheel_speed_is_refused(tmp_path):
    with pytest.raises(ConfigError, match=r"^\[inputs.wheel_speed_RL\] scale = -1.0: a wheel speed "
                       r"must not be negated"):
        _map(tmp_path, wheel_speed_RL={"signal": "WHEELS.WS_RL", "unit": "km/h", "scale": -1.0})


def test_a_sign_signal_must_be_another_signal_of_the_message(tmp_path):
    with pytest.raises(ConfigError, match=r"^\[inputs.yaw_rate\] sign_signal 'YAW' is the input's "
                       r"own signal"):
        _map(tmp_path, yaw_rate={"signal": "MOTION.YAW", "unit": "deg/s", "sign_signal": "YAW"})


def test_one_signal_read_as_two_inputs_is_refused_naming_both(tmp_path):
    with pytest.raises(ConfigError, match=r"^\[inputs.wheel_speed_FR\] signal 'WHEELS.WS_FL' is "
                       r"\[inputs.wheel_speed_FL\]'s too"):
        _map(tmp_path, wheel_speed_FR={"signal": "WHEELS.WS_FL", "unit": "km/h"})
    with pytest.raises(ConfigError, match=r"\[inputs.drive_torque_FR\] signal 'TORQUE.TQ_FL' is "
                       r"\[inputs.drive_torque_FL\]'s too"):
        _map(tmp_path, drive_torque_FR={"signal": "TORQUE.TQ_FL", "unit": "N.m", "scale": 0.5},
             drive_torque_FL={"signal": "TORQUE.TQ_FL", "unit": "N.m", "scale": 0.5})


@pytest.mark.parametrize("entry, message", [
    ({"scale": 1e306, "unit": "kN.m"}, r"^\[inputs.drive_torque_RR\] scale = 1e\+306: \|scale\| "
                                       r"must be in 0.001..1000"),
    ({"scale": 1e-9}, r"scale = 1e-09: \|scale\| must be in 0.001..1000"),
    ({"offset": 1e300}, r"^\[inputs.drive_torque_RR\] offset = 1e\+300 N m is beyond"),
    ({"scale": 0}, r"scale must not be 0"),                                  # refused before too
    ({"offset": float("nan")}, r"offset must be a finite number, not nan"),  # refused before too
    ({"offset": float("inf")}, r"offset must be a finite number, not inf"),  # refused before too
])
def test_a_non_finite_or_absurd_factor_or_offset_is_refused(tmp_path, entry, message):
    with pytest.raises(ConfigError, match=message):
        _map(tmp_path, drive_torque_RR={"signal": "TORQUE.TQ_RR", "unit": "N.m", **entry})


@pytest.mark.parametrize("changes, message", [
    ({"accel_x": {"signal": "MOTION.LONG", "unit": "m/s^2", "stale_s": 1e-9}},
     r"^\[inputs.accel_x\] stale_s = 1e-09 is shorter than message MOTION's 0.01 s cycle"),
    ({"messages": {"MOTION": {"cycle_s": 0.001}}},
     r"^\[inputs.messages.MOTION\] cycle_s = 0.001 must be in 0.002..1 s"),
])
def test_a_staleness_or_cycle_no_car_message_has_is_refused(tmp_path, changes, message):
    with pytest.raises(ConfigError, match=message):
        _map(tmp_path, **changes)


def test_a_dbc_cycle_time_faster_than_a_car_message_is_refused(tmp_path):
    dbc = tmp_path / "fast.dbc"
    dbc.write_text(_dbc(tmp_path).read_text(encoding="cp1252").replace(
        'BA_ "GenMsgCycleTime" BO_ 258 10;', 'BA_ "GenMsgCycleTime" BO_ 258 1;'), encoding="cp1252")
    with pytest.raises(ConfigError, match=r"^\[inputs.messages.STEER\]: the DBC's cycle time of "
                       r"STEER is 1 ms, outside 2..1000 ms: give the real one as cycle_s"):
        _map(tmp_path, dbc)


@pytest.mark.parametrize("path", [*shipped().values(), *sorted((ROOT / "config").glob("*.toml"))],
                         ids=lambda p: p.name)
def test_every_shipped_profile_and_configuration_still_loads(path):
    config = load_config(path)
    m = config.signal_map()
    assert m is None or len(m.inputs) + len(m.absent) >= 10


def test_vehcans_own_map_still_loads():
    assert len(load_map_file(NATIVE_INPUTS, wheel_radius=R_DYN).inputs) == 15


def test_check_config_refuses_a_unit_against_the_dbc_in_one_line(tmp_path):
    example = ROOT / "config" / "example_oem_bus.toml"
    text = example.read_text().replace('dbc = "../dbc/examples/oem_example.dbc"',
                                       f'dbc = "{ROOT / "dbc" / "examples" / "oem_example.dbc"}"')
    old = 'signal = "ESP_Motion.LAT_ACCEL"\nunit = "g"'
    assert old in text
    bad = tmp_path / "car.toml"
    bad.write_text(text.replace(old, 'signal = "ESP_Motion.LAT_ACCEL"\nunit = "m/s^2"'))
    vehcan = shutil.which("vehcan", path=str(Path(sys.executable).parent)) or "vehcan"
    out = subprocess.run([vehcan, "check-config", str(bad)], capture_output=True, text=True)
    assert out.returncode == 1, out.stdout + out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert "[inputs.accel_y] unit = \"m/s^2\" contradicts the DBC" in lines[0] and "'g'" in lines[0]
