"""Fault injection (sim_ecu.faults): the SPEC parser, what each fault kind does to the frames of a
sample (pure, no bus), and the HIL fault scoring on synthetic recorded frame sequences (pure)."""
from __future__ import annotations

import itertools
import math

import pytest

from sim_ecu import cli
from sim_ecu.ecu import SENSOR_FRAMES, TRUTH_FRAMES, sample_frames
from sim_ecu.faults import (
    JUNK_FRAMES_PER_PERIOD,
    KINDS,
    SEEN_KINDS,
    STANDARD,
    Fault,
    FaultInjector,
    FaultSpecError,
    parse_spec,
    spec_text,
)
from sim_ecu.player import Player
from sim_ecu.recorder import Recorder, _nonfinite, fault_scores
from vehcan.can.codec import Codec
from vehcan.can.ingest import Ingest
from vehcan.degradation import OUTPUTS, TABLE

CODEC = Codec()
ID = {name: CODEC.by_name[name].frame_id for name in SENSOR_FRAMES + TRUTH_FRAMES}


# -- parser ---------------------------------------------------------------------------------------

def test_standard_covers_every_kind_once_after_the_mass_converged_with_room_to_recover():
    assert sorted(f.kind for f in STANDARD) == sorted(SEEN_KINDS)   # (lies: adversarial.toml)
    assert STANDARD[0].start_s >= 5.0
    for a, b in itertools.pairwise(STANDARD):
        assert b.start_s - a.end_s >= 1.2 - 1e-9
    assert STANDARD[-1].end_s <= 15.0 - 0.5            # a paper manoeuvre lasts 15 s
    assert parse_spec("standard") == STANDARD
    assert parse_spec(" standard ") == STANDARD


def test_a_list_parses_sorted_with_optional_bus_target():
    faults = parse_spec("junk@7+0.2, drop:ImuAccel@3.0+0.5,silence:bus@10+.25")
    assert [(f.kind, f.target, f.start_s, f.duration_s) for f in faults] == [
        ("drop", "ImuAccel", 3.0, 0.5), ("junk", "bus", 7.0, 0.2), ("silence", "bus", 10.0, 0.25)]
    assert faults[0].name == "drop:ImuAccel@3+0.5"
    assert faults[0].first_sample == 300 and faults[0].end_sample == 350
    assert faults[0].active(300) and faults[0].active(349) and not faults[0].active(350)
    assert not faults[0].active(299)


@pytest.mark.parametrize("spec", ["standard", "drop:ImuAccel@3.0+0.5,junk@7+0.2",
                                  "stuck:Steering@0.123456789+0.3333333"])
def test_spec_text_round_trips(spec):
    faults = parse_spec(spec)
    assert parse_spec(spec_text(faults)) == faults


@pytest.mark.parametrize(("spec", "needle"), [
    ("", "empty"),
    ("drop:ImuAccel@1+0.5,", "empty fault"),
    ("flood@1+1", "unknown kind 'flood'; allowed: drop, crc, stuck, dlc, junk, range, silence"),
    ("drop@1+1", "drop needs a target; allowed: WheelSpeedsFront"),
    ("crc:Gps@1+1", "crc has unknown target 'Gps'"),
    ("junk:ImuAccel@1+1", "its target is 'bus'"),
    ("drop:ImuAccel@1", "'drop:ImuAccel@1' is not kind[:target][=value]@start_s+duration_s"),
    ("drop:ImuAccel@-1+1", "'drop:ImuAccel@-1+1' is not"),
    ("drop:ImuAccel@1+0", "duration must be > 0"),
    ("standard,junk@1+1", "'standard' alone"),
    ("drop:ImuAccel@1+1,crc:Steering@1.5+1", "overlap"),
])
def test_bad_specs_name_the_token_and_what_is_allowed(spec, needle):
    with pytest.raises(FaultSpecError, match=None) as exc:
        parse_spec(spec)
    assert needle in str(exc.value)


@pytest.mark.parametrize("command", ["run", "hil"])
def test_cli_bad_spec_exits_2_naming_the_token(command, capsys):
    argv = [command, "--manoeuvre", "dlc-dry", "--faults", "drop:ImuAcel@6+0.5"]
    if command == "hil":
        argv += ["--json", "x.json"]
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "drop:ImuAcel@6+0.5" in err and "ImuAccel" in err


def test_cli_fault_after_the_manoeuvre_end_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["run", "--manoeuvre", "dlc-dry", "--interface", "virtual", "--faults", "junk@15+1"])
    assert exc.value.code == 2
    assert "after dlc-dry ends" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["run", "hil"])
def test_help_documents_the_grammar(command, capsys):
    with pytest.raises(SystemExit):
        cli.main([command, "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "KIND[:TARGET]@START_S+DURATION_S" in out
    for kind in KINDS:
        assert kind in out


# -- injection (pure) -----------------------------------------------------------------------------

def _played(result, faults, ks=range(90, 125), seed=0):
    """Per sample k: (clean frames, faulted frames)."""
    inj = FaultInjector.from_codec(faults, CODEC, seed=seed)
    out = {}
    for k in range(max(ks) + 1):
        clean = sample_frames(result, k, CODEC)
        bad = inj.apply(k, clean)
        if k in ks:
            out[k] = (clean, bad)
    return out, inj


def _by_id(frames):
    return {f[0]: f for f in frames}


FAULT_WINDOW = range(100, 110)          # fault @1.0+0.1


@pytest.mark.parametrize("kind", ["drop", "crc", "stuck", "dlc", "range"])
@pytest.mark.parametrize("target", ["ImuAccel", "WheelSpeedsRear"])
def test_message_faults_change_only_the_target_and_only_in_the_window(run_manoeuvre, kind, target):
    result = run_manoeuvre("dlc-dry", 0)
    played, inj = _played(result, (Fault(kind=kind, target=target, start_s=1.0, duration_s=0.1),))
    tid = ID[target]
    for k, (clean, bad) in played.items():
        c, b = dict(clean), _by_id(bad)
        for fid, data in c.items():
            if fid != tid or k not in FAULT_WINDOW:
                assert b[fid].data == data and not b[fid].is_error
        if k not in FAULT_WINDOW:
            assert len(bad) == len(clean)
            continue
        if kind == "drop":
            assert tid not in b and len(bad) == len(clean) - 1
            continue
        got = b[tid].data
        spec, reason = CODEC.check(tid, got)
        if kind == "crc":
            assert reason == "crc" and got[1:] == c[tid][1:]
        elif kind == "dlc":
            assert reason == "dlc" and len(got) < 8 and got == c[tid][:len(got)]
        elif kind == "stuck":
            assert got == dict(played[99][0])[tid] and reason == ""   # the last frame before it
        elif kind == "range":
            assert reason == "" and CODEC.counter(got) == k & 0x0F
            values = CODEC.decode(spec, got)
            assert CODEC.decode_checked(spec, got) is None                     # refused on receipt,
            mask = spec.payload_mask                                          # not as the fill:
            assert int.from_bytes(got, "little") & mask != mask               # a signal's range
            assert all(not lo <= values[n] <= hi for n, (lo, hi) in spec.ranges.items() if n in values)
    assert inj.injected == len(FAULT_WINDOW)


def test_the_receiving_side_sees_each_message_fault(run_manoeuvre):
    """Through vehcan's ingest: crc / dlc rejected, stuck repeated, drop and range never fresh."""
    result = run_manoeuvre("dlc-dry", 0)
    for kind, stat in (("crc", "rejected"), ("dlc", "rejected"), ("stuck", "repeated")):
        ingest = Ingest(CODEC)
        inj = FaultInjector.from_codec((Fault(kind=kind, target="ImuRates", start_s=1.0, duration_s=0.1),),
                                       CODEC)
        for k in range(115):
            for f in inj.apply(k, sample_frames(result, k, CODEC)):
                ingest.feed(f.frame_id, f.data, k * 0.01, is_error=f.is_error)
        assert getattr(ingest.stats, stat) == len(FAULT_WINDOW), kind


def test_stuck_at_the_first_sample_sends_nothing_and_refreezes_on_a_new_pass(run_manoeuvre):
    result = run_manoeuvre("dlc-dry", 0)
    f = Fault(kind="stuck", target="Steering", start_s=0.0, duration_s=0.05)
    inj = FaultInjector.from_codec((f,), CODEC)
    for k in range(5):
        assert ID["Steering"] not in _by_id(inj.apply(k, sample_frames(result, k, CODEC)))
    for k in range(5, 20):
        inj.apply(k, sample_frames(result, k, CODEC))
    last = dict(sample_frames(result, 19, CODEC))[ID["Steering"]]
    again = _by_id(inj.apply(0, sample_frames(result, 0, CODEC)))   # --loop: manoeuvre time restarts
    assert again[ID["Steering"]].data == last


def test_silence_sends_no_sensor_frame_but_every_truth_frame(run_manoeuvre):
    result = run_manoeuvre("dlc-dry", 0)
    played, _ = _played(result, (Fault(kind="silence", target="bus", start_s=1.0, duration_s=0.1),))
    for k, (clean, bad) in played.items():
        ids = {f.frame_id for f in bad}
        if k in FAULT_WINDOW:
            assert ids == {ID[n] for n in TRUTH_FRAMES}
            assert [f.data for f in bad] == [d for fid, d in clean if fid in ids]
        else:
            assert [(f.frame_id, f.data) for f in bad] == clean


def test_junk_floods_unknown_ids_at_2000_per_s_with_error_frames_after_the_real_frames(run_manoeuvre):
    result = run_manoeuvre("dlc-dry", 0)
    played, _ = _played(result, (Fault(kind="junk", target="bus", start_s=1.0, duration_s=0.1),))
    junk_total = errors = 0
    for k, (clean, bad) in played.items():
        assert [(f.frame_id, f.data) for f in bad[:len(clean)]] == clean
        extra = bad[len(clean):]
        if k not in FAULT_WINDOW:
            assert not extra
            continue
        data_frames = [f for f in extra if not f.is_error]
        assert len(data_frames) == JUNK_FRAMES_PER_PERIOD
        assert all(f.frame_id not in CODEC.by_id and 0 <= f.frame_id < 0x800 and len(f.data) <= 8
                   for f in data_frames)
        junk_total += len(data_frames)
        errors += len(extra) - len(data_frames)
    assert junk_total / (len(FAULT_WINDOW) * 0.01) == pytest.approx(2000.0)
    assert errors == 1                                        # one per 100 ms
    again, _ = _played(result, (Fault(kind="junk", target="bus", start_s=1.0, duration_s=0.1),))
    assert again[100][1] == played[100][1]                    # seeded: reproducible
    other, _ = _played(result, (Fault(kind="junk", target="bus", start_s=1.0, duration_s=0.1),), seed=1)
    assert other[100][1] != played[100][1]


class _ListBus:
    def __init__(self):
        self.sent = []

    def send(self, msg, timeout=None):
        self.sent.append(msg)


def test_player_puts_the_faulted_frames_on_the_bus(run_manoeuvre):
    result = run_manoeuvre("dlc-dry", 0)
    bus = _ListBus()
    faults = parse_spec("junk@0.02+0.01,drop:Steering@0.03+0.01")
    player = Player(bus, result, faults=faults)
    frames = [player.frames(k) for k in range(5)]
    n_clean = len(SENSOR_FRAMES) + len(TRUTH_FRAMES)
    assert [len(f) for f in frames] == [n_clean, n_clean, n_clean + JUNK_FRAMES_PER_PERIOD + 1,
                                        n_clean - 1, n_clean]
    assert frames[2][-1][2] is True                            # the error frame
    assert ID["Steering"] not in {fid for fid, _, _ in frames[3]}
    player.stop()
    player.run()                                               # stopped: sends nothing
    assert bus.sent == []


# -- scoring (pure, synthetic recordings) ----------------------------------------------------------

T0 = 1000.0                    # arrival time of sample 0's truth frames at the recorder
EST_BITS = {"EstFx": [b for b in OUTPUTS if b.startswith("Fx_")],
            "EstFy": [b for b in OUTPUTS if b.startswith("Fy_")],
            "EstFz": [b for b in OUTPUTS if b.startswith("Fz_")],
            "EstSlip": [b for b in OUTPUTS if b.startswith("Slip_")],
            "EstBody": ["Roll_Valid", "Pitch_Valid"],
            "EstMassVelocity": ["Mass_Valid", "Vx_Valid", "VxBaseline_Valid"]}
INPUTS = tuple(TABLE)
MODS = ("LongForce", "RollPitch", "VertForce", "LatForce", "Mass", "Slip", "Velocity")


def _recording(seconds, *, bits, status):
    """A synthetic vehcan: one tick every 10 ms at T0 + 4 ms + k*10 ms, estimate frames then the
    status frame. ``bits(t)`` -> set of validity bits that are 0 at daemon time t (s since sample
    0); ``status(t)`` -> dict of status overrides (In_*_Ok, RxJunk, Mod_*_Ok)."""
    truth_time = {k: T0 + k * 0.01 for k in range(int(seconds * 100) + 1)}
    log = []
    for k in range(int(seconds * 100)):
        t = k * 0.01 + 0.004
        off = bits(t)
        for name, names in EST_BITS.items():
            log.append((T0 + t, name, {b: 0.0 if b in off else 1.0 for b in names}))
        st = {f"In_{m}_Ok": 1.0 for m in INPUTS} | {f"Mod_{m}_Ok": 1.0 for m in MODS} | {"RxJunk": 0.0}
        st.update(status(t))
        log.append((T0 + t + 0.0001, "VehcanStatus", st))
    return log, truth_time


def _good_daemon(fault, *, detect_s=0.02, recover_s=0.05, leave_valid=(), never_recover=False,
                 drop_kept=()):
    inv = set(TABLE[fault.target].invalid) - set(leave_valid) if fault.target in TABLE else set(OUTPUTS)
    if fault.kind == "junk":
        inv = set()

    def in_fault(t):
        return fault.start_s + detect_s <= t < (math.inf if never_recover else fault.end_s + recover_s)

    def bits(t):
        off = inv if in_fault(t) else set()
        return off | (set(drop_kept) if fault.start_s <= t < fault.end_s else set())

    def status(t):
        if not in_fault(t):
            return {}
        if fault.kind == "junk":
            return {"RxJunk": 1.0}
        if fault.kind == "silence":
            return {f"In_{m}_Ok": 0.0 for m in INPUTS}
        return {f"In_{fault.target}_Ok": 0.0}
    return bits, status


DROP = Fault(kind="drop", target="ImuAccel", start_s=1.0, duration_s=0.3)


def test_scores_a_daemon_that_detects_flags_and_recovers():
    log, tt = _recording(3.0, **dict(zip(("bits", "status"), _good_daemon(DROP))))
    (s,) = fault_scores((DROP,), log, tt)
    assert s["name"] == "drop:ImuAccel@1+0.3" and s["kind"] == "drop" and s["target"] == "ImuAccel"
    assert (s["start_s"], s["end_s"]) == (1.0, 1.3)
    # first tick at or after 1.02 s is at 1.024 s (+0.1 ms for the status frame)
    assert s["detected_ms"] == pytest.approx(24.1, abs=0.05)
    assert s["recovered_ms"] == pytest.approx(54.1, abs=0.05)
    assert s["outputs_flagged"] is True and s["outputs_kept"] is True
    assert s["unflagged"] == [] and s["unflagged_ms"] is None and s["not_kept"] == []


def test_an_output_left_valid_is_named_and_fails_flagged():
    bits, status = _good_daemon(DROP, leave_valid=("Fy_FL_Valid",))
    (s,) = fault_scores((DROP,), *_recording(3.0, bits=bits, status=status))
    assert s["outputs_flagged"] is False and s["unflagged"] == ["Fy_FL_Valid"]
    assert s["unflagged_ms"] == pytest.approx([34.0, 294.0], abs=0.05)   # ticks after detection
    assert s["detected_ms"] is not None


def test_a_kept_output_lost_fails_kept_only():
    kept = TABLE["ImuAccel"].kept[0]
    bits, status = _good_daemon(DROP, drop_kept=(kept,))
    (s,) = fault_scores((DROP,), *_recording(3.0, bits=bits, status=status))
    assert s["outputs_kept"] is False and s["not_kept"] == [kept] and s["outputs_flagged"] is True


def test_undetected_and_unrecovered_are_null():
    log, tt = _recording(3.0, bits=lambda t: set(), status=lambda t: {})
    (s,) = fault_scores((DROP,), log, tt)
    assert s["detected_ms"] is None and s["outputs_flagged"] is False
    assert s["recovered_ms"] == pytest.approx(0.0, abs=10.0)        # never unhealthy: healthy at once
    bits, status = _good_daemon(DROP, never_recover=True)
    (s,) = fault_scores((DROP,), *_recording(3.0, bits=bits, status=status))
    assert s["detected_ms"] is not None and s["recovered_ms"] is None


def test_detection_only_after_the_fault_ended_is_not_flagged():
    bits, status = _good_daemon(DROP, detect_s=0.35, recover_s=0.4)
    (s,) = fault_scores((DROP,), *_recording(3.0, bits=bits, status=status))
    assert s["detected_ms"] == pytest.approx(354.1, abs=0.05)
    assert s["outputs_flagged"] is False


def test_recovery_needs_the_modules_back_and_stops_at_the_next_fault():
    bits, status0 = _good_daemon(DROP, recover_s=0.05)

    def status(t):                           # LatForce module stays down long after the fault
        st = status0(t)
        if 1.0 <= t < 2.0:
            st["Mod_LatForce_Ok"] = 0.0
        return st
    (s,) = fault_scores((DROP,), *_recording(3.0, bits=bits, status=status))
    assert s["recovered_ms"] == pytest.approx(2004.1 - 1300.0, abs=0.05)
    nxt = Fault(kind="junk", target="bus", start_s=1.8, duration_s=0.1)
    s, _ = fault_scores((DROP, nxt), *_recording(3.0, bits=bits, status=status))
    assert s["recovered_ms"] is None


def test_silence_needs_every_input_down_and_junk_needs_rxjunk():
    sil = Fault(kind="silence", target="bus", start_s=1.0, duration_s=0.3)
    bits, status = _good_daemon(sil)
    (s,) = fault_scores((sil,), *_recording(3.0, bits=bits, status=status))
    assert s["detected_ms"] == pytest.approx(24.1, abs=0.05) and s["outputs_flagged"] is True
    partial = lambda t: {"In_ImuAccel_Ok": 0.0} if 1.0 <= t < 1.3 else {}
    (s,) = fault_scores((sil,), *_recording(3.0, bits=bits, status=partial))
    assert s["detected_ms"] is None
    junk = Fault(kind="junk", target="bus", start_s=1.0, duration_s=0.3)
    bits, status = _good_daemon(junk, detect_s=0.01, recover_s=0.01)
    (s,) = fault_scores((junk,), *_recording(3.0, bits=bits, status=status))
    assert s["detected_ms"] == pytest.approx(14.1, abs=0.05)
    assert s["outputs_flagged"] is True and s["outputs_kept"] is True
    assert s["recovered_ms"] == pytest.approx(14.1, abs=0.05)


def test_a_missing_truth_sample_is_placed_by_its_neighbours():
    log, tt = _recording(3.0, **dict(zip(("bits", "status"), _good_daemon(DROP))))
    del tt[100]
    (s,) = fault_scores((DROP,), log, tt)
    assert s["detected_ms"] == pytest.approx(24.1, abs=0.05)


def test_nonfinite_outputs_counts_nan_and_valid_nan_twice():
    assert _nonfinite({"Fx_FL": 1.0, "Fx_FL_Valid": 1.0}) == 0
    assert _nonfinite({"Fx_FL": math.nan, "Fx_FL_Valid": 0.0}) == 1
    assert _nonfinite({"Fx_FL": math.inf, "Fx_FL_Valid": 1.0, "Mass": math.nan}) == 3
    assert Recorder().nonfinite_outputs == 0


def test_hil_json_moves_fault_results_to_the_top_and_aggregates():
    from sim_ecu.hil import _fault_summary

    row = {"nrms_percent": {}, "faults": [{"name": "a"}], "daemon_alive": True, "nonfinite_outputs": 2}
    row2 = {"nrms_percent": {}, "faults": [{"name": "b"}], "daemon_alive": False, "nonfinite_outputs": 1}
    doc = {"manoeuvres": {"m1": row, "m2": row2}}
    _fault_summary(doc, STANDARD)
    assert doc["fault_spec"] == "standard"
    assert doc["faults"] == [{"manoeuvre": "m1", "name": "a"}, {"manoeuvre": "m2", "name": "b"}]
    assert doc["daemon_alive"] is False and doc["nonfinite_outputs"] == 3
    assert set(row) == {"nrms_percent", "nrms_note"}
