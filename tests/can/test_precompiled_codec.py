"""The precompiled encoder gives cantools' bytes and cantools' strict errors (issue 6: speed only)."""
import math

import numpy as np
import pytest

from vehcan.bench import ReferenceCodec
from vehcan.can.codec import Codec, CodecError


@pytest.fixture(scope="module")
def codecs():
    return Codec(), ReferenceCodec()


def _values(spec, rng, where: str) -> dict[str, float]:
    out = {}
    for name in spec.signals:
        lo, hi = spec.ranges[name]
        if where == "random":
            out[name] = float(rng.uniform(lo, hi))
        else:
            out[name] = float(lo if where == "min" else hi)
    return out


@pytest.mark.parametrize("where", ["random", "min", "max"])
def test_encode_matches_cantools_for_every_message(codecs, where):
    fast, plain = codecs
    assert all(spec.encoder for spec in fast.by_name.values())     # every message is precompiled
    rng = np.random.default_rng(6)
    for spec in fast.by_name.values():
        for k in range(30 if where == "random" else 1):
            values = _values(spec, rng, where)
            assert fast.encode(spec.name, values, k & 0x0F) == plain.encode(spec.name, values, k & 0x0F)


def test_decode_of_the_reference_equals_the_precompiled(codecs):
    fast, plain = codecs
    rng = np.random.default_rng(7)
    for spec in fast.by_name.values():
        data = fast.encode(spec.name, _values(spec, rng, "random"), 3)
        a, b = fast.decode(spec, data), plain.decode(spec, data)
        assert a.keys() == b.keys()
        assert all(math.isclose(a[k], b[k], rel_tol=1e-12, abs_tol=1e-12) for k in a)


def test_encode_rejects_what_cantools_strict_rejects(codecs):
    fast, plain = codecs
    spec = fast.by_name["EstFx"]
    good = _values(spec, np.random.default_rng(1), "random")
    name = next(n for n in spec.signals if not n.endswith("_Valid"))
    lo, hi = spec.ranges[name]
    for bad in ({**good, name: hi + (hi - lo)}, {**good, name: math.nan},
                {k: v for k, v in good.items() if k != name}, {**good, "NoSuchSignal": 1.0}):
        for codec in (fast, plain):
            with pytest.raises(CodecError):
                codec.encode("EstFx", bad, 0)
    with pytest.raises(CodecError):
        fast.encode("NoSuchMessage", good, 0)


def test_clamp_sets_out_of_range_values_to_the_range_end(codecs):
    fast, plain = codecs
    spec = fast.by_name["EstFz"]
    values = _values(spec, np.random.default_rng(2), "random")
    name = next(n for n in spec.signals if not n.endswith("_Valid"))
    lo, hi = spec.ranges[name]
    for outside, end in ((hi + 1e5, hi), (lo - 1e5, lo)):
        clamped = fast.encode("EstFz", {**values, name: outside}, 5, clamp=True)
        assert clamped == plain.encode("EstFz", {**values, name: end}, 5)
        assert clamped == plain.encode("EstFz", {**values, name: outside}, 5, clamp=True)
    with pytest.raises(CodecError):
        fast.encode("EstFz", {**values, name: math.nan}, 5, clamp=True)
