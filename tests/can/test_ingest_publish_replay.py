"""Frames in, samples out; estimates in, frames out; and a recorded log replayed end to end."""
import csv
import math

import numpy as np
import pytest

from sim_ecu.ecu import sample_frames, write_log
from sim_ecu.validate import nrms_percent, run_strategy
from vehcan.can.codec import Codec
from vehcan.can.ingest import Ingest
from vehcan.can.publish import Publisher
from vehcan.estimators.types import Estimates
from vehcan.replay import replay

CODEC = Codec()


@pytest.fixture(scope="module")
def dlc(run_manoeuvre):
    return run_manoeuvre("dlc-dry", 0)


def test_complete_samples_are_assembled_by_counter(dlc):
    ingest = Ingest(CODEC)
    samples = []
    for k in range(40):
        for frame_id, data in sample_frames(dlc, k, CODEC):
            samples += ingest.feed(frame_id, data, k * 0.01)
    assert len(samples) == 40
    assert [round(s.t, 2) for s in samples] == [round(0.01 * k, 2) for k in range(40)]
    c = dlc.columns
    s = samples[30]
    assert s.accel[2] == pytest.approx(c["az_m"][30], abs=0.0026)
    assert s.omega[3] == pytest.approx(c["omega_m_RR"][30], abs=0.0051)
    assert all(s.omega_valid) and s.accel_valid and s.gyro_valid and s.steer_valid
    assert ingest.stats.unknown_ids == 40 * 4          # the truth frames are not inputs
    assert all(ingest.inputs_ok(0.39).values())


def test_a_lost_or_corrupted_frame_flags_its_group_only(dlc):
    ingest = Ingest(CODEC)
    imu_id = CODEC.by_name["ImuAccel"].frame_id
    samples = []
    healthy = []
    for k in range(20):
        for frame_id, data in sample_frames(dlc, k, CODEC, truth=False):
            if k == 10 and frame_id == imu_id:
                data = bytes([data[0] ^ 0xFF]) + data[1:]        # bad CRC
            samples += ingest.feed(frame_id, data, k * 0.01)
        healthy.append(ingest.health["ImuAccel"].ok(k * 0.01))
    assert ingest.stats.rejected == 1 and ingest.health["ImuAccel"].crc_errors == 1
    bad = [s for s in samples if round(s.t, 2) == 0.10]
    assert len(bad) == 1
    assert not bad[0].accel_valid and bad[0].gyro_valid and all(bad[0].omega_valid)
    assert ingest.stats.incomplete_samples == 1
    # unhealthy at once, and until two frames in sequence follow the counter jump
    assert healthy[9] and not healthy[10] and not healthy[11] and not healthy[12] and healthy[13]
    # a recovering message's data is not used: sample 11 (first frame after the gap) lacks it
    s11 = [s for s in samples if round(s.t, 2) == 0.11][0]
    assert not s11.accel_valid and s11.gyro_valid


def test_a_missing_frame_is_detected_when_its_sample_is_released(dlc):
    ingest = Ingest(CODEC)
    steer_id = CODEC.by_name["Steering"].frame_id
    out = []
    for k in range(12):
        for frame_id, data in sample_frames(dlc, k, CODEC, truth=False):
            if k == 5 and frame_id == steer_id:
                continue                                   # dropped on the bus
            out += ingest.feed(frame_id, data, k * 0.01)
        if k == 7:                                         # sample 5 went out two periods later
            assert not ingest.inputs_ok(k * 0.01)["Steering"]
            assert ingest.health["Steering"].missed == 1
    assert [round(s.t, 2) for s in out] == [round(0.01 * k, 2) for k in range(len(out))]
    assert not out[5].steer_valid and out[5].accel_valid
    assert ingest.inputs_ok(0.11)["Steering"]


def test_a_frame_too_late_for_its_sample_is_dropped_not_replayed(dlc):
    ingest = Ingest(CODEC)
    steer_id = CODEC.by_name["Steering"].frame_id
    held = None
    out = []
    for k in range(10):
        for frame_id, data in sample_frames(dlc, k, CODEC, truth=False):
            if k == 3 and frame_id == steer_id:
                held = (frame_id, data)
                continue
            out += ingest.feed(frame_id, data, k * 0.01)
        if k == 6:
            out += ingest.feed(*held, 0.06)                # three periods late
    assert ingest.stats.late == 1
    assert [round(s.t, 2) for s in out] == [round(0.01 * k, 2) for k in range(len(out))]


def test_implausible_values_and_junk_are_flagged(dlc):
    from vehcan.can.e2e import protect
    ingest = Ingest(CODEC)
    acc = CODEC.by_name["ImuAccel"]
    out = []
    for k in range(8):
        for frame_id, data in sample_frames(dlc, k, CODEC, truth=False):
            if k == 4 and frame_id == acc.frame_id:        # AccelY 'not available' (DBC code)
                raw = int.from_bytes(data, "little") & ~((0x3FFF) << 26) | (0x2000 << 26)
                data = bytes(protect(bytearray(raw.to_bytes(8, "little")), acc.data_id, data[1] & 0xF))
            out += ingest.feed(frame_id, data, k * 0.01)
    assert ingest.stats.implausible == 1 and ingest.health["ImuAccel"].range_errors == 1
    assert not out[4].accel_valid
    assert not ingest.junk_recent(0.08)
    ingest.feed(0x5A5, bytes(8), 0.08)                     # not in the DBC
    assert ingest.junk_recent(0.1) and not ingest.junk_recent(0.19)
    ingest.feed(0, b"", 0.2, is_error=True)
    assert ingest.junk_recent(0.2) and ingest.stats.error_frames == 1


def test_published_frames_carry_values_and_validity():
    pub = Publisher(CODEC)
    e = Estimates(t=1.0, fx=np.array([1000.0, math.nan, -500.0, 20000.0]),
                  fx_valid=np.array([True, True, False, True]), mass=1712.4, mass_valid=True,
                  vx=15.234, vx_valid=True, vx_baseline=math.nan, vx_baseline_valid=False)
    frames = dict(pub.frames(e, {"SampleCounter": 7, "In_ImuAccel_Ok": 1}))
    fx = CODEC.decode(CODEC.by_name["EstFx"], frames[CODEC.by_name["EstFx"].frame_id])
    assert fx["Fx_FL"] == 1000.0 and fx["Fx_FL_Valid"] == 1
    assert fx["Fx_FR_Valid"] == 0 and fx["Fx_FR"] == 0.0        # NaN never goes out as a number
    assert fx["Fx_RL_Valid"] == 0 and fx["Fx_RL"] == 0.0
    assert fx["Fx_RR"] == 10000.0 and fx["Fx_RR_Valid"] == 0      # clamped: the limit, not valid
    mv = CODEC.decode(CODEC.by_name["EstMassVelocity"], frames[CODEC.by_name["EstMassVelocity"].frame_id])
    assert mv["Mass"] == 1712.0 and abs(mv["Vx"] - 15.234) <= 0.005 and mv["VxBaseline_Valid"] == 0
    status = CODEC.decode(CODEC.by_name["VehcanStatus"], frames[CODEC.by_name["VehcanStatus"].frame_id])
    assert status["SampleCounter"] == 7 and status["In_ImuAccel_Ok"] == 1
    # counters advance per message
    again = dict(pub.frames(e, {}))
    assert CODEC.counter(again[0x300]) == (CODEC.counter(frames[0x300]) + 1) % 16


def test_the_road_friction_goes_out_with_its_sigma_and_an_honest_flag():
    e = Estimates(mu=0.42, mu_valid=True, mu_std=0.031, mu_front=0.8, mu_front_valid=False,
                  mu_front_std=0.4, mu_rear=2.6, mu_rear_valid=True, mu_rear_std=math.nan)
    msg = CODEC.by_name["EstFriction"]
    mu = CODEC.decode(msg, dict(Publisher(CODEC).frames(e, {}))[msg.frame_id])
    assert abs(mu["Mu"] - 0.42) <= 0.005 and mu["Mu_Valid"] == 1 and abs(mu["MuStd"] - 0.031) <= 0.003
    assert mu["MuFront_Valid"] == 0 and mu["MuFront"] == 0.0     # not valid: never a number
    assert abs(mu["MuFrontStd"] - 0.4) <= 0.003                  # the 1-sigma says how unknown
    assert mu["MuRear_Valid"] == 0 and mu["MuRear"] == 2.5       # at the DBC limit: not an estimate
    assert mu["MuRearStd"] == pytest.approx(0.635)               # no 1-sigma: the signal's end


def test_every_estimate_goes_out_with_its_1_sigma_rounded_up_and_saturating():
    e = Estimates(fx_std=np.array([101.0, 25.0, math.nan, 9000.0]),
                  fy_std=np.array([120.0, 0.0, 60.0, 50.0]),
                  fz_std=np.array([240.0, 240.1, 10.0, -1.0]), vx_std=0.0412,
                  roll_std=0.0031, pitch_std=math.inf, slip_std=np.array([0.004, 0.2, 0.0, 0.01]))
    frames = dict(Publisher(CODEC).frames(e, {}))

    def decoded(name):
        return CODEC.decode(CODEC.by_name[name], frames[CODEC.by_name[name].frame_id])

    f, z, s = decoded("EstForceStd"), decoded("EstLoadSpeedStd"), decoded("EstSlipStd")
    assert f["Fx_FL_Std"] == 125.0 and f["Fx_FR_Std"] == 25.0       # up to the next 25 N, not down
    assert f["Fx_RL_Std"] == f["Fx_RR_Std"] == 3175.0               # unknown or beyond: the top
    assert f["Fy_FL_Std"] == 150.0 and f["Fy_FR_Std"] == 0.0 and f["Fy_RR_Std"] == 50.0
    assert z["Fz_FL_Std"] == 250.0 and z["Fz_FR_Std"] == 250.0 and z["Fz_RR_Std"] == 3175.0
    assert z["Vx_Std"] == pytest.approx(0.05) and z["Roll_Std"] == pytest.approx(0.0032)
    assert z["Pitch_Std"] == pytest.approx(0.051)
    assert s["Slip_FL_Std"] == pytest.approx(0.004) and s["Slip_FR_Std"] == pytest.approx(0.1275)
    for name in ("EstForceStd", "EstLoadSpeedStd", "EstSlipStd"):     # units in the DBC
        units = {sig.unit for sig in CODEC.db.get_message_by_name(name).signals
                 if sig.name.endswith("_Std")}
        assert units and units <= {"N", "m/s", "rad", "1"}


def test_replay_of_a_recorded_log_matches_the_offline_run(dlc, tmp_path):
    log, out = tmp_path / "dlc.log", tmp_path / "est.csv"
    assert write_log(dlc, log) == dlc.n * 10
    assert replay(log, out) == dlc.n
    with open(out) as fh:
        rows = list(csv.DictReader(fh))[1:]          # after the row of units
    assert len(rows) == dlc.n
    c = dlc.columns
    offline = run_strategy(dlc)
    for w_i, w in enumerate(("FL", "FR", "RL", "RR")):
        fx = np.array([float(r[f"Fx_{w}"]) for r in rows])
        fy = np.array([float(r[f"Fy_{w}"]) for r in rows])
        # quantisation on the bus (DBC resolution) must cost little against the offline numbers
        assert nrms_percent(c[f"Fx_{w}"], fx) < nrms_percent(c[f"Fx_{w}"], offline.fx[:, w_i]) + 0.3
        assert nrms_percent(c[f"Fy_{w}"], fy) < nrms_percent(c[f"Fy_{w}"], offline.fy[:, w_i]) + 0.5
    vx = np.array([float(r["Vx"]) for r in rows])
    assert nrms_percent(c["u"], vx) < nrms_percent(c["u"], offline.vx) + 0.1
    assert abs(float(rows[-1]["mass"]) - offline.mass[-1]) < 0.01 * offline.mass[-1]


def test_replay_writes_a_1_sigma_beside_each_estimate_that_covers_the_truth(dlc, tmp_path):
    log, out = tmp_path / "dlc.log", tmp_path / "est.csv"
    write_log(dlc, log)
    replay(log, out)
    with open(out) as fh:
        rows = list(csv.DictReader(fh))[1:]          # after the row of units
    c = dlc.columns
    names = [f"{q}_{w}" for q in ("Fx", "Fy", "Fz") for w in ("FL", "FR", "RL", "RR")] + ["Vx"]
    for name in names + ["mass", "slip_FL", "roll", "pitch"]:
        valid = np.array([r[f"{name}_valid"] == "1" for r in rows])
        std = np.array([float(r[f"{name}_std"]) for r in rows])
        assert valid.any(), name
        # a valid value always carries its 1-sigma, finite and positive
        assert np.all(np.isfinite(std[valid]) & (std[valid] > 0)), name
    for name in names:
        truth = c["u"] if name == "Vx" else c[name]
        valid = np.array([r[f"{name}_valid"] == "1" for r in rows])
        value = np.array([float(r[name]) for r in rows])
        std = np.array([float(r[f"{name}_std"]) for r in rows])
        # quantisation-free CSV, so the DBC's resolution does not enter: truth within 2 sigma
        inside = np.abs(value - truth)[valid] <= 2.0 * std[valid] + 1e-9
        assert inside.mean() >= 0.9, (name, inside.mean())


@pytest.mark.parametrize("gap", [3, 8, 15, 16, 17, 30, 45])
def test_sample_numbering_survives_a_silent_gap(dlc, gap):
    """The 4-bit counter alone cannot tell a gap of 30 periods from one of 14; the bus
    timestamps can. Receive time (t_s) is the stalled receiver's: all frames in one tick."""
    ingest = Ingest(CODEC)
    out = []
    ks = [k for k in range(gap + 40) if not 20 <= k < 20 + gap]
    for k in ks:
        for frame_id, data in sample_frames(dlc, k, CODEC, truth=False):
            out += ingest.feed(frame_id, data, 100.0 + 0.05 * (k // 5), stamp_s=1e9 + 0.01 * k + 3e-4)
    assert [round(s.t, 2) for s in out] == [round(0.01 * k, 2) for k in ks]
    # after the gap every message needs two frames in sequence before it is trusted again
    assert [k for k, s in zip(ks, out) if not s.accel_valid] == [20 + gap, 21 + gap]


def test_replay_starts_a_fresh_estimator_after_a_long_gap(dlc, tmp_path, shifted):
    """Two drives in one log, 5 s apart (the bus and vehcan restarted in between, as in
    `sim-ecu hil --manoeuvre all`): the second replays exactly as if it were alone."""
    one, two, out1, out2 = (tmp_path / n for n in ("one.log", "two.log", "one.csv", "two.csv"))
    write_log(dlc, one, truth=False)
    lines = one.read_text().splitlines(keepends=True)
    shift = dlc.n * 0.01 + 5.0
    with open(two, "w") as fh:
        fh.writelines(lines + shifted(lines, shift))
    assert replay(one, out1) == dlc.n
    assert replay(two, out2) == 2 * dlc.n
    first = list(csv.DictReader(open(out1)))[1:]     # after the row of units
    both = list(csv.DictReader(open(out2)))[1:]
    for a, b in zip(first, both[dlc.n:]):
        assert float(b["t"]) == pytest.approx(float(a["t"]) + round(shift, 2), abs=1e-6)
        assert {k: v for k, v in a.items() if k != "t"} == {k: v for k, v in b.items() if k != "t"}
    # without the restart the second drive starts from the first one's learned state
    replay(two, out2, restart_gap_s=math.inf)
    carried = list(csv.DictReader(open(out2)))[1:][dlc.n:]
    assert any(a["mass"] != b["mass"] for a, b in zip(first, carried))


@pytest.mark.parametrize("jump_s", [-3600.0, -0.5, 3600.0])
def test_a_clock_step_in_the_bus_timestamps_loses_no_sample(dlc, jump_s):
    """The bus timestamps are wall-clock (kernel receive time): NTP may step them. A step back
    must not make every later frame look old; a step forward is a gap the counters disagree with,
    after which the data is trusted again within two frames."""
    ingest = Ingest(CODEC)
    out = []
    for k in range(60):
        stamp = 1e9 + 0.01 * k + (jump_s if k >= 30 else 0.0)
        for frame_id, data in sample_frames(dlc, k, CODEC, truth=False):
            out += ingest.feed(frame_id, data, 100.0 + 0.01 * k, stamp_s=stamp)
    assert len(out) >= 59
    assert sum(s.accel_valid for s in out) >= 56
    assert out[-1].accel_valid and out[-1].gyro_valid and all(out[-1].omega_valid)


@pytest.mark.parametrize("field, value, signal", [("fz", 0.0, "Fz_FL"), ("fz", 25000.0, "Fz_FL"),
                                                  ("fx", -10000.0, "Fx_FL"), ("vx", 80.0, "Vx"),
                                                  ("slip", 0.5, "Slip_FL"), ("roll", -0.9, "Roll")])
def test_an_estimate_at_its_dbc_limit_goes_out_invalid(field, value, signal):
    """Issue 11 item 6: 'Fx -10000, Fz 20000, Vx 80 m/s, Fz = 0 on all wheels' were published as
    valid: a number at the frame's limit (or an estimator's clip at it) is not an estimate."""
    e = Estimates(t=1.0, fx=np.full(4, 100.0), fx_valid=np.ones(4, bool), fz=np.full(4, 4000.0),
                  fz_valid=np.ones(4, bool), slip=np.zeros(4), slip_valid=np.ones(4, bool),
                  vx=10.0, vx_valid=True, roll=0.01, roll_valid=True)
    if field in ("fz", "fx", "slip"):
        getattr(e, field)[0] = value
    else:
        setattr(e, field, value)
    frames = dict(Publisher(CODEC).frames(e, {}))
    name = next(n for n in ("EstFx", "EstFz", "EstSlip", "EstMassVelocity", "EstBody")
                if signal in CODEC.by_name[n].signals)
    out = CODEC.decode(CODEC.by_name[name], frames[CODEC.by_name[name].frame_id])
    assert out[f"{signal}_Valid"] == 0.0
    lo, hi = CODEC.by_name[name].ranges[signal]
    assert lo <= out[signal] <= hi
    # and a value inside the range stays valid
    other = signal.replace("_FL", "_FR")
    if other != signal:
        assert out[f"{other}_Valid"] == 1.0
