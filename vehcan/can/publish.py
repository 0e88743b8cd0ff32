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

    def _put(self, name: str, values: dict[str, float]) -> tuple[int, bytes]:
        spec = self.codec.by_name[name]
        clamped = {}
        for key, value in values.items():
            lo, hi = spec.ranges[key]
            clamped[key] = min(max(value, lo), hi)
        counter = self._counters[name]
        self._counters[name] = (counter + 1) & 0x0F
        return spec.frame_id, self.codec.encode(name, clamped, counter)

    @staticmethod
    def _val(value: float, valid: bool) -> tuple[float, float]:
        ok = bool(valid) and math.isfinite(value)
        return (value if ok else 0.0), (1.0 if ok else 0.0)

    def frames(self, e: Estimates, status: dict[str, float]) -> list[tuple[int, bytes]]:
        out = []
        for name, label, values, flags in (("EstFx", "Fx", e.fx, e.fx_valid),
                                           ("EstFy", "Fy", e.fy, e.fy_valid),
                                           ("EstFz", "Fz", e.fz, e.fz_valid)):
            sig = {}
            for i, w in enumerate(WHEELS):
                sig[f"{label}_{w}"], sig[f"{label}_{w}_Valid"] = self._val(float(values[i]), flags[i])
            out.append(self._put(name, sig))
        sig = {}
        sig["Mass"], sig["Mass_Valid"] = self._val(e.mass, e.mass_valid)
        sig["Vx"], sig["Vx_Valid"] = self._val(e.vx, e.vx_valid)
        sig["VxBaseline"], sig["VxBaseline_Valid"] = self._val(e.vx_baseline, e.vx_baseline_valid)
        sig["Mass_Converged"] = 1.0 if e.mass_converged else 0.0
        out.append(self._put("EstMassVelocity", sig))
        sig = {}
        for i, w in enumerate(WHEELS):
            sig[f"Slip_{w}"], sig[f"Slip_{w}_Valid"] = self._val(float(e.slip[i]), e.slip_valid[i])
        out.append(self._put("EstSlip", sig))
        sig = {}
        sig["Roll"], sig["Roll_Valid"] = self._val(e.roll, e.roll_valid)
        sig["Pitch"], sig["Pitch_Valid"] = self._val(e.pitch, e.pitch_valid)
        sig["MassStd"] = e.mass_std if math.isfinite(e.mass_std) else 1000.0
        out.append(self._put("EstBody", sig))
        spec = self.codec.by_name["VehcanStatus"]
        out.append(self._put("VehcanStatus", {k: float(status.get(k, 0.0)) for k in spec.signals}))
        return out
