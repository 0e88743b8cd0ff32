"""Issue 14 item 1: any python-can interface, with --bitrate, --fd and --bus-option, on the
command line and in [service]; a missing driver is one line naming it (no hardware here: the
other interfaces are tested by their argument plumbing, the virtual backend end to end)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import can
import pytest

from vehcan.can import bus as bus_module
from vehcan.can.bus import BusError, open_bus
from vehcan.can.interfaces import (DRIVERS, NATIVE, BusSettings, InterfaceError, all_interfaces,
                                   listing, parse_bus_option, python_can_interfaces)
from vehcan.cli import build_parser as vehcan_parser
from vehcan.config import ConfigError, DEFAULT_CONFIG, load_config
from vehcan.preflight import preflight
from sim_ecu.cli import build_parser as sim_ecu_parser

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", sorted(can.VALID_INTERFACES))
def test_every_interface_python_can_lists_is_accepted_by_both_parsers(name):
    args = vehcan_parser().parse_args(["run", "--interface", name])
    assert args.interface == name
    args = sim_ecu_parser().parse_args(["run", "-m", "dlc-dry", "--interface", name])
    assert args.interface == name


def test_an_unknown_interface_is_a_usage_error_listing_the_valid_ones(capsys):
    with pytest.raises(SystemExit) as stop:
        vehcan_parser().parse_args(["run", "--interface", "pcan-usb"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pcan" in err and "kvaser" in err


def test_a_missing_driver_is_one_line_naming_it_and_exit_1():
    """The issue's acceptance command, on a machine without PEAK's library."""
    res = subprocess.run([sys.executable, "-m", "vehcan", "run", "--interface", "pcan",
                          "--channel", "PCAN_USBBUS1", "--bitrate", "500000", "--state-dir", "none",
                          "--max-seconds", "0.5"],
                         capture_output=True, text=True, timeout=60, cwd=ROOT)
    if res.returncode == 0:
        pytest.skip("a PCAN driver and device are present on this machine")
    assert res.returncode == 1, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert "PCAN-Basic" in lines[0] and "500000 bit/s" in lines[0] and "Traceback" not in res.stderr


def test_bus_options_are_typed_and_vehcan_s_own_keywords_refused():
    assert parse_bus_option("data_bitrate=2000000") == ("data_bitrate", 2000000)
    assert parse_bus_option("serial=0x10") == ("serial", 16)
    assert parse_bus_option("sjw_abr=1.5") == ("sjw_abr", 1.5)
    assert parse_bus_option("single_handle=true") == ("single_handle", True)
    assert parse_bus_option("host=10.0.0.2") == ("host", "10.0.0.2")
    for bad in ("bitrate=500000", "fd=true", "channel=can1", "novalue", "=3", "a b=1"):
        with pytest.raises(InterfaceError):
            parse_bus_option(bad)


def test_bitrates_are_checked_and_socketcan_s_comes_from_the_kernel():
    assert BusSettings("pcan", "PCAN_USBBUS1", 500000).keywords() == {"bitrate": 500000}
    for bad in (12, 10_000_000, 500000.0, True):
        with pytest.raises(InterfaceError):
            BusSettings("pcan", "PCAN_USBBUS1", bad)
    with pytest.raises(InterfaceError, match="ip link"):
        BusSettings("socketcan", "can0", 500000)
    with pytest.raises(InterfaceError, match="unknown interface"):
        BusSettings("peak", "0")


def test_the_settings_reach_python_can_unchanged(monkeypatch):
    seen = {}

    def fake_bus(**kwargs):
        seen.update(kwargs)
        return object()

    monkeypatch.setattr(can, "Bus", fake_bus)
    open_bus("kvaser", "0", bitrate=500000, fd=True, options=(("data_bitrate", 2000000),))
    assert seen == {"interface": "kvaser", "channel": "0", "bitrate": 500000, "fd": True,
                    "data_bitrate": 2000000}


def test_any_failure_of_a_third_party_backend_is_one_bus_error(monkeypatch):
    def broken(**kwargs):
        raise NameError("name 'canGetNumberOfChannels' is not defined")   # python-can's kvaser

    monkeypatch.setattr(can, "Bus", broken)
    with pytest.raises(BusError, match="Kvaser CANlib") as err:
        open_bus("kvaser", "0")
    assert "\n" not in str(err.value)


def test_the_virtual_backend_takes_bus_options_and_carries_frames():
    a = open_bus("virtual", "vehcan-iface-test", options=(("preserve_timestamps", True),))
    b = open_bus("virtual", "vehcan-iface-test")
    try:
        a.send(can.Message(arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False,
                           timestamp=42.0))
        msg = b.recv(timeout=1.0)
        assert msg is not None and msg.arbitration_id == 0x123 and msg.timestamp == 42.0
    finally:
        a.shutdown()
        b.shutdown()


def test_vehcan_s_loopback_multicast_takes_no_bus_settings():
    with pytest.raises(BusError, match="takes no"):
        open_bus("udp_multicast", options=(("ttl", 1),))


def _config(tmp_path, service: str) -> Path:
    """The shipped configuration with its [service] section replaced by ``service``."""
    lines = DEFAULT_CONFIG.read_text().splitlines()
    start = lines.index("[service]")
    end = next(i for i in range(start + 1, len(lines)) if lines[i].startswith("["))
    path = tmp_path / "car.toml"
    path.write_text("\n".join(lines[:start + 1] + service.splitlines() + lines[end:]) + "\n")
    return path


def test_service_section_holds_the_bus_settings(tmp_path):
    path = _config(tmp_path, 'interface = "pcan"\nchannel = "PCAN_USBBUS1"\nbitrate = 500000\n'
                   'fd = true\nbus_options = { data_bitrate = 2000000 }\nstate_directory = "none"')
    cfg = load_config(path)
    assert cfg.service.bus_settings() == BusSettings("pcan", "PCAN_USBBUS1", 500000, True,
                                                     (("data_bitrate", 2000000),))
    plan = preflight(path, for_run=False)
    assert plan.bus == cfg.service.bus_settings()
    assert "pcan PCAN_USBBUS1, 500000 bit/s, CAN FD, data_bitrate=2000000" in plan.summary()
    # the command line's options win; another interface does not inherit the file's
    plan = preflight(path, bus_options=(("data_bitrate", 4000000),), for_run=False)
    assert dict(plan.bus.options)["data_bitrate"] == 4000000 and plan.bus.bitrate == 500000
    plan = preflight(path, interface="kvaser", channel="0", for_run=False)
    assert plan.bus == BusSettings("kvaser", "0")


@pytest.mark.parametrize("line, key", [('bitrate = "500k"', "bitrate"), ("fd = 1", "fd"),
                                       ('bus_options = { bitrate = 1 }', "bitrate"),
                                       ('bus_options = "x"', "bus_options"),
                                       ('interface = "peak"', "interface"),
                                       ('interface = "socketcan"\nbitrate = 500000', "ip link")])
def test_bad_bus_settings_in_the_file_are_one_line_naming_them(tmp_path, line, key):
    with pytest.raises(ConfigError, match=key) as err:
        load_config(_config(tmp_path, line))
    assert "\n" not in str(err.value)


def test_the_listing_names_every_interface_and_what_it_needs():
    text = listing()
    for name in all_interfaces():
        assert f"  {name} " in text
    assert set(NATIVE) <= set(all_interfaces()) and set(python_can_interfaces()) <= set(all_interfaces())
    for name, need in DRIVERS.items():
        if name in python_can_interfaces():
            assert need in text
