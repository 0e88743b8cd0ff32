"""Generate dbc/vehcan.dbc from the message table below (the table is the source; the .dbc is
committed so that candump / cantools users need nothing but the file). Run:

    python dbc/make_dbc.py            # rewrite dbc/vehcan.dbc
    python dbc/make_dbc.py --check    # exit 1 if the committed file differs (used by the tests)

Layout of every frame (classic CAN, 8 bytes, little-endian signals):
    byte 0        <Msg>_CRC      CRC-8 SAE J1850 over the data ID and bytes 1..7 (see E2E.md)
    byte 1 [3:0]  <Msg>_Counter  alive counter, +1 mod 16 per transmission
    bits 12..63   the payload signals, packed in table order

"Not available": every sensor signal reserves one raw code for a sender that has no reading,
declared in the DBC as a value table entry named NotAvailable (VAL_ ... "NotAvailable"): the most
negative code of a signed field (outside every sensor signal's range), all ones of an unsigned one.
Every other code is a reading (all ones of a signed field is -1 LSB, a real value).
"""
from __future__ import annotations

import sys
from pathlib import Path

import cantools
from cantools.database.can import Database, Message, Node, Signal
from cantools.database.conversion import BaseConversion, LinearConversion

HERE = Path(__file__).resolve().parent
OUT = HERE / "vehcan.dbc"
CYCLE_MS = 10

# (name, bits, signed, scale, unit, minimum, maximum, comment)
SIG = tuple

_WHEELS = ("FL", "FR", "RL", "RR")


def _wheel_speed(w: str) -> SIG:
    return (f"WheelSpeed_{w}", 16, True, 0.01, "rad/s", -300.0, 300.0,
            f"Wheel spin rate {w}, + rolling forward")


def _force(kind: str, w: str, signed: bool = True) -> SIG:
    text = {"Fx": "longitudinal tyre force along the wheel heading",
            "Fy": "lateral tyre force across the wheel heading, + left",
            "Fz": "vertical tyre load"}[kind]
    lo = -10000.0 if signed else 0.0
    return (f"{kind}_{w}", 12, signed, 5.0, "N", lo, 10000.0 if signed else 20000.0, f"{text}, {w}")


def _valid(name: str, what: str) -> SIG:
    return (name, 1, False, 1.0, "", 0, 1, f"1 = {what} is valid; 0 = do not use the value")


def _std(name: str, bits: int, scale: float, unit: str, what: str) -> SIG:
    top = round(((1 << bits) - 1) * scale, 6)
    return (name, bits, False, scale, unit, 0, top,
            f"1-sigma of {what}, rounded up; {top} {unit} = this much or more (or unknown)")


# name: (frame id, transmitter, comment, data id, signals)
MESSAGES = {
    "WheelSpeedsFront": (0x100, "WSS_ECU", "Front wheel speeds", 0x1100,
                         [_wheel_speed("FL"), _wheel_speed("FR")]),
    "WheelSpeedsRear": (0x101, "WSS_ECU", "Rear wheel speeds", 0x1101,
                        [_wheel_speed("RL"), _wheel_speed("RR")]),
    "MotorTorques": (0x110, "MCU", "In-wheel motor torques (measured), + drives forward", 0x1110,
                     [(f"MotorTorque_{w}", 12, True, 0.5, "N.m", -1000.0, 1000.0,
                       f"Motor torque at wheel {w}") for w in _WHEELS]),
    "ImuAccel": (0x120, "IMU", "IMU specific force, body axes ISO 8855 (a_z = +9.81 at rest)", 0x1120,
                 [("AccelX", 14, True, 0.005, "m/s^2", -40.0, 40.0, "Longitudinal specific force"),
                  ("AccelY", 14, True, 0.005, "m/s^2", -40.0, 40.0, "Lateral specific force, + left"),
                  ("AccelZ", 14, True, 0.005, "m/s^2", -40.0, 40.0, "Vertical specific force, + up")]),
    "ImuRates": (0x121, "IMU", "IMU angular rates, body axes ISO 8855", 0x1121,
                 [("RateX", 15, True, 0.001, "rad/s", -16.0, 16.0, "Roll rate, + right side down"),
                  ("RateY", 15, True, 0.001, "rad/s", -16.0, 16.0, "Pitch rate, + nose down"),
                  ("RateZ", 15, True, 0.001, "rad/s", -16.0, 16.0, "Yaw rate, + left")]),
    "Steering": (0x130, "SAS", "Steering-wheel angle sensor", 0x1130,
                 [("SteeringWheelAngle", 16, True, 0.001, "rad", -16.0, 16.0,
                   "Steering-wheel angle, + turns left (road wheel = / 15)")]),
    "EstFx": (0x300, "VEHCAN", "Estimated longitudinal tyre forces", 0x1300,
              [_force("Fx", w) for w in _WHEELS] + [_valid(f"Fx_{w}_Valid", f"Fx_{w}") for w in _WHEELS]),
    "EstFy": (0x301, "VEHCAN", "Estimated lateral tyre forces", 0x1301,
              [_force("Fy", w) for w in _WHEELS] + [_valid(f"Fy_{w}_Valid", f"Fy_{w}") for w in _WHEELS]),
    "EstFz": (0x302, "VEHCAN", "Estimated vertical tyre loads", 0x1302,
              [_force("Fz", w, signed=False) for w in _WHEELS]
              + [_valid(f"Fz_{w}_Valid", f"Fz_{w}") for w in _WHEELS]),
    "EstMassVelocity": (0x303, "VEHCAN", "Estimated vehicle mass and longitudinal velocity", 0x1303,
                        [("Mass", 12, False, 1.0, "kg", 0, 4000, "Estimated vehicle mass"),
                         ("Vx", 14, True, 0.01, "m/s", -80.0, 80.0,
                          "Longitudinal velocity, slip-aware (the paper's estimate)"),
                         ("VxBaseline", 14, True, 0.01, "m/s", -80.0, 80.0,
                          "Longitudinal velocity from wheel speeds only (Rezaeian baseline)"),
                         _valid("Mass_Valid", "Mass"), _valid("Vx_Valid", "Vx"),
                         _valid("VxBaseline_Valid", "VxBaseline"),
                         ("Mass_Converged", 1, False, 1.0, "", 0, 1,
                          "1 = the mass is known within 2 % (1-sigma, the rolling radius's "
                          "tolerance included, below 1 % of it): never with a spec sheet's radius")]),
    "EstSlip": (0x304, "VEHCAN", "Estimated slip ratio per wheel (paper eq. 2)", 0x1304,
                [(f"Slip_{w}", 11, True, 0.0005, "1", -0.5, 0.5, f"Slip ratio {w}, + driving")
                 for w in _WHEELS] + [_valid(f"Slip_{w}_Valid", f"Slip_{w}") for w in _WHEELS]),
    "EstBody": (0x305, "VEHCAN", "Estimated body roll and pitch relative to the road", 0x1305,
                [("Roll", 14, True, 0.0001, "rad", -0.8, 0.8, "Roll angle, + right side down"),
                 ("Pitch", 14, True, 0.0001, "rad", -0.8, 0.8, "Pitch angle, + nose down"),
                 ("MassStd", 10, False, 1.0, "kg", 0, 1000, "1-sigma of the mass estimate"),
                 _valid("Roll_Valid", "Roll"), _valid("Pitch_Valid", "Pitch")]),
    "EstFriction": (0x306, "VEHCAN", "Estimated road friction (peak |F| / F_z of the tyres on this "
                    "road): the vehicle's and per axle, with 1-sigma; valid only where the tyres "
                    "worked past their linear range recently", 0x1306,
                    [("Mu", 8, False, 0.01, "1", 0, 2.5, "Road friction of the vehicle"),
                     ("MuFront", 8, False, 0.01, "1", 0, 2.5, "Road friction under the front axle"),
                     ("MuRear", 8, False, 0.01, "1", 0, 2.5, "Road friction under the rear axle"),
                     ("MuStd", 7, False, 0.005, "1", 0, 0.635, "1-sigma of Mu (saturates)"),
                     ("MuFrontStd", 7, False, 0.005, "1", 0, 0.635, "1-sigma of MuFront"),
                     ("MuRearStd", 7, False, 0.005, "1", 0, 0.635, "1-sigma of MuRear"),
                     _valid("Mu_Valid", "Mu"), _valid("MuFront_Valid", "MuFront"),
                     _valid("MuRear_Valid", "MuRear")]),
    # the 1-sigma of every estimate, rounded up to the signal's resolution (never below the
    # sigma) and saturating at its end: a value whose 1-sigma passes its limit is invalid anyway
    "EstForceStd": (0x307, "VEHCAN", "1-sigma of the estimated longitudinal and lateral tyre "
                    "forces (filter covariance and the spec sheet's tolerances)", 0x1307,
                    [_std(f"Fx_{w}_Std", 7, 25.0, "N", f"Fx_{w}") for w in _WHEELS]
                    + [_std(f"Fy_{w}_Std", 6, 50.0, "N", f"Fy_{w}") for w in _WHEELS]),
    "EstLoadSpeedStd": (0x308, "VEHCAN", "1-sigma of the estimated vertical loads, longitudinal "
                        "velocity, roll and pitch", 0x1308,
                        [_std(f"Fz_{w}_Std", 7, 25.0, "N", f"Fz_{w}") for w in _WHEELS]
                        + [_std("Vx_Std", 8, 0.01, "m/s", "Vx"),
                           _std("Roll_Std", 8, 0.0002, "rad", "Roll"),
                           _std("Pitch_Std", 8, 0.0002, "rad", "Pitch")]),
    "EstSlipStd": (0x309, "VEHCAN", "1-sigma of the estimated slip ratios", 0x1309,
                   [_std(f"Slip_{w}_Std", 8, 0.0005, "1", f"Slip_{w}") for w in _WHEELS]),
    "VehcanStatus": (0x310, "VEHCAN", "vehcan health: inputs, modules, loop timing", 0x1310,
                     [("SampleCounter", 4, False, 1.0, "", 0, 15,
                       "Alive counter of the newest sensor sample these estimates used. On a car's "
                       "own bus (no sample numbers): bits 8-11 of the newest frame's receive time "
                       "in ms"),
                      ("SampleSeq", 8, False, 1.0, "", 0, 255,
                       "Sequence number (mod 256) of that sample since vehcan started: tells samples "
                       "apart when the estimates lag by more than 16 periods. On a car's own bus: "
                       "bits 0-7 of the newest frame's receive time in ms (the two together: mod "
                       "4.096 s)"),
                      *[(f"In_{m}_Ok", 1, False, 1.0, "", 0, 1, f"1 = input message {m} is healthy")
                        for m in ("WheelSpeedsFront", "WheelSpeedsRear", "MotorTorques", "ImuAccel",
                                  "ImuRates", "Steering")],
                      *[(f"Mod_{m}_Ok", 1, False, 1.0, "", 0, 1, f"1 = module {m} is valid")
                        for m in ("LongForce", "RollPitch", "VertForce", "LatForce", "Mass", "Slip",
                                  "Velocity")],
                      ("LateTicks", 8, False, 1.0, "", 0, 255, "Late loop ticks, wrapping count"),
                      ("MaxLagMs", 8, False, 1.0, "ms", 0, 255,
                       "Largest tick lateness since the last status frame, saturating"),
                      ("DroppedFrames", 8, False, 1.0, "", 0, 255,
                       "Input frames rejected (CRC, counter, DLC), wrapping count"),
                      ("SampleKnown", 1, False, 1.0, "", 0, 1,
                       "1 = SampleCounter / SampleSeq name the newest sensor sample these estimates "
                       "used; 0 = no sample used yet (every estimate invalid)"),
                      ("RxJunk", 1, False, 1.0, "", 0, 1,
                       "1 = frames with unknown IDs or error frames arrived in the last 100 ms "
                       "(counted and dropped before any decode)")]),
    # Truth frames of the sim-ECU (debug IDs, not part of a production bus)
    "TruthFx": (0x700, "SIM_ECU", "Plant truth: longitudinal tyre forces", 0x1700,
                [_force("Fx", w) for w in _WHEELS]),
    "TruthFy": (0x701, "SIM_ECU", "Plant truth: lateral tyre forces", 0x1701,
                [_force("Fy", w) for w in _WHEELS]),
    "TruthFz": (0x702, "SIM_ECU", "Plant truth: vertical tyre loads", 0x1702,
                [_force("Fz", w, signed=False) for w in _WHEELS]),
    "TruthMotion": (0x703, "SIM_ECU", "Plant truth: velocity, mass, road friction", 0x1703,
                    [("TrueVx", 14, True, 0.01, "m/s", -80.0, 80.0, "Longitudinal velocity u"),
                     ("TrueMass", 12, False, 1.0, "kg", 0, 4000, "Vehicle mass"),
                     ("TrueMu", 8, False, 0.01, "1", 0, 2.5, "Road friction coefficient"),
                     ("SampleIndex", 16, False, 1.0, "", 0, 65535,
                      "Index of the 100 Hz sample, wrapping")]),
}


NOT_AVAILABLE = "NotAvailable"


def not_available_code(bits: int, signed: bool) -> int:
    """The raw code a sensor sends for 'no reading' (the module docstring)."""
    return -(1 << (bits - 1)) if signed else (1 << bits) - 1


def build() -> Database:
    messages = []
    nodes = sorted({tx for (_, tx, _, _, _) in MESSAGES.values()} | {"VEHCAN"})
    for name, (frame_id, tx, comment, data_id, sigs) in MESSAGES.items():
        signals = [
            Signal(name=f"{name}_CRC", start=0, length=8, is_signed=False,
                   conversion=LinearConversion(1, 0, False), minimum=0, maximum=255,
                   comment=f"CRC-8 SAE J1850 over data ID 0x{data_id:04X} and bytes 1..7 (E2E.md)"),
            Signal(name=f"{name}_Counter", start=8, length=4, is_signed=False,
                   conversion=LinearConversion(1, 0, False), minimum=0, maximum=15,
                   comment="Alive counter: +1 mod 16 per transmission"),
        ]
        bit = 12
        sensor = frame_id < 0x300
        for (sname, bits, signed, scale, unit, lo, hi, scomment) in sigs:
            conversion = (BaseConversion.factory(scale=scale, offset=0, is_float=False,
                                                 choices={not_available_code(bits, signed):
                                                          NOT_AVAILABLE})
                          if sensor else LinearConversion(scale, 0, False))
            signals.append(Signal(name=sname, start=bit, length=bits, is_signed=signed,
                                  conversion=conversion, minimum=lo, maximum=hi, unit=unit or None,
                                  comment=scomment))
            bit += bits
        if bit > 64:
            raise SystemExit(f"{name}: {bit} bits do not fit in 8 bytes")
        receivers = ["VEHCAN"] if tx != "VEHCAN" else ["HIL"]
        for s in signals:
            s.receivers = receivers
        messages.append(Message(frame_id=frame_id, name=name, length=8, signals=signals,
                                senders=[tx], comment=f"{comment}. E2E data ID 0x{data_id:04X}.",
                                cycle_time=CYCLE_MS, strict=True))
    db = Database(messages=messages, nodes=[Node(n) for n in nodes + ["HIL"]], strict=True)
    return db


def render() -> str:
    return build().as_dbc_string()


def main(argv: list[str]) -> int:
    text = render()
    if "--check" in argv:
        return 0 if OUT.read_bytes() == text.encode() else 1
    OUT.write_bytes(text.encode())
    cantools.database.load_file(str(OUT), strict=True)
    print(f"wrote {OUT} ({len(MESSAGES)} messages)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
