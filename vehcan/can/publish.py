"""From Estimates to protected frames. An invalid or non-finite value goes out as 0 with its
validity bit cleared; a valid value outside the DBC range is clamped to it (and stays valid: the
range is the frame's, not physics'). Every message keeps its own alive counter."""
from __future__ import annotations

import math

from ..estimators.types import Estimates
from .codec import Codec

WHEELS = ("FL", "FR", "RL", "RR")
OUTPUTS = ("EstFx", "EstFy", "EstFz", "EstMassVelocity", "EstSlip", "EstBody", "VehcanStatus")


class Publisher:
    def __init__(self, codec: Codec | None = None) -> None:
        self.codec = codec or Codec()
        self._counters = {name: 0 for name in OUTPUTS}
        # signal names per per-wheel message, built once (value key, validity key) per wheel
        self._keys = {label: tuple((f"{label}_{w}", f"{label}_{w}_Valid") for w in WHEELS)
                      for label in ("Fx", "Fy", "Fz", "Slip")}
        self._status_signals = self.codec.by_name["VehcanStatus"].signals

    def _put(self, name: str, values: dict[str, float]) -> tuple[int, bytes]:
        """Encode with the DBC range clamp (`Codec.encode` ``clamp``) and the next alive counter."""
        spec = self.codec.by_name[name]
        counter = self._counters[name]
        self._counters[name] = (counter + 1) & 0x0F
        return spec.frame_id, self.codec.encode(name, values, counter, clamp=True)

    @staticmethod
    def _val(value: float, valid: bool) -> tuple[float, float]:
        ok = bool(valid) and math.isfinite(value)
        return (value if ok else 0.0), (1.0 if ok else 0.0)

    def _wheels(self, label: str, values, flags) -> dict[str, float]:
        sig = {}
        val = self._val
        for (key, key_valid), v, ok in zip(self._keys[label], values.tolist(), flags.tolist()):
            sig[key], sig[key_valid] = val(v, ok)
        return sig

    def frames(self, e: Estimates, status: dict[str, float]) -> list[tuple[int, bytes]]:
        out = [self._put("EstFx", self._wheels("Fx", e.fx, e.fx_valid)),
               self._put("EstFy", self._wheels("Fy", e.fy, e.fy_valid)),
               self._put("EstFz", self._wheels("Fz", e.fz, e.fz_valid))]
        sig = {}
        sig["Mass"], sig["Mass_Valid"] = self._val(e.mass, e.mass_valid)
        sig["Vx"], sig["Vx_Valid"] = self._val(e.vx, e.vx_valid)
        sig["VxBaseline"], sig["VxBaseline_Valid"] = self._val(e.vx_baseline, e.vx_baseline_valid)
        sig["Mass_Converged"] = 1.0 if e.mass_converged else 0.0
        out.append(self._put("EstMassVelocity", sig))
        out.append(self._put("EstSlip", self._wheels("Slip", e.slip, e.slip_valid)))
        sig = {}
        sig["Roll"], sig["Roll_Valid"] = self._val(e.roll, e.roll_valid)
        sig["Pitch"], sig["Pitch_Valid"] = self._val(e.pitch, e.pitch_valid)
        sig["MassStd"] = e.mass_std if math.isfinite(e.mass_std) else 1000.0
        out.append(self._put("EstBody", sig))
        out.append(self._put("VehcanStatus", {k: float(status.get(k, 0.0))
                                              for k in self._status_signals}))
        return out
