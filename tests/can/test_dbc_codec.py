"""The bus contract: the DBC, the codec round trip for every message, and E2E protection."""
import subprocess
import sys
from pathlib import Path

import cantools
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vehcan.can.codec import DEFAULT_DBC, Codec, CodecError
from vehcan.can.e2e import crc8_j1850, frame_crc, protect
from vehcan.can.health import TIMEOUT_PERIODS, MessageHealth

ROOT = Path(__file__).resolve().parents[2]
CODEC = Codec()


def test_committed_dbc_matches_its_table_and_loads_strict():
    res = subprocess.run([sys.executable, str(ROOT / "dbc" / "make_dbc.py"), "--check"])
    assert res.returncode == 0, "dbc/vehcan.dbc differs from dbc/make_dbc.py: regenerate it"
    db = cantools.database.load_file(str(DEFAULT_DBC), strict=True)
    assert len(db.messages) == 21
    data_ids = set()
    for m in db.messages:
        assert m.cycle_time == 10 and m.length == 8 and m.senders
        names = [s.name for s in m.signals]
        assert names[:2] == [f"{m.name}_CRC", f"{m.name}_Counter"]
        for s in m.signals:
            assert s.comment, (m.name, s.name)
            if s.scale != 1.0:
                assert s.unit is not None, (m.name, s.name)
        data_ids.add(CODEC.by_name[m.name].data_id)
    assert len(data_ids) == 21


def test_crc_is_sae_j1850():
    assert crc8_j1850(b"123456789") == 0x4B
    assert crc8_j1850(b"") == 0x00


def _value(rng, spec, name):
    lo, hi = spec.ranges[name]
    return float(rng.uniform(lo, hi))


@pytest.mark.parametrize("name", sorted(CODEC.by_name))
def test_round_trip_every_message_within_one_resolution_step(name):
    spec = CODEC.by_name[name]
    msg = CODEC.db.get_message_by_name(name)
    rng = np.random.default_rng(hash(name) % 2**32)
    for counter in range(20):
        values = {s: _value(rng, spec, s) for s in spec.signals}
        for s in msg.signals:
            if s.length == 1:
                values[s.name] = float(rng.integers(0, 2))
        data = CODEC.encode(name, values, counter)
        checked, reason = CODEC.check(spec.frame_id, data)
        assert reason == "" and checked is spec
        assert CODEC.counter(data) == counter % 16
        out = CODEC.decode(spec, data)
        reference = msg.decode(data, decode_choices=False, scaling=True)   # cantools, generic
        for s in msg.signals:
            if s.name in values:
                assert abs(out[s.name] - values[s.name]) <= s.scale * 0.5 + 1e-9, s.name
                assert out[s.name] == pytest.approx(float(reference[s.name]), abs=1e-12), s.name


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(sorted(CODEC.by_name)), st.integers(0, 7), st.integers(0, 7),
       st.integers(0, 15))
def test_any_single_bit_error_is_caught(name, byte, bit, counter):
    spec = CODEC.by_name[name]
    values = {s: 0.5 * sum(spec.ranges[s]) for s in spec.signals}
    data = bytearray(CODEC.encode(name, values, counter))
    data[byte] ^= 1 << bit
    assert CODEC.check(spec.frame_id, bytes(data))[1] == "crc"


def test_wrong_id_and_short_dlc_are_rejected():
    spec = CODEC.by_name["ImuAccel"]
    data = CODEC.encode("ImuAccel", {"AccelX": 0.1, "AccelY": 0.0, "AccelZ": 9.81}, 3)
    # the same bytes under another message's ID fail that message's data ID
    assert CODEC.check(CODEC.by_name["ImuRates"].frame_id, data)[1] == "crc"
    assert CODEC.check(spec.frame_id, data[:7])[1] == "dlc"
    assert CODEC.check(0x7FF, data) == (None, "unknown id")
    assert frame_crc(data, spec.data_id) == data[0]


def test_out_of_range_value_is_an_error_not_a_silent_clip():
    with pytest.raises(CodecError, match="AccelX"):
        CODEC.encode("ImuAccel", {"AccelX": 99.0, "AccelY": 0.0, "AccelZ": 9.81}, 0)


def test_health_counter_repeat_skip_and_timeout():
    h = MessageHealth(period_s=0.01)
    assert not h.ok(0.0)                       # never seen
    t = 0.0
    for counter in range(5):
        assert h.accept(counter, t)
        t += 0.01
    assert h.ok(t)
    assert not h.accept(4, t)                  # repeated frame: rejected, flagged
    assert not h.ok(t) and h.counter_errors == 1
    assert h.accept(5, t)
    assert not h.ok(t)                         # one good frame is not enough
    assert h.accept(6, t + 0.01)
    assert h.accept(7, t + 0.02) and h.ok(t + 0.02)
    assert h.accept(9, t + 0.03)               # skipped one
    assert not h.ok(t + 0.03) and h.counter_errors == 2
    h.accept(10, t + 0.04)
    h.accept(11, t + 0.05)
    assert h.ok(t + 0.05)
    assert not h.ok(t + 0.05 + TIMEOUT_PERIODS * 0.01 + 0.001)    # silence: timeout
    h.reject("crc")
    h.reject("dlc")
    assert (h.crc_errors, h.dlc_errors) == (1, 1)


def _plain(spec, data):
    """Physical values in signal order, as decode gives them."""
    values = CODEC.decode(spec, data)
    return [values[n] for n in spec.signals]


def test_decode_checked_refuses_out_of_range_and_not_available_codes():
    spec = CODEC.by_name["ImuAccel"]
    good = CODEC.encode("ImuAccel", {"AccelX": -0.005, "AccelY": 0.0, "AccelZ": 9.81}, 1)
    assert CODEC.decode_checked(spec, good) == _plain(spec, good)    # -1 LSB is a real value
    # AccelX at its most negative raw code (-40.96 m/s^2): outside the DBC range of +-40
    raw = int.from_bytes(good, "little")
    start = next(s for s in spec.layout if s[0] == "AccelX")[1]
    raw = raw & ~(((1 << 14) - 1) << start) | (1 << 13) << start
    bad = bytes(protect(bytearray(raw.to_bytes(8, "little")), spec.data_id, 1))
    assert CODEC.check(spec.frame_id, bad)[1] == ""
    assert CODEC.decode(spec, bad)["AccelX"] == pytest.approx(-40.96)
    assert CODEC.decode_checked(spec, bad) is None
    # every payload bit set is no 'not available' fill: -1 LSB in each field, three readings
    fill = bytes(protect(bytearray([0, 0xF1] + [0xFF] * 6), spec.data_id, 1))
    assert CODEC.decode_checked(spec, fill) == pytest.approx([-0.005] * 3)


def test_decode_checked_equals_decode_where_the_values_are_plausible():
    """On random payloads: None exactly when a rule holds (checked here from the DBC's own signal
    definitions via cantools), else the generic decode's values."""
    db = cantools.database.load_file(str(DEFAULT_DBC), strict=True)
    rng = np.random.default_rng(5)
    for spec in CODEC.by_id.values():
        msg = db.get_message_by_name(spec.name)
        sigs = [s for s in msg.signals if s.name in spec.signals]
        for _ in range(300):
            data = bytes(protect(bytearray(rng.integers(0, 256, 8, dtype=np.uint8).tobytes()),
                                 spec.data_id, 0))
            raw = msg.decode(data, decode_choices=False, scaling=False)
            phys = msg.decode(data, decode_choices=False)
            declared = {s.name: [r for r, n in (s.choices or {}).items()
                                 if str(n) == "NotAvailable"] for s in sigs}
            bad = any(raw[s.name] in declared[s.name]
                      or not s.minimum <= phys[s.name] <= s.maximum for s in sigs)
            got = CODEC.decode_checked(spec, data)
            if bad:
                assert got is None
            else:
                assert got == pytest.approx([phys[n] for n in spec.signals], abs=1e-9)
