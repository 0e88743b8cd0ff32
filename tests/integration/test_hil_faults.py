"""The fault-injection acceptance of issue 5, end to end: `sim-ecu hil --manoeuvre dlc-dry --faults
standard` with sim-ECU and vehcan as separate processes (real time, ~20 s)."""
import json
import os
import shutil
import subprocess
import sys

import pytest

from sim_ecu.faults import JUNK_FRAMES_PER_PERIOD, KINDS, STANDARD
from vehcan.can.bus import read_log, socketcan_available
from vehcan.can.codec import Codec


def _can_make_netns() -> bool:
    return os.geteuid() == 0 and bool(shutil.which("unshare")) and bool(shutil.which("ip"))


@pytest.mark.skipif(not (_can_make_netns() or socketcan_available()[0]),
                    reason="needs vcan0, or root with unshare/ip for a private network namespace")
def test_hil_standard_faults_are_detected_flagged_and_recovered(tmp_path):
    out, log = tmp_path / "f.json", tmp_path / "bus.log"
    res = subprocess.run([sys.executable, "-m", "sim_ecu", "hil", "--manoeuvre", "dlc-dry", "--faults",
                          "standard", "--json", str(out), "--log", str(log)], check=False, capture_output=True,
                         text=True, timeout=240, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    doc = json.loads(out.read_text())
    assert doc["daemon_alive"] is True
    assert doc["nonfinite_outputs"] == 0
    faults = doc["faults"]
    assert sorted(f["kind"] for f in faults) == sorted(KINDS)
    assert [f["name"] for f in faults] == [f.name for f in STANDARD]
    problems = [f"{f['name']}: detected {f['detected_ms']} ms, recovered {f['recovered_ms']} ms, "
                f"flagged {f['outputs_flagged']} (left valid: {f['unflagged']})"
                for f in faults
                if f["detected_ms"] is None or f["detected_ms"] > 110 or f["recovered_ms"] is None
                or f["recovered_ms"] > 1000 or not f["outputs_flagged"]]
    assert not problems, "\n".join(problems)
    # the faults really were on the bus: rejected frames, junk IDs and error frames in the log
    codec = Codec()
    reasons, junk, errors = {}, 0, 0
    for _, frame_id, data, is_error in read_log(log):
        if is_error:
            errors += 1
            continue
        spec, reason = codec.check(frame_id, data)
        if spec is None:
            junk += 1
        elif reason:
            reasons[reason] = reasons.get(reason, 0) + 1
    assert reasons.get("crc", 0) >= 25 and reasons.get("dlc", 0) >= 25
    assert junk >= 25 * JUNK_FRAMES_PER_PERIOD and errors >= 1
    # NRMS is still reported (over the whole run, fault periods included)
    row = doc["manoeuvres"]["dlc-dry"]
    assert "nrms_note" in row and row["nrms_percent"]["Vx"] < 100.0
