"""Precompiled codec for the vehcan DBC: messages by ID and name, E2E applied and checked.

The DBC is parsed once (cantools, strict); each message's data ID comes from its comment
("E2E data ID 0x....", written by dbc/make_dbc.py). Encoding takes physical values (SI, the DBC's
units) and clips nothing silently: a value outside a signal's DBC range raises ``CodecError`` in
``encode``; the daemon clamps and flags before it calls encode.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import cantools

from ..errors import VehcanError
from .e2e import counter_of, crc_ok, protect

from ..data import DBC as DEFAULT_DBC   # dbc/vehcan.dbc, shipped inside the package (vehcan/data/)
#: SocketCAN's flag for a 29-bit identifier (``CAN_EFF_FLAG``). vehcan keys a frame by its
#: identifier with this bit set when the frame is extended (`frame_key`), so that an extended
#: frame 0x100 is never taken for the standard frame 0x100 of the DBC.
EFF_FLAG = 0x80000000
_DATA_ID = re.compile(r"E2E data ID 0x([0-9A-Fa-f]{4})")


class CodecError(VehcanError):
    """A DBC that cannot be used, or a value that cannot be encoded."""


def frame_key(frame_id: int, is_extended: bool) -> int:
    """The key vehcan looks a received frame up by: the identifier, with `EFF_FLAG` set for a
    29-bit (extended) one. A DBC message matches only frames of its own format."""
    return frame_id | EFF_FLAG if is_extended else frame_id


@dataclass(frozen=True)
class MessageSpec:
    name: str
    frame_id: int
    data_id: int
    length: int
    cycle_s: float
    signals: tuple[str, ...]          # payload signals (without _CRC / _Counter)
    ranges: dict                      # name -> (min, max) physical
    layout: tuple = ()                # (name, start bit, length, signed, scale, offset) per payload signal
    limits: tuple = ()                # (name, start bit, length, 'not available' field bits or -1,
                                      # min, max) per payload signal
    payload_mask: int = 0             # every payload signal's bits set
    encoder: tuple = ()               # (name, start, mask, kind, offset, scale, to_raw, lo, hi, DBC min,
                                      # DBC max, raw lo, raw hi) per payload signal (`_encoder`);
                                      # empty: encode with cantools' generic path
    signal_set: frozenset = frozenset()   # the payload signals, for the strict key check
    checked: tuple = ()               # (layout, limits) per payload signal, for `decode_checked`
    is_extended: bool = False         # a 29-bit identifier in the DBC

    @property
    def key(self) -> int:
        """`frame_key` of this message's frames."""
        return frame_key(self.frame_id, self.is_extended)


_IDENTITY, _LINEAR, _OTHER = 0, 1, 2    # how a signal's physical value becomes its raw code

#: value-table names that declare a signal's 'not available' code (case-insensitive): vehcan's
#: own DBC uses NotAvailable; SNA ('signal not available') is the common OEM spelling
NOT_AVAILABLE_NAMES = frozenset({"notavailable", "not available", "sna"})


def not_available_field(signal) -> int:
    """The raw field bits (unsigned, as they sit in the frame) of the signal's declared 'not
    available' code, or -1 if its DBC declares none (then every code is a reading)."""
    for raw, name in (signal.choices or {}).items():
        if str(name).strip().lower() in NOT_AVAILABLE_NAMES:
            return int(raw) & ((1 << signal.length) - 1)
    return -1


def _encoder(m, payload: tuple[str, ...]) -> tuple:
    """The precompiled encoder of one message, or () where the generic path is needed (float
    signals, multiplexing: none in vehcan's DBC, but a user's DBC may have them). Per signal: the
    cantools conversion's own arithmetic, inlined for its identity and linear kinds (``round(v)``,
    ``round((v - offset) / scale)``), its method otherwise (a signal with a value table, e.g. a
    'not available' code: only numbers are encoded here)."""
    from cantools.database.conversion import IdentityConversion, LinearConversion

    if m.is_multiplexed() or m.is_container:
        return ()
    out = []
    for s in m.signals:
        if s.name not in payload:
            continue
        conv = s.conversion
        if s.byte_order != "little_endian" or conv.is_float:
            return ()
        kind = (_IDENTITY if type(conv) is IdentityConversion
                else _LINEAR if type(conv) is LinearConversion else _OTHER)
        tol = abs(conv.scale) * 1e-6
        lo = -math.inf if s.minimum is None else s.minimum - tol       # cantools' strict check
        hi = math.inf if s.maximum is None else s.maximum + tol
        mask = (1 << s.length) - 1
        raw_lo, raw_hi = (-(1 << (s.length - 1)), (1 << (s.length - 1)) - 1) if s.is_signed \
            else (0, mask)
        out.append((s.name, s.start, mask, kind, conv.offset, conv.scale,
                    conv.numeric_scaled_to_raw, lo, hi,
                    -math.inf if s.minimum is None else s.minimum,
                    math.inf if s.maximum is None else s.maximum, raw_lo, raw_hi))
    return tuple(out)


def data_id_of(message) -> int:
    """The E2E data ID a cantools message declares in its comment ('E2E data ID 0x....',
    dbc/E2E.md); KeyError if it declares none."""
    match = _DATA_ID.search(message.comment or "")
    if not match:
        raise KeyError(message.name)
    return int(match.group(1), 16)


class Codec:
    def __init__(self, path: Path | str = DEFAULT_DBC) -> None:
        try:
            self.db = cantools.database.load_file(str(path), strict=True)
        except FileNotFoundError:
            raise CodecError(f"{path}: no such DBC file") from None
        except Exception as exc:  # cantools raises several types for a malformed file
            raise CodecError(f"{path}: cannot load the DBC ({exc})") from None
        self.by_id: dict[int, MessageSpec] = {}      # by `frame_key`
        self.by_name: dict[str, MessageSpec] = {}
        self._msg = {}
        for m in self.db.messages:
            match = _DATA_ID.search(m.comment or "")
            if not match:
                raise CodecError(f"{path}: message {m.name} has no 'E2E data ID 0x....' in its comment")
            payload = tuple(s.name for s in m.signals
                            if not s.name.endswith(("_CRC", "_Counter")))
            layout = []
            limits = []
            payload_mask = 0
            for s in m.signals:
                if s.name in payload:
                    if s.byte_order != "little_endian":
                        raise CodecError(f"{path}: {m.name}.{s.name} is big-endian; the precompiled "
                                         "decoder handles little-endian signals only")
                    layout.append((s.name, s.start, s.length, s.is_signed, float(s.scale),
                                   float(s.offset)))
                    lo = -math.inf if s.minimum is None else float(s.minimum)
                    hi = math.inf if s.maximum is None else float(s.maximum)
                    # 'not available' only where the DBC declares it (a value table entry)
                    limits.append((s.name, s.start, s.length, not_available_field(s), lo, hi))
                    payload_mask |= ((1 << s.length) - 1) << s.start
            spec = MessageSpec(name=m.name, frame_id=m.frame_id, data_id=int(match.group(1), 16),
                               length=m.length, cycle_s=(m.cycle_time or 10) / 1000.0,
                               signals=payload,
                               ranges={s.name: (s.minimum, s.maximum) for s in m.signals},
                               layout=tuple(layout), limits=tuple(limits),
                               payload_mask=payload_mask, encoder=_encoder(m, payload),
                               signal_set=frozenset(payload),
                               checked=tuple(zip(layout, limits)),
                               is_extended=bool(m.is_extended_frame))
            self.by_id[spec.key] = spec
            self.by_name[m.name] = spec
            self._msg[m.name] = m

    def encode(self, name: str, values: dict[str, float], counter: int, *,
               clamp: bool = False) -> bytes:
        """Physical values -> 8 protected bytes. Every payload signal must be given, none other.
        A value outside its DBC range raises `CodecError`, or with ``clamp`` is set to the range's
        end (NaN raises either way).

        Precompiled from the DBC (~0.5 us a signal against ~3 us for cantools' ``Message.encode``
        with strict checks): each signal's value is range-checked as cantools' strict mode does
        (DBC min/max with its 1e-6 LSB tolerance), turned into its raw code by its cantools
        conversion's arithmetic (the same rounding), and or-ed into one little-endian integer.
        The bytes equal cantools' (tested for every message)."""
        spec = self.by_name.get(name)
        if spec is None:
            raise CodecError(f"unknown message {name!r}")
        if spec.encoder:
            if values.keys() != spec.signal_set:
                raise CodecError(f"{name}: signals {sorted(spec.signal_set ^ set(values))} are "
                                 "missing or unknown")
            raw_all = 0
            try:
                for (sig, start, mask, kind, offset, scale, to_raw, lo, hi, lo_dbc, hi_dbc,
                     raw_lo, raw_hi) in spec.encoder:
                    value = values[sig]
                    if clamp:
                        if value < lo_dbc:
                            value = lo_dbc
                        elif value > hi_dbc:
                            value = hi_dbc
                    elif value < lo or value > hi:
                        raise ValueError(f"{sig} = {value} is outside its DBC range")
                    if kind == _LINEAR:
                        raw = round((value - offset) / scale)
                    elif kind == _IDENTITY:
                        raw = round(value)
                    else:
                        raw = int(to_raw(value))
                    if not raw_lo <= raw <= raw_hi:
                        raise ValueError(f"{sig} = {value} does not fit its field")
                    raw_all |= (raw & mask) << start
            except (ValueError, TypeError, OverflowError) as exc:
                raise CodecError(f"{name}: {exc}") from None
            payload = bytearray(raw_all.to_bytes(spec.length, "little"))
            return bytes(protect(payload, spec.data_id, counter))
        if clamp:
            values = {k: min(max(v, spec.ranges[k][0]), spec.ranges[k][1]) for k, v in values.items()}
        m = self._msg[name]
        data = dict(values)
        data[f"{name}_CRC"] = 0
        data[f"{name}_Counter"] = 0
        try:
            raw = bytearray(m.encode(data, scaling=True, strict=True))
        except Exception as exc:
            raise CodecError(f"{name}: {exc}") from None
        spec = self.by_name[name]
        return bytes(protect(raw, spec.data_id, counter))

    def check(self, key: int, data: bytes) -> tuple[MessageSpec | None, str]:
        """E2E check before any decode of the frame with `frame_key` ``key``: returns (spec, '')
        or (spec/None, reason)."""
        spec = self.by_id.get(key)
        if spec is None:
            return None, "unknown id"
        if len(data) != spec.length:
            return spec, "dlc"
        if not crc_ok(data, spec.data_id):
            return spec, "crc"
        return spec, ""

    @staticmethod
    def decode(spec: MessageSpec, data: bytes) -> dict[str, float]:
        """Payload signals in physical units (call only after ``check`` passed). Precompiled from
        the DBC: one little-endian integer, then shift / mask / sign / scale per signal (~2 us per
        frame against ~10 us for the generic decoder; equal results, tested against cantools)."""
        raw = int.from_bytes(data, "little")
        out = {}
        for name, start, length, signed, scale, offset in spec.layout:
            v = (raw >> start) & ((1 << length) - 1)
            if signed and v >> (length - 1):
                v -= 1 << length
            out[name] = v * scale + offset
        return out

    @staticmethod
    def decode_checked(spec: MessageSpec, data: bytes) -> list[float] | None:
        """`decode` with the plausibility check, in one pass (the receive path): the payload
        values in physical units in the order of ``spec.signals``, or None if the frame cannot be
        a measurement: a signal carries the 'not available' code its DBC declares for it (a value
        table entry named NotAvailable or SNA, `not_available_field`), or a physical value outside
        the signal's DBC range. Nothing is guessed from the payload as a whole: all ones in every
        field is a set of readings (-1 LSB each for signed fields) unless the DBC says otherwise."""
        raw = int.from_bytes(data, "little")
        out = []
        for (_, start, length, signed, scale, offset), (_, _, _, na, lo, hi) in spec.checked:
            v = (raw >> start) & ((1 << length) - 1)
            if v == na:
                return None
            if signed and v >> (length - 1):
                v -= 1 << length
            x = v * scale + offset
            if not lo <= x <= hi:
                return None
            out.append(x)
        return out

    @staticmethod
    def counter(data: bytes) -> int:
        return counter_of(data)
