"""The signal map: which signal of which message of a car's own DBC carries each estimator input.

A production car does not speak vehcan's DBC. Its wheel speeds come in km/h in one message at
50 Hz, its yaw rate and accelerations in another, the steering angle in degrees in a third. The
``[inputs]`` section of the configuration names, for each estimator input, ``MESSAGE.SIGNAL`` in
the car's DBC with the signal's unit, and optionally a sign/scale, an offset and a staleness
limit; an input the car lacks is declared ``absent = true``::

    [inputs]
    dbc = "car.dbc"                      # relative to the configuration file
    protection = "none"                  # the messages' end-to-end protection (see below)

    [inputs.wheel_speed_FL]
    signal = "ESP_WheelSpeeds.WHEEL_SPEED_FL"
    unit = "km/h"                        # a wheel's circumferential speed: / the dynamic radius
    [inputs.yaw_rate]
    signal = "ESP_Motion.YAW_RATE"
    unit = "deg/s"
    scale = -1.0                         # the car's sign convention is clockwise-positive
    [inputs.accel_z]
    absent = true

The value the estimators get is ``scale * (physical value x unit factor) + offset``, in SI units
(the offset in SI units too). A wheel speed given as a speed (km/h, m/s) is the wheel's
circumferential speed, turned into rad/s through the configured dynamic radius.

Every input must be mapped or declared absent. What follows from an absent input is
`vehcan.degradation.TABLE`'s row for the input group it belongs to (the groups are vehcan's own
input messages: ``WheelSpeedsFront`` = wheel_speed_FL and _FR, ...).

Rates and staleness. Each input has a limit ``stale_s``: by default three of its message's cycle
times (``[inputs.messages.NAME] cycle_s``, else the DBC's ``GenMsgCycleTime``; a message with
neither is refused); older, it is flagged invalid.
Between its frames `vehcan.can.mapped_ingest` gives the tick either the newest value (``policy =
"hold"``, the default for a message at the tick's 100 Hz or faster) or that value carried on along
the slope of its last two frames for up to one cycle (``"extrapolate"``, the default for a slower
message: a held 50 Hz wheel speed would step every other tick, and the wheel dynamics read each
step as a 0.03 m/s speed jump in 10 ms, i.e. 3 m/s^2 of wheel acceleration that is not there).

Plausibility: a reading outside its signal's DBC ``[min|max]`` is missing, and counted per
signal (``vehcan replay`` prints the counts). ``range = [min, max]`` (the signal's physical DBC
units, before sign bit and scale) replaces a DBC's range, ``range = "none"`` drops it: a catalogue
DBC's placeholder (``[0|65535]`` on a field that decodes below 0), which ``check-config`` warns of
(`vehcan.can.signal_ranges`).

A sign carried apart (Volkswagen's ``..._VZ_...`` bits: a magnitude signal and a sign bit) is
``sign_signal = "SIGNAL"`` in the same message: the value is negated when that bit is 1.

The map must not contradict its DBC (`vehcan.can.signal_map_checks`, docs/cars.md): a signal's
unit in the DBC, when vehcan knows its spelling, is the map's ``unit`` unless the input says why
the DBC is wrong (``unit_override_reason = "..."``); no wheel speed is negated, no signal is read
as two inputs, a sign bit is another signal; scale, offset, cycle and stale_s are a car's.

End-to-end protection, per message (``protection`` for all, ``[inputs.messages.NAME] protection``
for one): ``"none"``, only DLC and the signal ranges are checked; ``"vehcan"``, the CRC-8
in byte 0 and the alive counter in byte 1 of `dbc/E2E.md` with the data ID in the DBC; or
``"opendbc"``, the brand's own checksum and counter as opendbc defines them for the DBC (the
optional ``[cars]`` extra, `vehcan.can.brands`). ``dbc = "opendbc:vw_mqb"`` takes a DBC from
opendbc's catalogue.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..config import ConfigError
from .signal_ranges import map_range

G_STANDARD = 9.80665        # m/s^2, the unit "g"

from ..inputs import GROUPS, INPUT_NAMES, MODELLED_WHEN_ABSENT, inputs_of  # noqa: F401

_RAD_PER_DEG = math.pi / 180.0
#: quantity -> unit -> SI factor (None: a speed, divided by the dynamic radius)
UNITS: dict[str, dict[str, float | None]] = {
    "wheel_speed": {"rad/s": 1.0, "rpm": 2.0 * math.pi / 60.0, "deg/s": _RAD_PER_DEG,
                    "km/h": None, "m/s": None},
    # "%": of a reference torque given beside it (``reference`` N m at 100 %), as engine ECUs
    # send their torque (Hyundai/Kia EMS11 TQI_ACOR, of the engine's standard torque)
    "torque": {"N.m": 1.0, "Nm": 1.0, "N m": 1.0, "kN.m": 1000.0, "%": None},
    "angle": {"rad": 1.0, "deg": _RAD_PER_DEG},
    "angular_rate": {"rad/s": 1.0, "deg/s": _RAD_PER_DEG},
    "acceleration": {"m/s^2": 1.0, "m/s2": 1.0, "g": G_STANDARD},
    # brake pressure in bar: the brake gains are N m/bar (`vehcan.estimators.drivetrain`)
    "pressure": {"bar": 1.0, "kPa": 0.01, "MPa": 10.0, "Pa": 1e-5, "psi": 0.0689476},
}
_SPEED_UNITS = {"km/h": 1.0 / 3.6, "m/s": 1.0}
PROTECTIONS = ("none", "vehcan", "opendbc")
_INPUT_KEYS = {"signal", "unit", "scale", "offset", "stale_s", "policy", "absent", "sign_signal",
               "reference", "unit_override_reason", "range"}
POLICIES = ("hold", "extrapolate")
TICK_S = 0.01
DEFAULT_CYCLE_S = 0.01
STALE_CYCLES = 3


@dataclass(frozen=True)
class MappedInput:
    """One estimator input: where it is and how it becomes SI."""

    name: str
    group: str
    message: str
    signal: str
    unit: str
    factor: float             # SI per unit, sign and scale included
    offset: float             # SI
    stale_s: float
    cycle_s: float            # its message's cycle time
    policy: str               # between frames: "hold" or "extrapolate"
    sign_signal: str | None = None   # a sign bit in the same message: 1 = negative
    #: the map's own plausibility range, physical DBC units (`vehcan.can.signal_ranges`);
    #: None: the DBC's [min|max]
    range: tuple[float, float] | None = None


@dataclass(frozen=True)
class MappedMessage:
    """A message of the car's DBC that carries at least one input."""

    name: str
    key: int                  # `frame_key`: the identifier, EFF_FLAG set for a 29-bit one
    length: int
    cycle_s: float
    protection: str
    data_id: int              # the vehcan protection's data ID (0 when unprotected)
    brand: object = None      # `vehcan.can.brands.BrandCheck` for protection "opendbc"


@dataclass(frozen=True)
class SignalMap:
    dbc: Path
    inputs: tuple[MappedInput, ...]
    absent: frozenset[str]
    messages: tuple[MappedMessage, ...]
    database: object = field(default=None, compare=False, repr=False)   # the cantools DBC
    drivetrain: object = None       # `DrivetrainConfig`: which torque inputs the car has

    @property
    def used(self) -> tuple[str, ...]:
        """The inputs of this car's drivetrain layout (`vehcan.inputs.inputs_of`)."""
        d = self.drivetrain
        return inputs_of(d.kind, d.brake_pressures) if d is not None else inputs_of("in_wheel")

    def group_inputs(self, group: str) -> tuple[str, ...]:
        return tuple(name for name in self.used if INPUT_NAMES[name][0] == group)


def load_signal_map(table: dict, *, base_dir: Path, wheel_radius: float, where: str = "[inputs]",
                    database=None, drivetrain=None) -> SignalMap:
    """The ``[inputs]`` table checked against its DBC; any problem is one ConfigError line naming
    the key. ``wheel_radius`` m turns a wheel's circumferential speed into rad/s. ``database``: the
    DBC already loaded (cantools), else it is read from ``dbc``."""
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table")
    dbc = table.get("dbc")
    if not isinstance(dbc, str) or not dbc:
        raise ConfigError(f"{where} dbc: the car's DBC file is missing (dbc = \"car.dbc\")")
    from .brands import CATALOGUE_PREFIX, load_catalogue

    if dbc.startswith(CATALOGUE_PREFIX):
        brand_dbc = dbc[len(CATALOGUE_PREFIX):]
        path = Path(dbc)
        if database is None:
            try:
                database = load_catalogue(brand_dbc)
            except ConfigError as exc:
                raise ConfigError(f"{where} dbc: {exc}") from None
        db = database
    else:
        path = Path(dbc) if Path(dbc).is_absolute() else base_dir / dbc
        brand_dbc = str(path)
        db = database if database is not None else _load_dbc(path, where)
    default_protection = _protection(table.get("protection", "none"), f"{where} protection")
    per_message = table.get("messages", {})
    if not isinstance(per_message, dict):
        raise ConfigError(f"{where}.messages must hold one table per message")
    if drivetrain is None:
        from ..estimators.drivetrain import DrivetrainConfig

        drivetrain = DrivetrainConfig()
    wanted = inputs_of(drivetrain.kind, drivetrain.brake_pressures)
    unknown = set(table) - {"dbc", "protection", "messages"} - set(INPUT_NAMES)
    if unknown:
        name = sorted(unknown)[0]
        raise ConfigError(f"{where}: unknown input {name!r} (inputs: {', '.join(wanted)})")
    unused = set(table) & (set(INPUT_NAMES) - set(wanted))
    if unused:
        name = sorted(unused)[0]
        from ..inputs import BRAKE_INPUTS

        setting = next((k for k, names in BRAKE_INPUTS.items() if name in names), None)
        if setting is not None and drivetrain.kind != "in_wheel":
            raise ConfigError(f"{where}: {name} is the brake pressure of [drivetrain] "
                              f"brake_pressures = \"{setting}\", not of the \""
                              f"{drivetrain.brake_pressures}\" this car is configured with")
        raise ConfigError(f"{where}: {name} is not an input of a {drivetrain.kind} "
                          f"drivetrain ([drivetrain] kind; its torque inputs: "
                          f"{', '.join(n for n in wanted if INPUT_NAMES[n][0] == 'MotorTorques')})")
    inputs, absent, used = [], set(), {}
    for name in wanted:
        group, quantity = INPUT_NAMES[name]
        key = f"{where[:-1]}.{name}]" if where.endswith("]") else f"{where}.{name}"
        entry = table.get(name)
        if entry is None:
            raise ConfigError(f"{key} is missing: map it (signal = \"MESSAGE.SIGNAL\", unit) or "
                              "declare it absent = true")
        if not isinstance(entry, dict):
            raise ConfigError(f"{key} must be a table")
        extra = set(entry) - _INPUT_KEYS
        if extra:
            raise ConfigError(f"{key}: unknown key {sorted(extra)[0]!r} "
                              f"(allowed: {', '.join(sorted(_INPUT_KEYS))})")
        if entry.get("absent", False) is True:
            if len(entry) > 1:
                raise ConfigError(f"{key}: an absent input takes no other key")
            absent.add(name)
            continue
        if "absent" in entry and entry["absent"] is not False:
            raise ConfigError(f"{key} absent must be true or false")
        message, signal = _signal(entry.get("signal"), key, db)
        unit = entry.get("unit")
        units = UNITS[quantity]
        if unit not in units:
            what = quantity.replace("_", " ")
            article = "an" if what[0] in "aeiou" else "a"
            raise ConfigError(f"{key} unit {unit!r} does not fit {article} {what} "
                              f"(units: {', '.join(units)})")
        factor = units[unit]
        if ("reference" in entry) != (unit == "%"):
            raise ConfigError(f"{key}: a torque in % needs reference = N m at 100 %, and only "
                              "a torque in % takes a reference")
        if unit == "%":
            reference = _number(entry["reference"], f"{key} reference")
            if not 1.0 <= reference <= 20000.0:
                raise ConfigError(f"{key} reference = {reference} must be a torque in N m "
                                  "(1..20000)")
            factor = reference / 100.0
        elif factor is None:
            factor = _SPEED_UNITS[unit] / wheel_radius
        scale = _number(entry.get("scale", 1.0), f"{key} scale")
        offset = _number(entry.get("offset", 0.0), f"{key} offset")
        if scale == 0.0:
            raise ConfigError(f"{key} scale must not be 0")
        msg = db.get_message_by_name(message)
        cycle = _cycle_s(msg, per_message.get(message), _sub(where, f"messages.{message}"))
        stale = _number(entry.get("stale_s", STALE_CYCLES * cycle), f"{key} stale_s")
        if not 0.0 < stale <= 1.0:
            raise ConfigError(f"{key} stale_s = {stale} must be in (0, 1] s")
        policy = entry.get("policy", "extrapolate" if cycle > 1.05 * TICK_S else "hold")
        if policy not in POLICIES:
            raise ConfigError(f"{key} policy = {policy!r}: one of {', '.join(POLICIES)}")
        sign = entry.get("sign_signal")
        if sign is not None and (not isinstance(sign, str)
                                 or sign not in [x.name for x in msg.signals]):
            raise ConfigError(f"{key} sign_signal {sign!r}: message {message} has no such signal")
        own_range = map_range(entry["range"], key) if "range" in entry else None
        inputs.append(MappedInput(name, group, message, signal, unit, factor * scale, offset, stale,
                                  cycle, policy, sign, own_range))
        used.setdefault(message, msg)
    for name in per_message:
        if name not in used:
            raise ConfigError(f"{where}.messages.{name}: no mapped input is in that message")
    messages = []
    for name, msg in used.items():
        own = per_message.get(name, {})
        if not isinstance(own, dict) or set(own) - {"protection", "cycle_s"}:
            raise ConfigError(f"{where}.messages.{name} takes only protection = \"...\" and "
                              "cycle_s")
        protection = _protection(own.get("protection", default_protection),
                                 f"{where}.messages.{name} protection")
        data_id, brand = 0, None
        if protection == "vehcan":
            data_id = _data_id(msg, f"{where}.messages.{name}")
        elif protection == "opendbc":
            from .brands import brand_check

            brand = brand_check(brand_dbc, name, f"{where}.messages.{name}")
        from .codec import frame_key

        messages.append(MappedMessage(name, frame_key(msg.frame_id, msg.is_extended_frame),
                                      msg.length, _cycle_s(msg, own, _sub(where, f"messages.{name}")),
                                      protection, data_id, brand))
    from .signal_map_checks import check_map     # the map against its DBC: units, signs, ranges

    check_map(table, inputs, messages, db, where)
    return SignalMap(path, tuple(inputs), frozenset(absent), tuple(messages), db, drivetrain)


def _sub(where: str, key: str) -> str:
    """'[inputs]', 'messages.X' -> '[inputs.messages.X]' (and 'FILE: [inputs]' likewise)."""
    return f"{where[:-1]}.{key}]" if where.endswith("]") else f"{where}.{key}"


def _cycle_s(msg, own, where: str) -> float:
    """The message's cycle time, s: the map's ``cycle_s``, else the DBC's GenMsgCycleTime; a
    message with neither is refused (staleness, the between-frames policy and the counter's
    continuity all rest on it, and most catalogue DBCs leave it out)."""
    if isinstance(own, dict) and "cycle_s" in own:
        value = _number(own["cycle_s"], f"{where} cycle_s")
        if not 0.001 <= value <= 1.0:
            raise ConfigError(f"{where} cycle_s = {value} must be in 0.001..1 s")
        return value
    if msg.cycle_time:
        return msg.cycle_time / 1000.0
    raise ConfigError(f"{where}: the DBC gives no cycle time (GenMsgCycleTime) for {msg.name}: "
                      f"give it as cycle_s = ... (s) in that table")


def load_map_file(path: Path, *, wheel_radius: float, database=None) -> SignalMap:
    """A signal map kept in a file of its own (its [inputs] table), e.g. vehcan's own bus."""
    import tomllib

    try:
        table = tomllib.loads(Path(path).read_text(encoding="utf-8")).get("inputs")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path}: {' '.join(str(exc).split())}") from None
    return load_signal_map(table, base_dir=Path(path).parent, wheel_radius=wheel_radius,
                           where=f"{path}: [inputs]", database=database)


def native_order(path: Path) -> dict[str, tuple[str, ...]]:
    """Group -> its signals in input order, from a map whose groups are one message each, named
    as the group (vehcan's own bus): what `vehcan.can.ingest` assembles samples from."""
    import tomllib

    table = tomllib.loads(Path(path).read_text(encoding="utf-8"))["inputs"]
    order: dict[str, list[str]] = {g: [] for g in GROUPS}
    for name in inputs_of("in_wheel"):
        group = INPUT_NAMES[name][0]
        message, signal = table[name]["signal"].split(".")
        if message != group:
            raise ConfigError(f"{path}: [inputs.{name}] is in {message}, not in {group}")
        order[group].append(signal)
    return {g: tuple(s) for g, s in order.items()}


def _load_dbc(path: Path, where: str):
    import cantools

    if not path.is_file():
        raise ConfigError(f"{where} dbc: {path} is not a file")
    try:
        return cantools.database.load_file(str(path), strict=False)
    except Exception as exc:      # noqa: BLE001 - cantools raises several types for a bad file
        text = " ".join(str(exc).split())[:200]
        raise ConfigError(f"{where} dbc: {path} is not a readable DBC ({text})") from None


def _signal(text, key: str, db) -> tuple[str, str]:
    if not isinstance(text, str) or text.count(".") != 1:
        raise ConfigError(f"{key} signal must be \"MESSAGE.SIGNAL\", not {text!r}")
    message, signal = text.split(".")
    try:
        msg = db.get_message_by_name(message)
    except KeyError:
        raise ConfigError(f"{key} signal {text!r}: the DBC has no message {message!r}") from None
    names = [s.name for s in msg.signals]
    if signal not in names:
        shown = ", ".join(names[:12]) + (" ..." if len(names) > 12 else "")
        raise ConfigError(f"{key} signal {text!r}: message {message} has no signal {signal!r} "
                          f"(it has: {shown})")
    if msg.is_multiplexed():
        raise ConfigError(f"{key} signal {text!r}: multiplexed messages are not supported")
    return message, signal


def _number(value, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{key} must be a finite number, not {value!r}")
    return float(value)


def _protection(value, key: str) -> str:
    if value not in PROTECTIONS:
        raise ConfigError(f"{key} = {value!r}: one of {', '.join(PROTECTIONS)}")
    return value


def _data_id(msg, where: str) -> int:
    from .codec import data_id_of

    try:
        return data_id_of(msg)
    except Exception:       # noqa: BLE001 - any reason it has none
        raise ConfigError(f"{where}: protection \"vehcan\" needs the message's data ID in the "
                          "DBC (the DataID attribute of dbc/E2E.md)") from None
