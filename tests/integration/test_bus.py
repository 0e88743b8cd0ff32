"""Bus-level tests: the service on python-can's virtual bus (fake clock, no sleeping), and the
HIL command end to end in separate processes (real time: one full paper manoeuvre)."""
import csv
import json
import os
import shutil
import subprocess
import sys

import can
import cantools
import pytest

from sim_ecu.ecu import sample_frames
from vehcan.can.publish import OUTPUTS
from vehcan.can.bus import BusError, open_bus, socketcan_available
from vehcan.can.codec import DEFAULT_DBC, Codec
from vehcan.daemon.loop import RateKeeper, Service
from vehcan.replay import replay

CODEC = Codec()


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t

    def sleep(self, dt):
        self.t += dt


def test_service_ticks_publish_estimates_and_go_invalid_on_silence(run_manoeuvre):
    result = run_manoeuvre("dlc-dry", 0)
    # the plant stamps its frames with the simulated time: a VM stall between two sends must not
    # read as a silent bus (ingest numbers samples by counter and bus timestamp)
    plant = can.Bus(interface="virtual", channel="t-service", receive_own_messages=False,
                    preserve_timestamps=True)
    dut = can.Bus(interface="virtual", channel="t-service", receive_own_messages=False)
    probe = can.Bus(interface="virtual", channel="t-service", receive_own_messages=False)
    clock = FakeClock()
    try:
        service = Service(dut, clock=clock, sleep=clock.sleep)
        clock.t += 0.01
        assert service.tick().samples == 0                  # up before the sensors
        status = CODEC.by_name["VehcanStatus"]
        first = [CODEC.decode(status, bytes(m.data)) for m in iter(lambda: probe.recv(timeout=0.0), None)
                 if m.arbitration_id == status.frame_id]
        assert first and first[-1]["SampleKnown"] == 0, "no sample used yet, and the status says so"
        for k in range(150):
            for frame_id, data in sample_frames(result, k, CODEC):
                plant.send(can.Message(timestamp=clock.t, arbitration_id=frame_id, data=data,
                                       is_extended_id=False))
            clock.t += 0.01
            tick = service.tick()
            assert tick.samples == 1 and tick.frames_out == len(OUTPUTS)
        assert service.ingest.stats.rejected == 0
        published = []
        while (msg := probe.recv(timeout=0.0)) is not None:
            if msg.arbitration_id == CODEC.by_name["EstMassVelocity"].frame_id:
                published.append(CODEC.decode(CODEC.by_name["EstMassVelocity"], bytes(msg.data)))
        assert len(published) == 150
        assert published[-1]["Vx_Valid"] == 1
        assert abs(published[-1]["Vx"] - result.columns["u"][149]) < 0.1
        # silence: after 100 ms without a sample every validity bit goes to 0
        for _ in range(15):
            clock.t += 0.01
            service.tick()
        last = None
        while (msg := probe.recv(timeout=0.0)) is not None:
            if msg.arbitration_id == CODEC.by_name["EstFx"].frame_id:
                last = CODEC.decode(CODEC.by_name["EstFx"], bytes(msg.data))
        assert last is not None and all(last[f"Fx_{w}_Valid"] == 0 for w in ("FL", "FR", "RL", "RR"))
    finally:
        for b in (plant, dut, probe):
            b.shutdown()


def test_rate_keeper_counts_late_ticks_without_bursting():
    clock = FakeClock()
    rk = RateKeeper(0.01, clock, clock.sleep)
    for _ in range(10):
        rk.wait()
    assert rk.late_ticks == 0
    clock.t += 0.2                        # a VM stall of 200 ms
    lag = rk.wait()
    assert lag > 0.15 and rk.late_ticks == 1
    before = clock.t
    rk.wait()                             # the next tick is one period later, not immediately
    assert clock.t - before == pytest.approx(0.01)


def test_socketcan_path_or_a_clear_reason():
    ok, why = socketcan_available()
    if not ok:
        with pytest.raises(BusError, match="SocketCAN|AF_CAN"):
            open_bus("socketcan", "vcan0")
        pytest.skip(f"SocketCAN not available here: {why}")
    if not os.path.exists("/sys/class/net/vcan0"):
        pytest.skip("SocketCAN present but no vcan0 device")
    bus = open_bus("socketcan", "vcan0")
    bus.shutdown()


def _can_make_netns() -> bool:
    return os.geteuid() == 0 and shutil.which("unshare") and shutil.which("ip")


@pytest.mark.skipif(not (_can_make_netns() or socketcan_available()[0]),
                    reason="needs vcan0, or root with unshare/ip for a private network namespace")
def test_hil_end_to_end_one_paper_manoeuvre(tmp_path):
    out, log = tmp_path / "h.json", tmp_path / "bus.log"
    res = subprocess.run([sys.executable, "-m", "sim_ecu", "hil", "--manoeuvre", "dlc-dry", "--json",
                          str(out), "--log", str(log)], capture_output=True, text=True, timeout=240,
                         cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    row = json.loads(out.read_text())["manoeuvres"]["dlc-dry"]
    assert row["timing"]["crc_failures"] == 0
    assert row["timing"]["frames_lost"] == 0
    assert row["timing"]["sample_age_ms"]["p50"] < 20.0
    # over the bus the estimator performs as offline (paper's DLC values as a loose bound)
    for w, paper in zip(("FL", "FR", "RL", "RR"), (3.87, 3.81, 2.14, 2.09)):
        assert row["nrms_percent"]["Fx"][w] < paper
    assert row["nrms_percent"]["Vx"] < row["nrms_percent"]["Vx_baseline"]
    assert row["mass_error_percent"] < 0.5
    # every frame in the log decodes strictly, counters advance by one per message
    db = cantools.database.load_file(str(DEFAULT_DBC), strict=True)
    last = {}
    n = 0
    for msg in can.LogReader(str(log)):
        db.decode_message(msg.arbitration_id, msg.data)
        c = msg.data[1] & 0x0F
        if msg.arbitration_id in last:
            assert (c - last[msg.arbitration_id]) & 0x0F == 1
        last[msg.arbitration_id] = c
        n += 1
    assert n > 15 * 100 * 10
    # replaying the log reproduces what the daemon published, within one DBC resolution step
    csv_out = tmp_path / "e.csv"
    assert replay(log, csv_out) == 1501
    rows = list(csv.DictReader(open(csv_out)))[1:]   # after the row of units
    assert _worst_published_vs_replayed(log, rows) <= 1.0


def _worst_published_vs_replayed(log, rows) -> float:
    """Largest |published - replayed| in DBC resolution steps over every estimate the daemon
    flagged valid, each matched to the replayed row of the sample it used (SampleSeq, unwrapped)."""
    codec = Codec()
    names = {codec.by_name[n].frame_id: n for n in ("EstFx", "EstFy", "EstFz", "EstMassVelocity",
                                                    "VehcanStatus")}
    steps = {"Fx": 5.0, "Fy": 5.0, "Fz": 5.0}
    tick, index, worst, compared = {}, -1, 0.0, 0
    for msg in can.LogReader(str(log)):
        name = names.get(msg.arbitration_id)
        if name is None:
            continue
        tick[name] = codec.decode(codec.by_name[name], bytes(msg.data))
        if name != "VehcanStatus":
            continue
        seq, done, tick = int(tick[name]["SampleSeq"]), tick, {}
        if "EstFx" not in done or not done["VehcanStatus"]["SampleKnown"]:
            continue
        index = seq if index < 0 else index + ((seq - index) & 0xFF)
        row = rows[index]
        for q, steps_q in steps.items():
            for w in ("FL", "FR", "RL", "RR"):
                if done[f"Est{q}"][f"{q}_{w}_Valid"]:
                    worst = max(worst, abs(float(row[f"{q}_{w}"]) - done[f"Est{q}"][f"{q}_{w}"]) / steps_q)
        mv = done["EstMassVelocity"]
        if mv["Vx_Valid"]:
            worst = max(worst, abs(float(row["Vx"]) - mv["Vx"]) / 0.01)
        if mv["Mass_Valid"]:
            worst = max(worst, abs(float(row["mass"]) - mv["Mass"]) / 1.0)
        compared += 1
    assert compared > 1400
    return worst


def test_vehcan_demo_zero_setup(tmp_path):
    out = tmp_path / "demo"
    res = subprocess.run([sys.executable, "-m", "vehcan.cli", "demo", "--manoeuvre", "dlc-dry", "--out",
                          str(out)], capture_output=True, text=True, timeout=240, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    doc = json.loads((out / "result.json").read_text())
    assert doc["timing"]["crc_failures"] == 0 and doc["timing"]["frames_lost"] == 0
    assert doc["nrms_percent"]["Vx"] < doc["nrms_percent"]["Vx_baseline"]
    assert (out / "nrms.md").read_text().startswith("## dlc-dry over the bus")
    assert (out / "dlc-dry.log").stat().st_size > 100_000
    assert (out / "plots" / "dlc-dry_Fy.png").exists()
