"""A brand's own checksum and counter through opendbc (issue 14 item 4): a Volkswagen MQB bus."""
import math

import pytest

pytest.importorskip("opendbc", reason="opendbc (vehcan's [cars] extra) is not installed here")

from opendbc.can.packer import CANPacker  # noqa: E402

from vehcan.can.mapped_ingest import MappedIngest  # noqa: E402
from vehcan.can.signal_map import load_signal_map  # noqa: E402
from vehcan.config import ConfigError  # noqa: E402

R_DYN = 0.3043
G0 = 9.80665


def _mqb_map(**changes):
    table = {
        "dbc": "opendbc:vw_mqb", "protection": "opendbc",
        "messages": {"ESP_19": {"protection": "none", "cycle_s": 0.01},
                     "ESP_02": {"cycle_s": 0.01}, "LWI_01": {"cycle_s": 0.01}},
        **{f"wheel_speed_{w}": {"signal": f"ESP_19.ESP_{c}_Radgeschw_02", "unit": "km/h"}
           for w, c in (("FL", "VL"), ("FR", "VR"), ("RL", "HL"), ("RR", "HR"))},
        **{f"drive_torque_{w}": {"absent": True} for w in ("FL", "FR", "RL", "RR")},
        "steering_wheel_angle": {"signal": "LWI_01.LWI_Lenkradwinkel", "unit": "deg",
                                 "sign_signal": "LWI_VZ_Lenkradwinkel"},
        "accel_x": {"signal": "ESP_02.ESP_Laengsbeschl", "unit": "m/s^2"},
        "accel_y": {"signal": "ESP_02.ESP_Querbeschleunigung", "unit": "g"},
        "accel_z": {"absent": True}, "roll_rate": {"absent": True}, "pitch_rate": {"absent": True},
        "yaw_rate": {"signal": "ESP_02.ESP_Gierrate", "unit": "deg/s", "sign_signal": "ESP_VZ_Gierrate"},
    }
    table.update(changes)
    from pathlib import Path

    return load_signal_map(table, base_dir=Path("."), wheel_radius=R_DYN)


def test_a_catalogue_dbc_and_the_brands_protection_are_mapped():
    m = _mqb_map()
    by_name = {x.name: x for x in m.messages}
    assert by_name["ESP_02"].protection == "opendbc" and by_name["ESP_02"].brand is not None
    assert by_name["ESP_02"].brand.modulus == 16
    assert by_name["ESP_19"].protection == "none"


def test_a_message_the_brand_leaves_unprotected_must_say_so():
    with pytest.raises(ConfigError, match=r"ESP_19 has no checksum or counter in opendbc's vw_mqb: "
                                          r"declare its protection = \"none\""):
        _mqb_map(messages={"ESP_19": {"cycle_s": 0.01}, "ESP_02": {"cycle_s": 0.01},
                           "LWI_01": {"cycle_s": 0.01}})
    with pytest.raises(ConfigError, match=r"\[inputs.messages.(ESP_02|LWI_01)\]: the DBC gives no cycle time .* give it as cycle_s"):
        _mqb_map(messages={"ESP_19": {"protection": "none", "cycle_s": 0.01}})
    with pytest.raises(ConfigError, match=r"opendbc has no DBC 'vw_mqx'"):
        _mqb_map(dbc="opendbc:vw_mqx")


def _frames(packer, yaw_deg, negative, steer_deg):
    esp02 = packer.make_can_msg("ESP_02", 0, {"ESP_Gierrate": yaw_deg, "ESP_VZ_Gierrate": int(negative),
                                              "ESP_Querbeschleunigung": 0.2, "ESP_Laengsbeschl": -1.0})
    lwi = packer.make_can_msg("LWI_01", 0, {"LWI_Lenkradwinkel": steer_deg, "LWI_VZ_Lenkradwinkel": 1})
    esp19 = packer.make_can_msg("ESP_19", 0, {f"ESP_{c}_Radgeschw_02": 36.0 for c in ("VL", "VR", "HL", "HR")})
    return [(addr, bytes(dat)) for addr, dat, _ in (esp02, lwi, esp19)]


def test_frames_the_brand_protected_are_read_with_their_sign_bits():
    ingest = MappedIngest(_mqb_map())
    packer = CANPacker("vw_mqb")
    for k in range(5):
        for addr, data in _frames(packer, 5.73, True, 90.0):
            ingest.feed(addr, data, k * 0.01)
    (s,) = ingest.due(0.045)
    assert s.gyro[2] == pytest.approx(-math.radians(5.73), abs=1e-4)
    assert s.steer_wheel_angle == pytest.approx(-math.radians(90.0), abs=1e-3)
    assert s.accel[0] == pytest.approx(-1.0) and s.accel[1] == pytest.approx(0.2 * G0)
    assert s.omega == pytest.approx([10.0 / R_DYN] * 4, rel=1e-3)
    assert s.accel_valid and s.gyro_valid and s.steer_valid and all(s.omega_valid)
    assert ingest.stats.rejected == 0 and ingest.stats.repeated == 0


@pytest.mark.parametrize("fault", ["checksum", "frozen counter"])
def test_a_wrong_checksum_or_a_frozen_counter_is_rejected_and_flagged_at_once(fault):
    """Rejected and flagged by the next tick (10 ms): well within the 110 ms the issue allows."""
    ingest = MappedIngest(_mqb_map())
    packer = CANPacker("vw_mqb")
    last = None
    for k in range(5):
        frames = _frames(packer, 1.0, False, 10.0)
        for addr, data in frames:
            ingest.feed(addr, data, k * 0.01)
        last = frames
    assert ingest.inputs_ok(0.045)["ImuRates"]
    addr, data = last[0]                                  # ESP_02
    if fault == "checksum":
        bad = bytes([data[0] ^ 0x5A]) + data[1:]
    else:
        bad = data                                        # the same frame again: counter frozen
    ingest.feed(addr, bad, 0.05)
    assert ingest.stats.rejected + ingest.stats.repeated == 1
    assert not ingest.inputs_ok(0.05)["ImuRates"] and not ingest.inputs_ok(0.05)["ImuAccel"]
    (s,) = ingest.due(0.05)
    assert not s.gyro_valid and not s.accel_valid and s.steer_valid
