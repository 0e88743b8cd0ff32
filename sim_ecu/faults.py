"""Fault injection on the sim-ECU's bus output: a schedule as data, its parser, and the injector.

The plant keeps running normally; a fault changes only what goes onto the bus, and only the
sensor frames (the truth frames on the debug IDs are never faulted, so a test bench can still
score). Grammar of ``--faults SPEC``::

    SPEC   := 'standard' | fault (',' fault)*
    fault  := KIND [':' TARGET] ['=' VALUE] '@' START_S '+' DURATION_S
    KIND   := drop | crc | stuck | dlc | junk | range | silence      (the bus checks see these)
            | random | freeze | zero | ones | step | scale | set      (E2E-valid lies, `lies`)
    TARGET := a sensor message of the DBC (WheelSpeedsFront, WheelSpeedsRear, MotorTorques,
              ImuAccel, ImuRates, Steering) for every kind but junk and silence, or with --car a
              mapped message of the car's DBC (`sim_ecu.car_bus`: crc and stuck only on a
              protected one, no range, no lie); 'bus' (the default, may be left out) for junk
              and silence
    VALUE  := a number, for step (added, the signal's unit), scale (a factor) and set (the
              signal's unit) only

e.g. ``drop:ImuAccel@3.0+0.5,junk@7+0.2`` or ``set:MotorTorques=1000@6+2,set:WheelSpeedsFront=0@6+2``.
Times are seconds of manoeuvre time (sample k is at k * 10 ms); a fault covers the samples with
START_S <= t < START_S + DURATION_S. Faults may not overlap, except lies on different messages
(a forged drive lies on several at once).

What each kind puts on the bus for the target's frames:

=========  ==================================================================================
drop       the frame is not sent
crc        the CRC byte is inverted (never a valid CRC)
stuck      the alive counter freezes: the last frame sent before the fault is re-sent unchanged
           (same counter, same data); no frame is sent if the fault starts with the first sample
dlc        the frame is truncated to 5 bytes
range      every payload signal at its largest raw code: all ones for an unsigned signal,
           0b0111..1 for a signed one (above the DBC range of every sensor signal); counter and
           CRC stay valid, so only the plausibility check catches it
junk       in addition to the normal frames, 20 frames per 10 ms (2000 frames/s) with random
           11-bit IDs that are not in the DBC and random payloads, plus one error frame every
           100 ms (transports that cannot carry error frames drop them)
silence    no sensor frame at all
random ..  E2E-valid frames carrying in-range nonsense: `sim_ecu.lies` (random, freeze, zero,
           ones, step=V, scale=F, set=V)
=========  ==================================================================================
"""
from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from vehcan.can.e2e import protect

from .errors import SimEcuError
from .lies import LIE_KINDS, VALUED_KINDS, Liar

PERIOD_S = 0.01
SEEN_KINDS = ("drop", "crc", "stuck", "dlc", "junk", "range", "silence")   # the bus checks see these
KINDS = SEEN_KINDS + LIE_KINDS
MESSAGE_KINDS = ("drop", "crc", "stuck", "dlc", "range") + LIE_KINDS  # a sensor message as target
BUS_KINDS = ("junk", "silence")                              # target 'bus'
SENSOR_MESSAGES = ("WheelSpeedsFront", "WheelSpeedsRear", "MotorTorques", "ImuAccel", "ImuRates",
                   "Steering")
JUNK_FRAMES_PER_PERIOD = 20           # 2000 frames/s at 100 Hz
JUNK_ERROR_FRAME_EVERY = 10           # one error frame per 100 ms of junk
DLC_TRUNCATED = 5                     # bytes left of a truncated frame


#: One paragraph for ``--help``.
HELP = ("fault schedule: 'standard' (every kind once on a 15 s paper manoeuvre, from 5 s, 0.3 s each, "
        "1.2 s apart) or comma-separated KIND[:TARGET]@START_S+DURATION_S, e.g. "
        "'drop:ImuAccel@3.0+0.5,junk@7+0.2'. KIND: drop (frame not sent), crc (CRC byte corrupted), "
        "stuck (alive counter frozen, data repeated), dlc (frame truncated), range (every signal at "
        "its largest raw code: out of range), junk (2000 frames/s of unknown IDs + error frames), "
        "silence (no sensor frame); E2E-valid lies: random (in-range random values), freeze (data "
        "frozen, counter alive), zero / ones (every payload bit 0 / 1), step=V, scale=F, set=V (every "
        "signal plus V, times F, at V), e.g. 'set:MotorTorques=1000@6+2'; lies on different messages "
        "may overlap. "
        "TARGET: WheelSpeedsFront, WheelSpeedsRear, MotorTorques, ImuAccel, ImuRates or Steering "
        "(with --car: a mapped message of the car, e.g. ESP_02; crc and stuck only where the car "
        "protects it, no range; 'standard' puts the same kinds on the car's messages); "
        "'bus' or nothing for junk and silence. Times in s of manoeuvre time. Truth frames are never "
        "faulted.")


class FaultSpecError(SimEcuError):
    """A --faults SPEC that cannot be parsed; the message names the token and what is allowed."""


@dataclass(frozen=True, kw_only=True)
class Fault:
    kind: str          # one of KINDS
    target: str        # a sensor message name, or 'bus' for junk / silence
    start_s: float     # manoeuvre time of the first affected sample, s
    duration_s: float  # s, > 0
    value: float | None = None   # step / scale / set: the number after '='

    @property
    def end_s(self) -> float:
        """Manoeuvre time of the first good sample after the fault, s."""
        return self.start_s + self.duration_s

    @property
    def name(self) -> str:
        value = "" if self.value is None else f"={self.value:g}"
        return f"{self.kind}:{self.target}{value}@{self.start_s:g}+{self.duration_s:g}"

    @property
    def lies(self) -> bool:
        """An E2E-valid lie (`sim_ecu.lies`): only physics can see it."""
        return self.kind in LIE_KINDS

    @property
    def first_sample(self) -> int:
        """Index of the first affected 100 Hz sample."""
        return math.ceil(round(self.start_s / PERIOD_S, 6))

    @property
    def end_sample(self) -> int:
        """Index of the first sample after the fault (not affected)."""
        return math.ceil(round(self.end_s / PERIOD_S, 6))

    def active(self, k: int) -> bool:
        return self.first_sample <= k < self.end_sample

    def hits(self, message: str) -> bool:
        """Whether this fault changes the frames of ``message`` (junk adds frames, changes none)."""
        if self.kind == "silence":
            return message in SENSOR_MESSAGES
        return self.kind in MESSAGE_KINDS and self.target == message


#: The fixed schedule of ``--faults standard``, for a paper manoeuvre of 15 s: every kind once,
#: from 5 s (the mass has converged by then), 0.3 s each with 1.2 s of good traffic after each so
#: recovery can be scored; junk last because its recovery (RxJunk clears 100 ms after the last
#: junk frame) needs the least time before the manoeuvre ends at 15 s.
STANDARD: tuple[Fault, ...] = (
    Fault(kind="drop", target="WheelSpeedsFront", start_s=5.0, duration_s=0.3),
    Fault(kind="crc", target="ImuAccel", start_s=6.5, duration_s=0.3),
    Fault(kind="stuck", target="ImuRates", start_s=8.0, duration_s=0.3),
    Fault(kind="dlc", target="MotorTorques", start_s=9.5, duration_s=0.3),
    Fault(kind="range", target="Steering", start_s=11.0, duration_s=0.3),
    Fault(kind="silence", target="bus", start_s=12.5, duration_s=0.3),
    Fault(kind="junk", target="bus", start_s=14.0, duration_s=0.3),
)

_NUMBER = r"[0-9]+(?:\.[0-9]*)?|\.[0-9]+"
_VALUE = rf"[-+]?(?:{_NUMBER})(?:[eE][-+]?[0-9]+)?"
_TOKEN = re.compile(rf"(?P<kind>[a-z]+)(?::(?P<target>[A-Za-z][A-Za-z0-9_]*))?(?:=(?P<value>{_VALUE}))?"
                    rf"@(?P<start>{_NUMBER})\+(?P<dur>{_NUMBER})")


def parse_spec(spec: str, messages: tuple[str, ...] | None = SENSOR_MESSAGES) -> tuple[Fault, ...]:
    """``'standard'`` or comma-separated ``kind[:target]@start_s+duration_s`` -> faults sorted by
    start. Raises ``FaultSpecError`` naming the bad token and what is allowed; overlapping faults
    are refused (their detection and recovery could not be told apart). ``messages``: the
    targets allowed (vehcan's sensor messages); None: any message name, to be checked against
    the bus it is played on (a car's: `sim_ecu.car_bus.car_schedule`)."""
    text = spec.strip()
    if text == "standard":
        return STANDARD
    if not text:
        raise FaultSpecError("empty fault spec; give 'standard' or kind[:target]@start_s+duration_s, ...")
    faults = [_parse_token(tok.strip(), messages) for tok in text.split(",")]
    faults.sort(key=lambda f: f.start_s)
    for a, b in itertools.combinations(faults, 2):
        if b.start_s < a.end_s and not (a.lies and b.lies and a.target != b.target):
            raise FaultSpecError(f"faults {a.name!r} and {b.name!r} overlap; give each its own interval "
                                 "(only lies on different messages may overlap)")
    return tuple(faults)


def _parse_token(tok: str, messages: tuple[str, ...] | None = SENSOR_MESSAGES) -> Fault:
    grammar = "kind[:target][=value]@start_s+duration_s, e.g. drop:ImuAccel@3.0+0.5"
    if not tok:
        raise FaultSpecError(f"empty fault in the list; each fault is {grammar}")
    m = _TOKEN.fullmatch(tok)
    if m is None:
        raise FaultSpecError(f"fault {tok!r} is not {grammar} (or 'standard' alone)")
    kind, target = m["kind"], m["target"]
    if kind not in KINDS:
        raise FaultSpecError(f"fault {tok!r}: unknown kind {kind!r}; allowed: {', '.join(KINDS)}")
    if kind in BUS_KINDS:
        if target not in (None, "bus"):
            raise FaultSpecError(f"fault {tok!r}: {kind} acts on the whole bus; its target is 'bus' "
                                 "or left out")
        target = "bus"
    elif target is None or (messages is not None and target not in messages):
        what = "needs a target" if target is None else f"has unknown target {target!r}"
        allowed = ", ".join(messages) if messages is not None else "a message of the bus"
        raise FaultSpecError(f"fault {tok!r}: {kind} {what}; allowed: {allowed}")
    value = None if m["value"] is None else float(m["value"])
    if (value is None) == (kind in VALUED_KINDS):
        raise FaultSpecError(f"fault {tok!r}: " + (f"{kind} needs a value ({kind}=V@...)" if value is None
                             else f"{kind} takes no value; only {', '.join(VALUED_KINDS)} do"))
    start, duration = float(m["start"]), float(m["dur"])
    if duration <= 0:
        raise FaultSpecError(f"fault {tok!r}: the duration must be > 0 s")
    return Fault(kind=kind, target=target, start_s=start, duration_s=duration, value=value)


class BusFrame(NamedTuple):
    """One frame as the sim-ECU puts it on the bus."""
    frame_id: int
    data: bytes
    is_error: bool = False


class FaultInjector:
    """Applies a schedule to each sample's frames, in sample order (it keeps the last frame sent
    per message for ``stuck``). ``seed`` makes the junk reproducible."""

    def __init__(self, faults: tuple[Fault, ...], frame_ids: dict[str, int], data_ids: dict[str, int],
                 layouts: dict[str, tuple], *, seed: int = 0, codec=None) -> None:
        """``frame_ids`` / ``data_ids``: message name -> CAN ID / E2E data ID, for every message of
        the DBC (the junk IDs avoid all of them); ``layouts``: message name -> its payload signals
        as (name, start bit, length, signed, ...) tuples, little-endian (``MessageSpec.layout``);
        ``codec``: the DBC's `Codec`, needed by the lies (`from_codec` gives it)."""
        self.faults = tuple(faults)
        self._name_of = {fid: name for name, fid in frame_ids.items()}
        self._data_id = dict(data_ids)
        self._max_code = {name: _max_raw_code(layout) for name, layout in layouts.items()}
        known = set(frame_ids.values())
        self._junk_ids = np.array([i for i in range(0x800) if i not in known], dtype=np.int64)
        self._rng = np.random.default_rng(seed)
        if codec is None and any(f.lies for f in self.faults):
            raise FaultSpecError("an E2E-valid lie needs the DBC's codec: build the injector with from_codec")
        self._liar = Liar(codec, np.random.default_rng([seed, 1])) if codec is not None else None
        self._last_sent: dict[int, bytes] = {}
        self._frozen: dict[tuple[Fault, int], bytes | None] = {}
        self._junk_periods = 0
        self.injected = 0          # frames changed, dropped or added

    @classmethod
    def from_codec(cls, faults: tuple[Fault, ...], codec, *, seed: int = 0) -> FaultInjector:
        return cls(faults, {n: s.frame_id for n, s in codec.by_name.items()},
                   {n: s.data_id for n, s in codec.by_name.items()},
                   {n: s.layout for n, s in codec.by_name.items()}, seed=seed, codec=codec)

    def apply(self, k: int, frames: list[tuple[int, bytes]]) -> list[BusFrame]:
        """Sample ``k``'s frames (id, 8 bytes) -> what goes on the bus for it. Frames that are not
        sensor frames pass unchanged; junk comes after the sample's own frames."""
        active = [f for f in self.faults if f.active(k)]
        for f in active:
            if k == f.first_sample:              # (again, with --loop) freeze what was sent last
                self._frozen = {key: v for key, v in self._frozen.items() if key[0] != f}
        out = []
        for frame_id, data in frames:
            name = self._name_of.get(frame_id)
            fault = next((f for f in active if name is not None and f.hits(name)), None)
            if fault is None:
                self._last_sent[frame_id] = data
                out.append(BusFrame(frame_id, data))
                continue
            self.injected += 1
            bad = self._corrupt(fault, name, frame_id, data)
            if bad is not None:
                out.append(BusFrame(frame_id, bad))
        if any(f.kind == "junk" for f in active):
            out.extend(self.junk_frames())
        return out

    def _corrupt(self, fault: Fault, name: str, frame_id: int, data: bytes) -> bytes | None:
        """The faulted frame's bytes, or None when nothing is sent."""
        if fault.kind in ("drop", "silence"):
            return None
        if fault.lies:
            key = (fault, frame_id)
            if key not in self._frozen:
                self._frozen[key] = self._last_sent.get(frame_id)
            return self._liar.lie(fault.kind, fault.value, name, data, self._frozen[key])
        if fault.kind == "crc":
            return bytes([data[0] ^ 0xFF]) + data[1:]
        if fault.kind == "dlc":
            return data[:DLC_TRUNCATED]
        if fault.kind == "range":
            mask, code = self._max_code[name]
            raw = (int.from_bytes(data, "little") & ~mask) | code
            return bytes(protect(bytearray(raw.to_bytes(8, "little")), self._data_id[name], data[1] & 0x0F))
        # stuck: freeze the last frame sent before this fault
        key = (fault, frame_id)
        if key not in self._frozen:
            self._frozen[key] = self._last_sent.get(frame_id)
        return self._frozen[key]

    def junk_frames(self) -> list[BusFrame]:
        """One period's junk: random unknown IDs and payloads, an error frame every 100 ms."""
        n = JUNK_FRAMES_PER_PERIOD
        ids = self._rng.choice(self._junk_ids, size=n)
        lengths = self._rng.integers(0, 9, size=n)
        payload = self._rng.integers(0, 256, size=(n, 8), dtype=np.uint8)
        out = [BusFrame(int(i), bytes(payload[j, :lengths[j]])) for j, i in enumerate(ids)]
        if self._junk_periods % JUNK_ERROR_FRAME_EVERY == 0:
            out.append(BusFrame(0, b"", is_error=True))
        self._junk_periods += 1
        self.injected += len(out)
        return out


def _max_raw_code(layout: tuple) -> tuple[int, int]:
    """(bit mask of the payload signals, the payload with each signal at its largest raw code)."""
    mask = code = 0
    for _, start, length, signed, *_ in layout:
        field = (1 << length) - 1
        mask |= field << start
        code |= (field >> 1 if signed else field) << start
    return mask, code


def spec_text(faults: tuple[Fault, ...]) -> str:
    """The SPEC that parses back to ``faults`` exactly (to hand a schedule to a subprocess)."""
    if tuple(faults) == STANDARD:
        return "standard"
    return ",".join(f"{f.kind}:{f.target}{'' if f.value is None else '=' + repr(f.value)}"
                    f"@{f.start_s!r}+{f.duration_s!r}" for f in faults)


def check_fits(faults: tuple[Fault, ...], duration_s: float, manoeuvre: str) -> None:
    """A fault that starts after the manoeuvre ends would never apply: refuse it."""
    for f in faults:
        if f.start_s >= duration_s:
            raise FaultSpecError(f"fault {f.name!r} starts at {f.start_s:g} s, after {manoeuvre} ends "
                                 f"({duration_s:g} s)")
