"""The sim-ECU's frames: a simulated sample as the sensor ECUs (and the debug truth) put it on the bus.

Uses vehcan's codec and the DBC (the bus contract), nothing of vehcan's estimation. Every frame of
one 100 Hz sample carries the same alive counter value (sample index mod 16), as sensor ECUs
triggered by one sync tick do.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from vehcan.can.codec import Codec

from .errors import SimEcuError
from .simulate import SimResult

WHEELS = ("FL", "FR", "RL", "RR")
SENSOR_FRAMES = ("WheelSpeedsFront", "WheelSpeedsRear", "MotorTorques", "ImuAccel", "ImuRates", "Steering")
TRUTH_FRAMES = ("TruthFx", "TruthFy", "TruthFz", "TruthMotion")


def _clip(codec: Codec, name: str, values: dict[str, float]) -> dict[str, float]:
    """Sensors saturate at their range (the DBC's), as real ones do."""
    ranges = codec.by_name[name].ranges
    return {k: float(np.clip(v, *ranges[k])) for k, v in values.items()}


def sample_frames(result: SimResult, k: int, codec: Codec, *, truth: bool = True,
                  sensors: bool = True) -> list[tuple[int, bytes]]:
    c = result.columns
    counter = k & 0x0F
    groups = {}
    if sensors:
        groups = {
            "WheelSpeedsFront": {f"WheelSpeed_{w}": c[f"omega_m_{w}"][k] for w in ("FL", "FR")},
            "WheelSpeedsRear": {f"WheelSpeed_{w}": c[f"omega_m_{w}"][k] for w in ("RL", "RR")},
            "MotorTorques": {f"MotorTorque_{w}": c[f"T_m_{w}"][k] for w in WHEELS},
            "ImuAccel": {"AccelX": c["ax_m"][k], "AccelY": c["ay_m"][k], "AccelZ": c["az_m"][k]},
            "ImuRates": {"RateX": c["wx_m"][k], "RateY": c["wy_m"][k], "RateZ": c["wz_m"][k]},
            "Steering": {"SteeringWheelAngle": c["delta_sw_m"][k]},
        }
    if truth:
        groups["TruthFx"] = {f"Fx_{w}": c[f"Fx_{w}"][k] for w in WHEELS}
        groups["TruthFy"] = {f"Fy_{w}": c[f"Fy_{w}"][k] for w in WHEELS}
        groups["TruthFz"] = {f"Fz_{w}": c[f"Fz_{w}"][k] for w in WHEELS}
        groups["TruthMotion"] = {"TrueVx": c["u"][k], "TrueMass": c["mass"][k], "TrueMu": c["mu"][k],
                                 "SampleIndex": float(k & 0xFFFF)}
    return [(codec.by_name[name].frame_id, codec.encode(name, _clip(codec, name, values), counter))
            for name, values in groups.items()]


def truth_frames(result: SimResult, k: int, codec: Codec) -> list[tuple[int, bytes]]:
    """Sample k's truth frames alone (with a car's bus, whose own messages carry the sensors)."""
    return sample_frames(result, k, codec, sensors=False)


def write_log(result: SimResult, path: Path, *, truth: bool = True) -> int:
    """Write all samples as a candump -L log (python-can's .log format); returns the frame count."""
    import can

    codec = Codec()
    n = 0
    try:
        with can.CanutilsLogWriter(str(path), channel="vcan0") as writer:
            for k in range(result.n):
                t = 1_700_000_000.0 + k * 0.01
                for j, (frame_id, data) in enumerate(sample_frames(result, k, codec, truth=truth)):
                    writer.on_message_received(can.Message(timestamp=t + j * 1e-5, arbitration_id=frame_id,
                                                           data=data, is_extended_id=False))
                    n += 1
    except OSError as exc:
        raise SimEcuError(f"cannot write {path}: {exc.strerror}") from None
    return n
