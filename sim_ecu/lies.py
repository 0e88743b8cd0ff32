"""Frames that pass E2E but lie: the fault kinds of `sim_ecu.faults` whose frames keep a valid CRC
and a running alive counter, so that only physics can tell them from the truth.

A sender that is broken, misconfigured or forged puts in-range numbers on the bus that the bus
checks (CRC, counter, length, DBC range) cannot see. What each kind sends for its target's
frames, counter advancing and CRC recomputed:

=========  ==================================================================================
random     every payload signal a uniform random value of its DBC range, fresh each frame
freeze     the payload of the last frame before the fault, again and again (a frozen sensor:
           its counter and CRC are alive, its readings are not)
zero       every payload bit 0 (the raw code 0 of every signal: a sender that lost its data)
ones       every payload bit 1 (a signed signal reads -1 LSB, an unsigned one its largest code)
step=V     every payload signal plus V, in the signal's unit (a wheel-speed step, an offset)
scale=F    every payload signal times F (a forged tyre size on the wheel speeds, a mis-scaled
           torque)
set=V      every payload signal at V, in its unit (1000 N m on every wheel, wheels at 0)
=========  ==================================================================================

step, scale and set keep every value inside its DBC range (clamped to its ends), so no frame is
out of range; ones may put an unsigned signal out of range, as a real all-ones frame would.
"""
from __future__ import annotations

import numpy as np

from vehcan.can.e2e import protect

#: the kinds of this module, and those of them that take a value (KIND=VALUE)
LIE_KINDS = ("random", "freeze", "zero", "ones", "step", "scale", "set")
VALUED_KINDS = ("step", "scale", "set")


class Liar:
    """Rewrites a frame's payload as a lie kind says, keeping its E2E valid. Needs the DBC's codec
    (each signal's range and scaling); ``rng`` draws the random kind's values."""

    def __init__(self, codec, rng: np.random.Generator) -> None:
        self.codec = codec
        self.rng = rng

    def lie(self, kind: str, value: float | None, name: str, data: bytes,
            frozen: bytes | None) -> bytes | None:
        """The lying frame for a frame ``data`` of message ``name``; ``frozen``: the last frame
        sent before the fault (for freeze; None: nothing was sent yet, so nothing is sent)."""
        spec = self.codec.by_name[name]
        counter = data[1] & 0x0F
        if kind == "freeze":
            if frozen is None:
                return None
            return self._protect(spec, frozen, counter)
        if kind in ("zero", "ones"):
            raw = int.from_bytes(data, "little") & ~spec.payload_mask
            if kind == "ones":
                raw |= spec.payload_mask
            return self._protect(spec, raw.to_bytes(len(data), "little"), counter)
        if kind == "random":
            values = {sig: float(self.rng.uniform(*spec.ranges[sig])) for sig in spec.signals}
        else:
            values = self.codec.decode(spec, data)
            if kind == "step":
                values = {sig: v + value for sig, v in values.items()}
            elif kind == "scale":
                values = {sig: v * value for sig, v in values.items()}
            else:                                          # set
                values = dict.fromkeys(values, float(value))
        return self.codec.encode(name, values, counter, clamp=True)

    @staticmethod
    def _protect(spec, payload: bytes, counter: int) -> bytes:
        return bytes(protect(bytearray(payload), spec.data_id, counter))
