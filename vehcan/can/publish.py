"""From Estimates to protected frames. An invalid or non-finite value goes out as 0 with its
validity bit cleared. A value at or beyond an end of its signal's DBC range goes out clamped to
that end and invalid: the number on the bus would be the frame's limit, not the estimate (an
estimator's own clip, e.g. a load of 0 N at lift-off, sits at the range's end for the same
reason). Every message keeps its own alive counter."""
from __future__ import annotations

import math

from ..estimators.types import Estimates
from .codec import Codec

WHEELS = ("FL", "FR", "RL", "RR")
OUTPUTS = ("EstFx", "EstFy", "EstFz", "EstMassVelocity", "EstSlip", "EstBody", "EstFriction",
           "EstForceStd", "EstLoadSpeedStd", "EstSlipStd", "VehcanStatus")
#: the 1-sigma messages: signal -> `Estimates` field (per wheel: the field and its index)
STD_SIGNALS = {
    "EstForceStd": [(f"{q}_{w}_Std", f"{q.lower()}_std", i) for q in ("Fx", "Fy")
                    for i, w in enumerate(WHEELS)],
    "EstLoadSpeedStd": [(f"Fz_{w}_Std", "fz_std", i) for i, w in enumerate(WHEELS)]
    + [("Vx_Std", "vx_std", None), ("Roll_Std", "roll_std", None), ("Pitch_Std", "pitch_std", None)],
    "EstSlipStd": [(f"Slip_{w}_Std", "slip_std", i) for i, w in enumerate(WHEELS)],
}
#: the road friction's signals: (value, 1-sigma, validity) names and `Estimates` fields
FRICTION = tuple((f"Mu{a}", f"Mu{a}Std", f"Mu{a}_Valid", f"mu{f}")
                 for a, f in (("", ""), ("Front", "_front"), ("Rear", "_rear")))


class Publisher:
    def __init__(self, codec: Codec | None = None) -> None:
        self.codec = codec or Codec()
        self._counters = {name: 0 for name in OUTPUTS}
        # signal names per per-wheel message, built once (value key, validity key) per wheel
        self._keys = {label: tuple((f"{label}_{w}", f"{label}_{w}_Valid") for w in WHEELS)
                      for label in ("Fx", "Fy", "Fz", "Slip")}
        self._status_signals = self.codec.by_name["VehcanStatus"].signals
        # (scale, top) of every 1-sigma signal: encoded rounded up, saturating at the top
        self._std = {}
        for name, signals in STD_SIGNALS.items():
            msg = self.codec.db.get_message_by_name(name)
            for sig_name, _, _ in signals:
                sig = msg.get_signal_by_name(sig_name)
                self._std[sig_name] = (float(sig.scale), float(sig.maximum))
        # (lo, hi) of every estimate signal with a validity bit: valid only strictly inside
        inf = float("inf")
        self._range = {}
        for name in ("EstFx", "EstFy", "EstFz", "EstMassVelocity", "EstSlip", "EstBody",
                     "EstFriction"):
            for sig, (lo, hi) in self.codec.by_name[name].ranges.items():
                self._range[sig] = (-inf if lo is None else float(lo), inf if hi is None else float(hi))

    def _put(self, name: str, values: dict[str, float]) -> tuple[int, bytes]:
        """Encode with the DBC range clamp (`Codec.encode` ``clamp``) and the next alive counter."""
        spec = self.codec.by_name[name]
        counter = self._counters[name]
        self._counters[name] = (counter + 1) & 0x0F
        return spec.frame_id, self.codec.encode(name, values, counter, clamp=True)

    def _val(self, key: str, value: float, valid: bool) -> tuple[float, float]:
        """(value to encode, validity bit) of signal ``key``."""
        if not (valid and math.isfinite(value)):
            return 0.0, 0.0
        lo, hi = self._range[key]
        if lo < value < hi:
            return value, 1.0
        return (lo if value <= lo else hi), 0.0       # at the frame's limit: not an estimate

    def _sigma(self, key: str, std: float) -> float:
        """A 1-sigma as signal ``key`` carries it: rounded up to its resolution (the bus never
        shows a sigma smaller than the estimator's), its top for one beyond it or unknown."""
        scale, top = self._std[key]
        if not (math.isfinite(std) and std >= 0.0):
            return top
        return min(top, math.ceil(std / scale - 1e-9) * scale)

    def _wheels(self, label: str, values, flags) -> dict[str, float]:
        sig = {}
        val = self._val
        for (key, key_valid), v, ok in zip(self._keys[label], values.tolist(), flags.tolist()):
            sig[key], sig[key_valid] = val(key, v, ok)
        return sig

    def frames(self, e: Estimates, status: dict[str, float]) -> list[tuple[int, bytes]]:
        out = [self._put("EstFx", self._wheels("Fx", e.fx, e.fx_valid)),
               self._put("EstFy", self._wheels("Fy", e.fy, e.fy_valid)),
               self._put("EstFz", self._wheels("Fz", e.fz, e.fz_valid))]
        sig = {}
        sig["Mass"], sig["Mass_Valid"] = self._val("Mass", e.mass, e.mass_valid)
        sig["Vx"], sig["Vx_Valid"] = self._val("Vx", e.vx, e.vx_valid)
        sig["VxBaseline"], sig["VxBaseline_Valid"] = self._val("VxBaseline", e.vx_baseline,
                                                               e.vx_baseline_valid)
        sig["Mass_Converged"] = 1.0 if e.mass_converged else 0.0
        out.append(self._put("EstMassVelocity", sig))
        out.append(self._put("EstSlip", self._wheels("Slip", e.slip, e.slip_valid)))
        sig = {}
        sig["Roll"], sig["Roll_Valid"] = self._val("Roll", e.roll, e.roll_valid)
        sig["Pitch"], sig["Pitch_Valid"] = self._val("Pitch", e.pitch, e.pitch_valid)
        sig["MassStd"] = e.mass_std if math.isfinite(e.mass_std) else 1000.0
        out.append(self._put("EstBody", sig))
        sig = {}
        for key, std_key, valid_key, field in FRICTION:
            sig[key], sig[valid_key] = self._val(key, getattr(e, field), getattr(e, f"{field}_valid"))
            std = getattr(e, f"{field}_std")        # saturates at the signal's end, as MassStd
            sig[std_key] = std if math.isfinite(std) else self._range[std_key][1]
        out.append(self._put("EstFriction", sig))
        for name, signals in STD_SIGNALS.items():
            out.append(self._put(name, {key: self._sigma(key, getattr(e, field) if i is None
                                                          else getattr(e, field)[i])
                                        for key, field, i in signals}))
        out.append(self._put("VehcanStatus", {k: float(status.get(k, 0.0))
                                              for k in self._status_signals}))
        return out
