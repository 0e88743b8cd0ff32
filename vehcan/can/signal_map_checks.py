"""A signal map against its DBC: what `load_signal_map` has read must not contradict the DBC.

Each rule is a mistake a map can make that nothing downstream would see (the estimates go out
valid and wrong); each breach is one `ConfigError` line naming the key and what to write:

- a signal's unit in the DBC, when vehcan knows it (`canonical_unit`), is the map's ``unit``,
  unless ``unit_override_reason = "..."`` says why the DBC is wrong;
- a wheel speed is not negated (``scale < 0``): vehcan's wheel dynamics take it as a magnitude;
- a ``sign_signal`` is another signal of the message than the input's own;
- no signal is read as two inputs: each wheel, axis and brake has its own sensor. A car with one
  torque signal per axle has an axle drivetrain (``[drivetrain] kind``), not two wheel torques;
- ``|scale|`` is within `SCALE_RANGE` and ``|offset|`` within the quantity's `OFFSET_LIMIT`;
- a message's cycle (the map's ``cycle_s`` or the DBC's) is within `CYCLE_RANGE_S` and an
  input's ``stale_s`` is at least its message's cycle.
The rules and their reasons for a user: docs/cars.md, "Your own car".
"""
from __future__ import annotations

import math

from ..config import ConfigError
from ..inputs import INPUT_NAMES
from .signal_map import UNITS, MappedInput, MappedMessage

#: 1, the bounds of |scale|: a sign or a small correction (0.98, -1, 0.5 for a half); a
#: conversion by more than 1000 is a unit (kN.m, kPa), and a scale beyond one is a typo
SCALE_RANGE = (1e-3, 1e3)
#: SI, the largest |offset| per quantity: the whole range a road car's reading spans. A zero
#: offset beyond it (a gravity of 1 g on a_z is within) makes every reading nonsense.
OFFSET_LIMIT = {"wheel_speed": (250.0, "rad/s"), "torque": (20000.0, "N m"),
                "angle": (4.0 * math.pi, "rad"), "angular_rate": (2.0 * math.pi, "rad/s"),
                "acceleration": (2.0 * 9.80665, "m/s^2"), "pressure": (250.0, "bar")}
#: s, a car message's cycle: faster than 500 Hz no car sends a sensor's message (and the 100 Hz
#: tick would read one frame in five); slower than 1 s its readings are too old for dynamics
CYCLE_RANGE_S = (0.002, 1.0)

#: vehcan's unit (a key of `UNITS`) -> the spellings DBCs use for it (opendbc's among them:
#: VW's ``Unit_...`` names, Hyundai's ``Deg`` and ``Bar``); compared without case or spaces
_SPELLINGS = {
    "m/s^2": ("m/s^2", "m/s2", "m/s²", "m/s**2", "m/sec^2", "m/sec2", "m/s/s",
              "Unit_MeterPerSeconSquar", "Unit_MeterPerSquareSecond"),
    "g": ("g", "Unit_ForceOfGravi"),
    "deg/s": ("deg/s", "°/s", "º/s", "deg/sec", "degree/s", "degrees/s", "degree/sec",
              "degrees/sec", "degrees/second", "Degré/s", "Unit_DegreOfArcPerSecon",
              "Unit_DegreePerSecond"),
    "rad/s": ("rad/s", "rad/sec", "radians/s", "radians/sec", "radians/second"),
    "rpm": ("rpm", "1/min", "U/min", "r/min", "rev/min", "min^-1", "Unit_MinutInver"),
    "km/h": ("km/h", "kph", "kmh", "km/hr", "kilometer/hour", "Unit_KiloMeterPerHour"),
    "m/s": ("m/s", "m/sec", "meter/s", "meters/sec", "Unit_MeterPerSecon",
            "Unit_MeterPerSecond"),
    "N.m": ("N.m", "Nm", "N m", "N·m", "N*m", "Unit_NewtoMeter"),
    "kN.m": ("kN.m", "kNm", "kN m"),
    "%": ("%", "percent", "Unit_PerCent"),
    "rad": ("rad", "radian", "radians"),
    "deg": ("deg", "degree", "degrees", "°", "º", "Unit_DegreOfArc", "Unit_DegreeOfArc"),
    "bar": ("bar", "Unit_Bar"), "kPa": ("kPa", "kilopascal"), "MPa": ("MPa",),
    "Pa": ("Pa", "pascal"), "psi": ("psi",),
}


def _spelling(text: str) -> str:
    return "".join(text.split()).lower().replace("²", "2")


_CANONICAL = {_spelling(s): unit for unit, spellings in _SPELLINGS.items() for s in spellings}


def canonical_unit(text: str | None) -> str | None:
    """The vehcan unit a DBC's or a map's spelling names (``"Unit_KiloMeterPerHour"`` ->
    ``"km/h"``), None for a unit vehcan does not know or none."""
    return _CANONICAL.get(_spelling(text)) if text else None


def check_map(table: dict, inputs: list[MappedInput], messages: list[MappedMessage], db,
              where: str) -> None:
    """The rules above on a loaded map; ``table`` is its ``[inputs]`` as written, ``db`` its DBC."""
    own_cycle = table.get("messages", {})
    for m in messages:
        key = _key(where, f"messages.{m.name}")
        if CYCLE_RANGE_S[0] <= m.cycle_s <= CYCLE_RANGE_S[1]:
            continue
        if "cycle_s" in own_cycle.get(m.name, {}):
            raise ConfigError(f"{key} cycle_s = {m.cycle_s:g} must be in "
                              f"{CYCLE_RANGE_S[0]:g}..{CYCLE_RANGE_S[1]:g} s (no car message "
                              "carrying a sensor is faster than 500 Hz)")
        raise ConfigError(f"{key}: the DBC's cycle time of {m.name} is {m.cycle_s * 1000:g} ms, "
                          f"outside {CYCLE_RANGE_S[0] * 1000:g}..{CYCLE_RANGE_S[1] * 1000:g} ms: "
                          "give the real one as cycle_s = ... (s) in that table")
    read_by: dict[str, str] = {}
    for i in inputs:
        key, entry = _key(where, i.name), table[i.name]
        _check_unit(key, i, entry, db.get_message_by_name(i.message))
        scale, offset = entry.get("scale", 1.0), entry.get("offset", 0.0)
        if scale < 0 and INPUT_NAMES[i.name][1] == "wheel_speed":
            raise ConfigError(f"{key} scale = {scale}: a wheel speed must not be negated (it is a "
                              "magnitude; forwards or backwards is sign_signal's bit)")
        if not SCALE_RANGE[0] <= abs(scale) <= SCALE_RANGE[1]:
            raise ConfigError(f"{key} scale = {scale:g}: |scale| must be in {SCALE_RANGE[0]:g}.."
                              f"{SCALE_RANGE[1]:g} (a larger conversion is a unit: unit = ...)")
        limit, si = OFFSET_LIMIT[INPUT_NAMES[i.name][1]]
        if abs(offset) > limit:
            raise ConfigError(f"{key} offset = {offset:g} {si} is beyond {limit:g} {si}, the "
                              f"whole range of the reading (the offset is in SI units)")
        if i.sign_signal == i.signal:
            raise ConfigError(f"{key} sign_signal {i.sign_signal!r} is the input's own signal: "
                              f"name the sign bit, another signal of {i.message}")
        other = read_by.setdefault(f"{i.message}.{i.signal}", key)
        if other != key:
            raise ConfigError(f"{key} signal '{i.message}.{i.signal}' is {other}'s too: each "
                              "input has a signal of its own (one torque per axle: [drivetrain] "
                              "kind = \"front_axle\" or \"rear_axle\")")
        if i.stale_s < i.cycle_s:
            raise ConfigError(f"{key} stale_s = {i.stale_s:g} is shorter than message "
                              f"{i.message}'s {i.cycle_s:g} s cycle: every reading would be stale "
                              f"before the next frame (give at least {i.cycle_s:g})")


def _check_unit(key: str, i: MappedInput, entry: dict, msg) -> None:
    reason = entry.get("unit_override_reason")
    if reason is not None:
        if not isinstance(reason, str) or not reason.strip():
            raise ConfigError(f"{key} unit_override_reason must be a sentence saying why the "
                              "DBC's unit is wrong")
        return
    text = msg.get_signal_by_name(i.signal).unit
    dbc_unit = canonical_unit(text)
    if dbc_unit is None or dbc_unit == canonical_unit(i.unit):
        return
    quantity = INPUT_NAMES[i.name][1]
    head = (f"{key} unit = \"{i.unit}\" contradicts the DBC, which gives {i.message}.{i.signal} "
            f"in {text!r}")
    tail = " (or, if the DBC is wrong, say why in unit_override_reason = \"...\")"
    if dbc_unit in UNITS[quantity]:
        raise ConfigError(f"{head}: write unit = \"{dbc_unit}\"{tail}")
    what = quantity.replace("_", " ")
    article = "an" if what[0] in "aeiou" else "a"
    raise ConfigError(f"{head}, not {article} {what}: check the signal{tail}")


def _key(where: str, name: str) -> str:
    """'[inputs]', 'accel_y' -> '[inputs.accel_y]' (and 'FILE: [inputs]' likewise)."""
    return f"{where[:-1]}.{name}]" if where.endswith("]") else f"{where}.{name}"
