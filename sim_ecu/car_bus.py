"""The sim-ECU on a car's own bus: the plant's sensor readings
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

Faults (``--faults`` with ``--car``, `car_schedule`): the kinds of `sim_ecu.faults` on the car's
mapped messages, made as the car's ECU would make them. The sender's counter runs on while a
frame is dropped (the receiver sees the gap); ``crc`` inverts every bit of the brand's checksum
field (or vehcan's CRC byte); ``stuck`` freezes the counter at its last value before the fault
while the data stay fresh and the checksum right (only the counter check can see it); ``dlc``
cuts three bytes off; ``silence`` stops every mapped message; ``junk`` adds frames with 11-bit
IDs that neither the car's DBC nor vehcan's uses. ``range`` has no car form and is refused, and
so are ``crc`` and ``stuck`` on a message the car does not protect (nothing could see them).

`check_frames` checks recorded traffic as the car's own receiver would: every frame of a mapped
message decodes with cantools against the car's DBC, passes the brand's checksum (opendbc's
function) and continues its counter.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import SimEcuError
from .params import WHEELS
from .simulate import SimResult

SAMPLE_S = 0.01
DLC_CUT = 3                 # bytes a dlc fault takes off a car's frame
#: the fault schedule of ``--faults standard`` on a car's bus: STANDARD's times, on the car's
#: messages (`car_schedule`)
_STANDARD_SLOTS = (("drop", "wheel_speed_FL", 5.0), ("crc", "accel_y", 6.5),
                   ("stuck", "steering_wheel_angle", 8.0), ("dlc", "motor_torque_front", 9.5),
                   ("silence", None, 12.5), ("junk", None, 14.0))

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

    def __init__(self, signal_map, drivetrain=None, *, faults=(), seed: int = 0) -> None:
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
        self.faults = tuple(faults)
        if self.faults:
            car_schedule_check(self.faults, signal_map)
        self.injected = 0                 # frames dropped, changed or added by the faults
        self._last_counter: dict[str, int] = {}      # the counter of each message's last frame
        self._frozen: dict[tuple, int] = {}
        self._junk = None
        if any(f.kind == "junk" for f in self.faults):
            from vehcan.can.codec import Codec

            from .faults import FaultInjector

            known = {f"car{i}": msg.frame_id for i, msg in enumerate(db.messages)}
            known.update({n: spec.frame_id for n, spec in Codec().by_name.items()})
            self._junk = FaultInjector((), known, {}, {}, seed=seed)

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
        """The frames due at sample ``k``: (identifier, payload, 29-bit identifier), after the
        fault schedule (its error frames left out: `bus_frames` has them)."""
        return [f[:3] for f in self.bus_frames(result, k) if not f[3]]

    def bus_frames(self, result: SimResult, k: int) -> list[tuple[int, bytes, bool, bool]]:
        """`frames` with the error frames of a junk fault: (identifier, payload, 29-bit
        identifier, error frame)."""
        c = self._columns(result)
        out = []
        active = [f for f in self.faults if f.active(k)]
        for f in active:
            if k == f.first_sample:       # (again, with --loop) freeze what was sent last
                self._frozen = {key: v for key, v in self._frozen.items() if key[0] != f}
        for m, msg, every, entries, packer, own in self._messages:
            if k % every:
                continue
            fault = next((f for f in active if f.kind == "silence" or f.target == m.name), None)
            if fault is not None:
                self.injected += 1
            frozen = None
            if fault is not None and fault.kind == "stuck":
                frozen = self._frozen.setdefault((fault, m.name), self._last_counter.get(m.name, 0))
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
                if frozen is not None:
                    values[m.brand.counter.name] = frozen
                addr, data, _ = packer.make_can_msg(m.name, 0, values)
                data = bytearray(data)
                if m.brand is not None and m.brand.counter is not None:
                    self._last_counter[m.name] = m.brand.verify(bytes(data))[1]
                if fault is not None and fault.kind == "crc":
                    from opendbc.can.packer import set_value
                    from opendbc.can.parser import get_raw_value

                    checksum = m.brand.checksum
                    set_value(data, checksum,
                              get_raw_value(data, checksum) ^ ((1 << checksum.size) - 1))
            else:
                data = bytearray(msg.encode(values, scaling=True, strict=False))
                if m.protection == "vehcan":
                    from vehcan.can.e2e import protect

                    counter = self._counter[m.name] if frozen is None else frozen
                    protect(data, m.data_id, counter)
                    self._last_counter[m.name] = counter
                    self._counter[m.name] = (counter + 1) & 0x0F
                    if fault is not None and fault.kind == "crc":
                        data[0] ^= 0xFF
            if fault is not None and fault.kind in ("drop", "silence"):
                continue                  # the sender's counter has run on: a gap on the bus
            if fault is not None and fault.kind == "dlc":
                data = data[:max(len(data) - DLC_CUT, 0)]
            out.append((msg.frame_id, bytes(data), bool(msg.is_extended_frame), False))
        if self._junk is not None and any(f.kind == "junk" for f in active):
            junk = self._junk.junk_frames()
            self.injected += len(junk)
            out.extend((f.frame_id, f.data, False, f.is_error) for f in junk)
        return out


def write_car_log(result: SimResult, signal_map, path: Path, *, drivetrain=None,
                  truth: bool = False) -> int:
    """The run on the car's bus as a candump -L log (``truth``: with the test bench's truth
    frames after each sample's); returns the frame count."""
    import can

    from vehcan.can.codec import Codec

    from .ecu import truth_frames

    bus = CarBus(signal_map, drivetrain)
    codec = Codec()
    n = 0
    try:
        with can.CanutilsLogWriter(str(path), channel="can0") as writer:
            for k in range(result.n):
                t = 1_700_000_000.0 + k * SAMPLE_S
                frames = bus.frames(result, k)
                if truth:
                    frames += [(fid, data, False) for fid, data in truth_frames(result, k, codec)]
                for j, (frame_id, data, extended) in enumerate(frames):
                    writer.on_message_received(can.Message(timestamp=t + j * 1e-5,
                                                           arbitration_id=frame_id, data=data,
                                                           is_extended_id=extended))
                    n += 1
    except OSError as exc:
        raise SimEcuError(f"cannot write {path}: {exc.strerror}") from None
    return n


def _protected(m, kind: str) -> bool:
    """Whether a fault of ``kind`` on mapped message ``m`` is one its receiver can see."""
    if m.protection == "vehcan":
        return True
    if m.protection != "opendbc" or m.brand is None:
        return False
    return (m.brand.checksum if kind == "crc" else m.brand.counter) is not None


def car_schedule_check(faults, signal_map) -> None:
    """Refuse, with a FaultSpecError naming what is allowed, a fault a car's bus cannot carry."""
    from .faults import BUS_KINDS, FaultSpecError

    by_name = {m.name: m for m in signal_map.messages}
    for f in faults:
        if f.kind in BUS_KINDS:
            continue
        if f.kind == "range" or f.lies:
            raise FaultSpecError(f"fault {f.name!r}: {f.kind} has no form on a car's bus (its lies are "
                                 "written for vehcan's own DBC); use drop, crc, stuck, dlc, junk or "
                                 "silence")
        m = by_name.get(f.target)
        if m is None:
            raise FaultSpecError(f"fault {f.name!r}: {f.target} is not a mapped message of this car; "
                                 f"allowed: {', '.join(by_name)}")
        if f.kind in ("crc", "stuck") and not _protected(m, f.kind):
            what = "checksum" if f.kind == "crc" else "counter"
            ok = [n for n, mm in by_name.items() if _protected(mm, f.kind)]
            raise FaultSpecError(f"fault {f.name!r}: {f.target} carries no {what} on this car "
                                 f"(protection {m.protection}): nothing could see the fault; "
                                 + (f"messages with one: {', '.join(ok)}" if ok else
                                    "this car protects none of its mapped messages"))


def car_schedule(faults, signal_map) -> tuple:
    """The schedule of ``--faults`` on a car's bus: ``standard`` (`sim_ecu.faults.STANDARD`) as
    the same kinds at the same times on the messages that carry a front wheel speed, a_y, the
    steering angle and the motor torque (a kind the car's message cannot carry is left out:
    crc and stuck on an unprotected one, range always); any other schedule as given, checked."""
    from .faults import STANDARD, Fault

    if tuple(faults) != STANDARD:
        car_schedule_check(faults, signal_map)
        return tuple(faults)
    where = {e.name: e.message for e in signal_map.inputs}
    by_name = {m.name: m for m in signal_map.messages}
    out = []
    for kind, carrier, start in _STANDARD_SLOTS:
        if carrier is None:
            out.append(Fault(kind=kind, target="bus", start_s=start, duration_s=0.3))
            continue
        name = where.get(carrier)
        if name is None or (kind in ("crc", "stuck") and not _protected(by_name[name], kind)):
            continue
        out.append(Fault(kind=kind, target=name, start_s=start, duration_s=0.3))
    return tuple(out)


def groups_of(signal_map) -> dict[str, tuple[str, ...]]:
    """Mapped message -> the vehcan input groups (`vehcan.inputs.GROUPS`) its signals feed: what
    the daemon's status must show lost while the message is."""
    out: dict[str, list[str]] = {}
    for e in signal_map.inputs:
        if e.name in signal_map.used and e.group not in out.setdefault(e.message, []):
            out[e.message].append(e.group)
    return {k: tuple(v) for k, v in out.items()}


#: s: a message silent this long and back is a restarted sender (a new sequence, not a jump)
RESTART_S = 1.0


def check_frames(frames, signal_map) -> dict:
    """Recorded traffic, ``frames`` as (time s, identifier, 29-bit, payload) in bus order,
    checked as the car's receiver checks it: per mapped message the frames seen, those cantools
    cannot decode against the car's DBC, those failing the brand's checksum, and the counter's
    jumps (a value other than the last + 1, modulo the counter's size); after a silence of more
    than `RESTART_S` the counter starts a new sequence (``restarts``: a log of several runs).
    Frames of other identifiers (vehcan's own, truth, junk) are counted as ``other``."""
    from vehcan.can.codec import frame_key

    db = signal_map.database
    by_key = {m.key: m for m in signal_map.messages}
    per: dict[str, dict] = {m.name: {"frames": 0, "decode_errors": 0, "checksum_failures": 0,
                                     "counter_jumps": 0, "restarts": 0, "protection": m.protection}
                            for m in signal_map.messages}
    last: dict[str, int] = {}
    last_t: dict[str, float] = {}
    other = 0
    for t_s, frame_id, extended, data in frames:
        m = by_key.get(frame_key(frame_id, extended))
        if m is None:
            other += 1
            continue
        row = per[m.name]
        row["frames"] += 1
        if m.name in last_t and t_s - last_t[m.name] > RESTART_S:
            row["restarts"] += 1
            last.pop(m.name, None)
        last_t[m.name] = t_s
        try:
            db.decode_message(frame_id, bytes(data))
        except Exception:          # noqa: BLE001 - cantools raises several types
            row["decode_errors"] += 1
            continue
        counter = None
        if m.brand is not None:
            ok, counter = m.brand.verify(bytes(data))
            if not ok:
                row["checksum_failures"] += 1
            modulus = m.brand.modulus
        elif m.protection == "vehcan":
            from vehcan.can.e2e import frame_crc

            if frame_crc(bytes(data), m.data_id) != data[0]:
                row["checksum_failures"] += 1
            counter, modulus = data[1] & 0x0F, 16
        if counter is not None:
            if m.name in last and (counter - last[m.name]) % modulus != 1:
                row["counter_jumps"] += 1
            last[m.name] = counter
    total = {key: sum(r[key] for r in per.values())
             for key in ("frames", "decode_errors", "checksum_failures", "counter_jumps",
                         "restarts")}
    return {"messages": per, **total, "other_frames": other,
            "ok": total["frames"] > 0 and not (total["decode_errors"] or total["checksum_failures"]
                                               or total["counter_jumps"]),
            "hint": wrong_bus_hint(total)}


def wrong_bus_hint(total: dict) -> str:
    """A hint when most of the car's frames fail its checks: '' otherwise. A log of another bus
    (vehcan's own sensor bus reuses some of a car's identifiers) fails them nearly all, a real
    fault a few."""
    failed = total["decode_errors"] + total["checksum_failures"]
    if total["frames"] == 0 or failed <= 0.5 * total["frames"]:
        return ""
    return ("most frames fail the car's checksums: is this the car's own bus? vehcan's own "
            "sensor bus needs no --car")
