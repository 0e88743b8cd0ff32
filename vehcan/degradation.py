"""What vehcan does when an input is lost: the degradation table, as data.

An input message is *lost* while it is timed out (no frame for 9 periods), or while its frames are
rejected — bad CRC, wrong DLC, a repeated (stuck) or skipped counter, a physically implausible value
(outside the DBC range, a 'not available' code) — until two in-sequence good frames have arrived
again; and while its readings, though in range, cannot be true of a car on a road
(`vehcan.estimators.plausibility`: bounds of a road car's motion, gravity on a_z, wheel dynamics,
wheel speeds against the accelerometer). A lost message's signals are not used; the outputs listed under ``invalid`` go out with
their validity bit cleared; the ones under ``kept`` keep working, some on a fallback (``fallback``).
When the message returns, the modules that depend on it re-initialise from the new data.

Names are the validity signals of the estimate frames in ``dbc/vehcan.dbc`` (``Fx_FL_Valid`` …),
so a test bench can check the table against what is on the bus. The test suite checks the
strategy against this table, input by input.
"""
from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

WHEELS = ("FL", "FR", "RL", "RR")


def _w(kind: str, wheels=WHEELS) -> tuple[str, ...]:
    return tuple(f"{kind}_{w}_Valid" for w in wheels)


FX, FY, FZ, SLIP = _w("Fx"), _w("Fy"), _w("Fz"), _w("Slip")
BODY = ("Roll_Valid", "Pitch_Valid")
SPEED = ("Vx_Valid", "VxBaseline_Valid")
#: Every validity bit vehcan publishes.
OUTPUTS = FX + FY + FZ + SLIP + BODY + SPEED + ("Mass_Valid",)


class Degradation(NamedTuple):
    invalid: tuple[str, ...]     # validity bits cleared while the input is lost
    fallback: str                # how the outputs that keep working are computed meanwhile

    @property
    def kept(self) -> tuple[str, ...]:
        return tuple(o for o in OUTPUTS if o not in self.invalid)


_MASS_HELD = "the mass estimate is held (its updates are suspended) and stays valid"

#: input message -> what goes invalid and what carries on
TABLE: dict[str, Degradation] = {
    "WheelSpeedsFront": Degradation(
        invalid=_w("Fx", ("FL", "FR")) + _w("Slip", ("FL", "FR")) + FY,
        fallback="Vx and VxBaseline from the rear wheels; pitch driven by m*a_x instead of the sum "
                 "of the wheel forces; rear Fx, Fz, roll, pitch unchanged; " + _MASS_HELD),
    "WheelSpeedsRear": Degradation(
        invalid=_w("Fx", ("RL", "RR")) + _w("Slip", ("RL", "RR")) + FY,
        fallback="Vx and VxBaseline from the front wheels; pitch driven by m*a_x; front Fx, Fz, "
                 "roll, pitch unchanged; " + _MASS_HELD),
    "MotorTorques": Degradation(
        invalid=FX + SLIP + FY,
        fallback="Vx: a_x aided by the uncorrected wheel speeds (no slip correction, and no wheel "
                 "known to roll freely, without torque); pitch driven by m*a_x; Fz, roll, pitch "
                 "unchanged; " + _MASS_HELD),
    "ImuAccel": Degradation(
        invalid=FZ + FY + SLIP + ("Roll_Valid",),
        fallback="Fx unchanged (wheel dynamics only; the loaded radius uses the last valid Fz); "
                 "Vx = VxBaseline (the wheels alone, nothing to integrate); pitch from the wheel "
                 "forces and the pitch rate; " + _MASS_HELD),
    "ImuRates": Degradation(
        invalid=BODY + FZ + FY + SLIP,
        fallback="Fx unchanged; Vx: a_x aided by the uncorrected wheel speeds moved to the CG "
                 "without the yaw-rate term (it cancels in the mean of a left/right pair), "
                 "VxBaseline from those speeds; " + _MASS_HELD),
    "Steering": Degradation(
        invalid=FY,
        fallback="Vx and VxBaseline from the rear wheels (the front wheels' heading is unknown); "
                 "Fx, Fz, slip, roll, pitch unchanged; " + _MASS_HELD),
}

#: The road friction's validity bits: a learnt value, so an input's loss clears none of them at once
FRICTION = ("Mu_Valid", "MuFront_Valid", "MuRear_Valid")
FRICTION_HELD = (
    "no new road-friction sample from the wheels the lost input concerns (a wheel's speed or "
    "torque; every wheel without a_y or the yaw rate; the front wheels without the steering "
    "angle); Mu, MuFront, MuRear are held and go out invalid once their 1-sigma passes 0.05, as "
    "it grows at the road's random walk of 0.02/sqrt(s) (4 s from 0.03)")

#: Bus-wide conditions that are not a single input's loss.
BUS_CONDITIONS = {
    "silence": ("no complete sensor sample for 90 ms", OUTPUTS,
                ("every output goes invalid; the status frame keeps going out; the learned mass is "
                 "kept inside and valid again with the first sample")),
    "junk frames": ("frames with IDs not in the DBC, or error frames", (),
                    "counted and dropped before any decode (status bit RxJunk); nothing degrades"),
}


def markdown() -> str:
    """The table for docs/faults.md / a closing note."""
    lines = ["| input lost | outputs invalid | what keeps working |", "|---|---|---|"]
    for name, d in TABLE.items():
        lines.append(f"| {name} | {', '.join(_short(d.invalid))} | {d.fallback} |")
    lines.append(f"| any of these (road friction) | none at once ({', '.join(_short(FRICTION))}: "
                 f"held) | {FRICTION_HELD} |")
    for name, (cause, invalid, text) in BUS_CONDITIONS.items():
        lines.append(f"| {name} ({cause}) | {', '.join(_short(invalid)) or 'none'} | {text} |")
    return "\n".join(lines)


def _short(names: tuple[str, ...]) -> list[str]:
    """Fx_FL_Valid, Fx_FR_Valid -> Fx FL/FR (grouped by quantity, table order)."""
    groups: dict[str, list[str]] = {}
    for n in names:
        base = n.removesuffix("_Valid")
        kind, _, wheel = base.partition("_")
        groups.setdefault(kind, []).append(wheel)
    return [k if wheels == [""] else f"{k} {'/'.join(wheels) if len(wheels) < 4 else 'all'}"
            for k, wheels in groups.items()]


_FIELDS = {"Fx": "fx", "Fy": "fy", "Fz": "fz", "Slip": "slip"}
_SCALARS = {"Roll_Valid": "roll", "Pitch_Valid": "pitch", "Vx_Valid": "vx",
            "VxBaseline_Valid": "vx_baseline", "Mass_Valid": "mass"}


def mask(e, lost: list[str]):
    """A copy of the `Estimates` ``e`` with every output that depends on one of the ``lost``
    input messages flagged invalid (and its value NaN), per `TABLE`."""
    names = set()
    for message in lost:
        names.update(TABLE[message].invalid)
    changes: dict = {}
    for kind, field in _FIELDS.items():
        drop = np.array([f"{kind}_{w}_Valid" in names for w in WHEELS])
        if drop.any():
            valid = getattr(e, f"{field}_valid") & ~drop
            changes[f"{field}_valid"] = valid
            changes[field] = np.where(valid, getattr(e, field), np.nan)
    for bit, field in _SCALARS.items():
        if bit in names:
            changes[f"{field}_valid"] = False
            changes[field] = float("nan")
    return dataclasses.replace(e, **changes)


def flags_of(e) -> dict[str, bool]:
    """The published validity bits of one `Estimates`, by their DBC names."""
    out = {}
    for kind, arr in (("Fx", e.fx_valid), ("Fy", e.fy_valid), ("Fz", e.fz_valid), ("Slip", e.slip_valid)):
        for w, ok in zip(WHEELS, arr.tolist()):
            out[f"{kind}_{w}_Valid"] = bool(ok)
    out.update(Roll_Valid=bool(e.roll_valid), Pitch_Valid=bool(e.pitch_valid), Vx_Valid=bool(e.vx_valid),
               VxBaseline_Valid=bool(e.vx_baseline_valid), Mass_Valid=bool(e.mass_valid))
    return out
