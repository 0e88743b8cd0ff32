"""A mapped signal's plausibility range: the DBC's, or the map's own ``range``.

A reading outside its range is stored as missing (`vehcan.can.mapped_ingest`) and counted per
signal. The DBC's ``[min|max]`` is the default, but catalogue DBCs carry placeholders: opendbc's
Toyota gives yaw rate and accelerations ``[0|65535]`` on fields that decode below zero, so half
the readings would be dropped. An input's table can therefore set its own range, in the signal's
physical DBC units (before the map's sign bit, scale, unit and offset), or drop the DBC's::

    [inputs.yaw_rate]
    signal = "KINEMATICS.YAW_RATE"
    unit = "deg/s"
    range = [-150, 150]          # or range = "none": only finite values are required

`range_warnings` finds the likely placeholders for ``check-config`` (docs/cars.md, "Your own
car"): a DBC range that reaches past the field's decodable values on one side and cuts them off
on the other.
"""
from __future__ import annotations

import math

from ..config import ConfigError

NO_RANGE = (-math.inf, math.inf)


def map_range(value: object, key: str) -> tuple[float, float]:
    """The ``range`` key of an input's table: ``[min, max]`` (finite, min < max) or ``"none"``
    (`NO_RANGE`); anything else is one ConfigError line naming the key."""
    if value == "none":
        return NO_RANGE
    if (isinstance(value, list) and len(value) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        lo, hi = float(value[0]), float(value[1])
        if math.isfinite(lo) and math.isfinite(hi) and lo < hi:
            return lo, hi
    raise ConfigError(f"{key} range = {value!r}: give [min, max] (two finite numbers, min < max, "
                      "in the signal's DBC units) or \"none\" (no range check)")


def dbc_range(sig) -> tuple[float, float]:
    """The DBC's ``[min|max]`` of a cantools signal (an unset side: unbounded)."""
    return (-math.inf if sig.minimum is None else float(sig.minimum),
            math.inf if sig.maximum is None else float(sig.maximum))


def decodable(sig) -> tuple[float, float]:
    """The physical interval the raw field can decode to: every code of ``length`` bits,
    two's complement when ``is_signed``, times ``scale`` plus ``offset``."""
    if sig.is_signed:
        raw_lo, raw_hi = -(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1
    else:
        raw_lo, raw_hi = 0, (1 << sig.length) - 1
    a, b = sig.scale * raw_lo + sig.offset, sig.scale * raw_hi + sig.offset
    return min(a, b), max(a, b)


def placeholder(sig) -> bool:
    """Whether the DBC range is shifted against the field: beyond its decodable values on one
    side (no code reaches it) while cutting them off on the other, by more than a step each."""
    lo, hi = dbc_range(sig)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return False
    d_lo, d_hi = decodable(sig)
    step = abs(sig.scale) * 1.5
    return (lo > d_lo + step and hi > d_hi + step) or (lo < d_lo - step and hi < d_hi - step)


def range_warnings(signal_map, where: str = "[inputs]") -> list[str]:
    """``check-config``'s warnings: each mapped input without its own ``range`` whose DBC range
    is a likely `placeholder`, with the ``range`` to write."""
    out = []
    db = signal_map.database
    for i in signal_map.inputs:
        if i.range is not None:
            continue
        sig = db.get_message_by_name(i.message).get_signal_by_name(i.signal)
        if not placeholder(sig):
            continue
        lo, hi = dbc_range(sig)
        d_lo, d_hi = decodable(sig)
        cut = f"below {lo:g}" if lo > d_lo else f"above {hi:g}"
        key = f"{where[:-1]}.{i.name}]" if where.endswith("]") else f"{where}.{i.name}"
        unit = f" {sig.unit}" if sig.unit else ""
        out.append(f"{key}: the DBC's range [{lo:g}|{hi:g}] of {i.message}.{i.signal} looks like "
                   f"a placeholder: the field decodes to [{d_lo:g}, {d_hi:g}]{unit}, so every "
                   f"reading {cut} would be rejected; give the input its own range = "
                   f"[{d_lo:g}, {d_hi:g}] (or narrower) or range = \"none\"")
    return out


def rejection_line(counts: dict[str, tuple[int, int]]) -> str | None:
    """'out of range (rejected): MSG.SIG 5412 of 6000, ...' for the signals with rejections
    (``counts``: signal -> (rejected, readings)); None when there are none."""
    shown = [f"{name} {bad} of {total}" for name, (bad, total) in sorted(counts.items()) if bad]
    return "out of range (rejected): " + ", ".join(shown) if shown else None
