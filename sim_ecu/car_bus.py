"""The sim-ECU on a car's own bus (issue 14 item 8, first part): the plant's sensor readings
encoded in the car's DBC through a vehcan signal map (`vehcan.can.signal_map`, the bus contract
both sides share), each message at its own cycle time, with its protection.

Per mapped input the SI reading becomes the signal's physical value, (value - offset) / factor
(the map's unit, sign and scale), clipped to the DBC's range; a sign kept in a bit of its own
(``sign_signal``) gets the magnitude and the bit. A message goes out every ``cycle_s`` (rounded to
the plant's 10 ms samples); the signals the map does not use are sent as 0. Protection: ``none``
as encoded; ``vehcan`` with the alive counter and CRC of dbc/E2E.md; ``opendbc`` packed by
opendbc's own `CANPacker`, which writes the brand's counter and checksum (the counter and
checksum fields are left to it).

A car with axle motors (``drivetrain``, `sim_ecu.drivetrain.Drivetrain`, as the car's map says)
sends what that car measures (`sim_ecu.drivetrain.readings`): the motor's shaft torque and the
brake pressures, per wheel or the master cylinder's.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import SimEcuError
from .params import WHEELS
from .simulate import SimResult

SAMPLE_S = 0.01

#: input name -> the plant's reading column (the drivetrain's from `sim_ecu.drivetrain.readings`)
COLUMNS = {**{f"wheel_speed_{w}": f"omega_m_{w}" for w in WHEELS},
           **{f"drive_torque_{w}": f"T_m_{w}" for w in WHEELS},
           "steering_wheel_angle": "delta_sw_m", "accel_x": "ax_m", "accel_y": "ay_m",
           "accel_z": "az_m", "roll_rate": "wx_m", "pitch_rate": "wy_m", "yaw_rate": "wz_m",
           "motor_torque_front": "motor_torque_m_front", "motor_torque_rear": "motor_torque_m_rear",
           **{f"brake_pressure_{w}": f"brake_pressure_m_{w}" for w in WHEELS},
           "brake_pressure": "brake_pressure_m"}


class CarBus:
    """The frames of one car's bus from a run, sample by sample. ``drivetrain``: the plant's
    (true brake gains included); by default one built from the map's [drivetrain]."""

    def __init__(self, signal_map, drivetrain=None) -> None:
        d = signal_map.drivetrain
        kind = "in_wheel" if d is None else d.kind
        if kind != "in_wheel" and drivetrain is None:
            from .drivetrain import Drivetrain

            drivetrain = Drivetrain(kind=d.kind, gear_ratio=d.gear_ratio,
                                    brake_gain_front=d.brake_gain_front,
                                    brake_gain_rear=d.brake_gain_rear,
                                    brake_pressures="master" if d.brake_pressures == "master"
                                    else "wheel")
        if drivetrain is not None and drivetrain.kind != kind:
            raise SimEcuError(f"the car's map is of a {kind} drivetrain, the plant's a "
                              f"{drivetrain.kind}")
        if d is not None and d.brake_pressures == "axle":
            raise SimEcuError("the sim-ECU plays per-wheel or master-cylinder brake pressures, "
                              "not per-axle ones")
        self.drivetrain = drivetrain if kind != "in_wheel" else None
        self._readings: tuple[int, dict] | None = None
        self.map = signal_map
        db = signal_map.database
        by_message: dict[str, list] = {}
        for entry in signal_map.inputs:
            by_message.setdefault(entry.message, []).append(entry)
        self._messages = []
        for m in signal_map.messages:
            msg = db.get_message_by_name(m.name)
            every = max(1, round(m.cycle_s / SAMPLE_S))
            packer = None
            if m.protection == "opendbc":
                from opendbc.can.packer import CANPacker

                packer = CANPacker(str(signal_map.dbc)[len("opendbc:"):]
                                   if str(signal_map.dbc).startswith("opendbc:") else str(signal_map.dbc))
            own = set()             # the fields the packer writes itself
            if packer is not None:
                from opendbc.can.dbc import SignalType

                own = {s.name for s in packer.dbc.name_to_msg[m.name].sigs.values()
                       if s.type != SignalType.DEFAULT}
            self._messages.append((m, msg, every, by_message.get(m.name, []), packer, own))
        self._counter = {m.name: 0 for m in signal_map.messages}

    def _columns(self, result: SimResult) -> dict:
        """The run's readings, with the drivetrain's (computed once per run)."""
        if self.drivetrain is None:
            return result.columns
        if self._readings is None or self._readings[0] != id(result):
            from .drivetrain import readings

            c = result.columns
            noise = float(np.std(c["T_m_FL"] - c["T_FL"]))      # the run's torque-sensor noise
            extra = readings(c, self.drivetrain, seed=result.seed, torque_std=noise)
            self._readings = (id(result), {**c, **extra})
        return self._readings[1]

    def frames(self, result: SimResult, k: int) -> list[tuple[int, bytes, bool]]:
        """The frames due at sample ``k``: (identifier, payload, 29-bit identifier)."""
        c = self._columns(result)
        out = []
        for m, msg, every, entries, packer, own in self._messages:
            if k % every:
                continue
            values = {s.name: 0 for s in msg.signals if s.name not in own}
            for e in entries:
                physical = (float(c[COLUMNS[e.name]][k]) - e.offset) / e.factor
                if e.sign_signal is not None:
                    values[e.sign_signal] = 1 if physical < 0 else 0
                    physical = abs(physical)
                sig = msg.get_signal_by_name(e.signal)
                lo = sig.minimum if sig.minimum is not None else physical
                hi = sig.maximum if sig.maximum is not None else physical
                values[e.signal] = min(max(physical, lo), hi)
            if packer is not None:
                addr, data, _ = packer.make_can_msg(m.name, 0, values)
                out.append((addr, bytes(data), bool(msg.is_extended_frame)))
                continue
            data = bytearray(msg.encode(values, scaling=True, strict=False))
            if m.protection == "vehcan":
                from vehcan.can.e2e import protect

                protect(data, m.data_id, self._counter[m.name])
                self._counter[m.name] = (self._counter[m.name] + 1) & 0x0F
            out.append((msg.frame_id, bytes(data), bool(msg.is_extended_frame)))
        return out


def write_car_log(result: SimResult, signal_map, path: Path, *, drivetrain=None) -> int:
    """The run on the car's bus as a candump -L log; returns the frame count."""
    import can

    bus = CarBus(signal_map, drivetrain)
    n = 0
    try:
        with can.CanutilsLogWriter(str(path), channel="can0") as writer:
            for k in range(result.n):
                t = 1_700_000_000.0 + k * SAMPLE_S
                for j, (frame_id, data, extended) in enumerate(bus.frames(result, k)):
                    writer.on_message_received(can.Message(timestamp=t + j * 1e-5,
                                                           arbitration_id=frame_id, data=data,
                                                           is_extended_id=extended))
                    n += 1
    except OSError as exc:
        raise SimEcuError(f"cannot write {path}: {exc.strerror}") from None
    return n
