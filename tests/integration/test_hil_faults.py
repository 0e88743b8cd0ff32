"""The fault-injection acceptance of issue 5, end to end: `sim-ecu hil --manoeuvre dlc-dry --faults
standard` with sim-ECU and vehcan as separate processes (one real-time run, ~35 s, shared by the
tests of this module)."""
import json
import os
import shutil
import subprocess
import sys

import pytest

from sim_ecu.faults import JUNK_FRAMES_PER_PERIOD, SEEN_KINDS, STANDARD
from vehcan.can.bus import read_log, socketcan_available
from vehcan.can.codec import Codec


def _can_make_netns() -> bool:
    return os.geteuid() == 0 and bool(shutil.which("unshare")) and bool(shutil.which("ip"))


pytestmark = pytest.mark.skipif(not (_can_make_netns() or socketcan_available()[0]),
                                reason="needs vcan0, or root with unshare/ip for a private network namespace")


@pytest.fixture(scope="module")
def hil_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hil_faults")
    out, log = tmp / "f.json", tmp / "bus.log"
    res = subprocess.run([sys.executable, "-m", "sim_ecu", "hil", "--manoeuvre", "dlc-dry", "--faults",
                          "standard", "--json", str(out), "--log", str(log)], check=False,
                         capture_output=True, text=True, timeout=240, cwd=tmp)
    assert res.returncode == 0, res.stderr[-2000:]
    return json.loads(out.read_text()), log


def _describe(f: dict) -> str:
    return (f"{f['name']}: detected {f['detected_ms']} ms, recovered {f['recovered_ms']} ms, flagged "
            f"{f['outputs_flagged']} (left valid {f['unflagged']} at {f['unflagged_ms']} ms), "
            f"kept {f['outputs_kept']} (lost {f['not_kept']})")


def test_every_fault_is_on_the_bus_and_detected_and_the_daemon_survives(hil_run):
    doc, log = hil_run
    assert doc["daemon_alive"] is True
    assert doc["nonfinite_outputs"] == 0
    faults = doc["faults"]
    assert sorted(f["kind"] for f in faults) == sorted(SEEN_KINDS)
    assert [f["name"] for f in faults] == [f.name for f in STANDARD]
    late = [_describe(f) for f in faults if f["detected_ms"] is None or f["detected_ms"] > 110]
    assert not late, "\n".join(late)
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


def test_outputs_are_flagged_and_recover_within_1_s(hil_run):
    doc, _ = hil_run
    problems = [_describe(f) for f in doc["faults"]
                if not f["outputs_flagged"] or f["recovered_ms"] is None or f["recovered_ms"] > 1000]
    assert not problems, "\n".join(problems)
