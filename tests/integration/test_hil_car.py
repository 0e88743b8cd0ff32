"""HIL on a production car's bus (issue 14 item 8), end to end: `sim-ecu hil --car vw_egolf
--manoeuvre dlc-dry --faults standard` with the sim-ECU speaking the car's own DBC (opendbc's
vw_mqb, its packer's counters and checksums) and the daemon on the car's profile, as separate
processes (one real-time run, ~25 s)."""
import json
import os
import shutil
import subprocess
import sys

import pytest

pytest.importorskip("opendbc", reason="the car's DBC and checksums come from opendbc (vehcan[cars])")

from vehcan.can.bus import socketcan_available  # noqa: E402


def _can_make_netns() -> bool:
    return os.geteuid() == 0 and bool(shutil.which("unshare")) and bool(shutil.which("ip"))


pytestmark = pytest.mark.skipif(not (_can_make_netns() or socketcan_available()[0]),
                                reason="needs vcan0, or root with unshare/ip for a private network namespace")


@pytest.fixture(scope="module")
def car_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hil_car")
    out, log = tmp / "f.json", tmp / "bus.log"
    res = subprocess.run([sys.executable, "-m", "sim_ecu", "hil", "--car", "vw_egolf", "--manoeuvre",
                          "dlc-dry", "--faults", "standard", "--json", str(out), "--log", str(log)],
                         check=False, capture_output=True, text=True, timeout=240, cwd=tmp)
    assert res.returncode == 0, res.stderr[-2000:]
    return json.loads(out.read_text()), log


def test_the_car_faults_are_flagged_within_110_ms_and_the_daemon_survives(car_run):
    doc, _ = car_run
    assert doc["car"] == "vw_egolf" and doc["daemon_alive"] is True
    names = [f["name"] for f in doc["faults"]]
    assert names == ["drop:ESP_19@5+0.3", "crc:ESP_02@6.5+0.3", "stuck:LWI_01@8+0.3",
                     "dlc:Motor_11@9.5+0.3", "silence:bus@12.5+0.3", "junk:bus@14+0.3"]
    late = [(f["name"], f["detected_ms"]) for f in doc["faults"]
            if f["detected_ms"] is None or f["detected_ms"] > 110]
    assert not late
    unflagged = [(f["name"], f["unflagged"]) for f in doc["faults"] if not f["outputs_flagged"]]
    assert not unflagged


def test_the_faults_are_in_the_cars_frames_as_its_receiver_sees_them(car_run):
    doc, log = car_run
    frames = doc["manoeuvres"]["dlc-dry"]["car_frames"]["messages"]
    assert frames["ESP_02"]["checksum_failures"] >= 14          # 0.3 s at 50 Hz (less a VM stall)
    assert frames["LWI_01"]["counter_jumps"] >= 25              # frozen for 0.3 s at 100 Hz
    assert frames["ESP_19"]["protection"] == "none"
    # the log says the same to `sim-ecu check-log`: exit 1, the checksum failures in the table
    res = subprocess.run([sys.executable, "-m", "sim_ecu", "check-log", "--car", "vw_egolf", str(log)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 1 and "FAILED" in res.stdout
    row = next(line for line in res.stdout.splitlines() if line.startswith("ESP_02"))
    assert int(row.split()[4]) == frames["ESP_02"]["checksum_failures"]
