"""Frames that pass E2E but lie (`sim_ecu.lies`): every kind keeps a valid CRC and a running alive
counter, changes only its target's payload as its table says, and only inside its window; the
grammar takes a value where a kind needs one; lies on different messages may overlap."""
from __future__ import annotations

import pytest

from sim_ecu.car_bus import car_schedule_check
from sim_ecu.cars import load_car
from sim_ecu.ecu import sample_frames
from sim_ecu.faults import Fault, FaultInjector, FaultSpecError, parse_spec, spec_text
from sim_ecu.lies import LIE_KINDS
from vehcan.can.codec import Codec

CODEC = Codec()
ID = {name: spec.frame_id for name, spec in CODEC.by_name.items()}
WINDOW = range(100, 110)                 # @1.0+0.1


def _frames(result, faults, ks=range(95, 115)):
    inj = FaultInjector.from_codec(parse_spec(faults), CODEC, seed=3)
    out = {}
    for k in range(max(ks) + 1):
        clean = dict(sample_frames(result, k, CODEC, truth=False))
        bad = {f.frame_id: f.data for f in inj.apply(k, list(clean.items()))}
        if k in ks:
            out[k] = (clean, bad)
    return out


def _values(name, data):
    spec, reason = CODEC.check(ID[name], data)
    assert reason == "", "a lie passes the E2E check"
    return CODEC.decode(spec, data)


@pytest.mark.parametrize("kind", LIE_KINDS)
def test_every_lie_passes_e2e_and_touches_only_its_target_inside_its_window(run_manoeuvre, kind):
    value = {"step": "=5", "scale": "=1.3", "set": "=100"}.get(kind, "")
    played = _frames(run_manoeuvre("dlc-dry", 0), f"{kind}:WheelSpeedsRear{value}@1.0+0.1")
    target = ID["WheelSpeedsRear"]
    spec = CODEC.by_name["WheelSpeedsRear"]
    for k, (clean, bad) in played.items():
        for fid, data in clean.items():
            if fid != target or k not in WINDOW:
                assert bad[fid] == data
        if k not in WINDOW:
            continue
        got = bad[target]
        assert CODEC.counter(got) == k & 0x0F, "the alive counter runs on"
        lied, truth = _values("WheelSpeedsRear", got), _values("WheelSpeedsRear", clean[target])
        if kind == "freeze":
            assert got[2:] == played[99][1][target][2:]          # the payload of the last good frame
        elif kind == "zero":
            assert int.from_bytes(got, "little") & spec.payload_mask == 0
        elif kind == "ones":
            assert int.from_bytes(got, "little") & spec.payload_mask == spec.payload_mask
        elif kind == "random":
            assert all(lo <= lied[n] <= hi for n, (lo, hi) in spec.ranges.items() if n in lied)
            assert lied != truth
        elif kind == "step":
            assert all(lied[n] == pytest.approx(truth[n] + 5.0, abs=0.011) for n in lied)
        elif kind == "scale":
            assert all(lied[n] == pytest.approx(truth[n] * 1.3, abs=0.011) for n in lied)
        else:
            assert all(v == pytest.approx(100.0) for v in lied.values())


def test_values_stay_inside_the_dbc_range():
    """A set beyond the range is clamped to its end: nothing the range check could catch."""
    spec = CODEC.by_name["MotorTorques"]
    inj = FaultInjector.from_codec(parse_spec("set:MotorTorques=1e6@0+1"), CODEC)
    frame = CODEC.encode("MotorTorques", dict.fromkeys(spec.signals, 10.0), 0)
    (out,) = inj.apply(0, [(ID["MotorTorques"], frame)])
    assert CODEC.decode_checked(spec, out.data) == [spec.ranges[n][1] for n in spec.signals]


def test_the_grammar_takes_values_and_lets_lies_on_different_messages_overlap():
    faults = parse_spec("set:MotorTorques=1000@6+2,set:WheelSpeedsFront=0@6+2,scale:ImuAccel=-1.5e0@7+1")
    assert [f.value for f in faults] == [1000.0, 0.0, -1.5]
    assert parse_spec(spec_text(faults)) == faults
    assert faults[0].name == "set:MotorTorques=1000@6+2"
    for bad, needle in (("set:MotorTorques@6+2", "needs a value"),
                        ("random:ImuAccel=3@6+2", "takes no value"),
                        ("random:ImuAccel@6+2,freeze:ImuAccel@7+2", "overlap"),
                        ("random:ImuAccel@6+2,drop:ImuRates@7+2", "overlap")):
        with pytest.raises(FaultSpecError, match=needle):
            parse_spec(bad)


def test_a_cars_bus_refuses_a_lie_with_what_it_can_carry():
    smap = load_car("vw_egolf").signal_map()
    with pytest.raises(FaultSpecError, match="no form on a car's bus.*drop, crc"):
        car_schedule_check((Fault(kind="random", target="ESP_02", start_s=1, duration_s=1),), smap)


def test_an_injector_without_the_codec_refuses_lies():
    with pytest.raises(FaultSpecError, match="from_codec"):
        FaultInjector(parse_spec("zero:ImuAccel@1+1"), {}, {}, {})
