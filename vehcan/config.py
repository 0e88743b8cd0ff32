"""Estimator configuration: a vehicle's spec sheet, its sensors' noise, and per-module tuning.

Loaded from TOML into frozen dataclasses with strict validation: an unknown key, a missing value,
a value of the wrong type, out of a real vehicle's range or inconsistent with the others
(`vehcan.config_checks`) is a one-line `ConfigError` that names the key. No tyre coefficients, no
road friction. The file must be a regular file of at most `MAX_CONFIG_BYTES`, UTF-8 (a BOM is
accepted); a FIFO, a device or a directory is refused without reading from it. Reading the file
and turning its tables into typed values strictly is `vehcan.config_toml`.
"""
from __future__ import annotations

import ipaddress
import re
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .config_checks import sensor_problem, tuning_problem, vehicle_problem
# reading the file and its tables strictly; ConfigError, MAX_CONFIG_BYTES and read_regular_file
# are re-exported: `from vehcan.config import ConfigError, read_regular_file` goes on working
from .config_toml import (MAX_CONFIG_BYTES, ConfigError, _build, _one_line,  # noqa: F401
                          _read_toml, _shown, _table, _typed, read_regular_file)
from .data import DEFAULT_CONFIG  # config/vehicle_midsize.toml, shipped inside the package
from .errors import VehcanError


@dataclass(frozen=True, kw_only=True)
class VehicleConfig:
    """Spec-sheet values (SI). CG distances are of the whole vehicle unless named sprung."""

    mass_nominal: float             # kg
    sprung_mass_nominal: float      # kg
    unsprung_mass: float            # kg per corner
    cg_to_front_axle: float         # m
    cg_to_rear_axle: float          # m
    cg_height: float                # m
    sprung_cg_height: float         # m
    track_front: float              # m
    track_rear: float               # m
    roll_centre_height_front: float  # m
    roll_centre_height_rear: float   # m
    yaw_inertia: float              # kg m^2
    roll_inertia: float             # kg m^2
    pitch_inertia: float            # kg m^2
    spring_front: float             # N/m
    spring_rear: float              # N/m
    damper_front: float             # N s/m
    damper_rear: float              # N s/m
    antiroll_front: float           # N m/rad
    antiroll_rear: float            # N m/rad
    tyre_vertical_stiffness: float  # N/m
    wheel_radius_dynamic: float     # m
    wheel_radius_loaded: float      # m
    wheel_inertia: float            # kg m^2
    steering_ratio: float           # 1
    tyre_unloaded_radius: float     # m
    drag_area: float = 0.0          # m^2, Cd * A (aerodynamic drag at 1.2 kg/m^3 air)
    rolling_resistance_coefficient: float  # 1, tyre label value (rolling moment / (Fz R0))

    def __post_init__(self) -> None:
        why = vehicle_problem(self)
        if why:
            raise ConfigError(f"[vehicle] {why}")

    def loaded_radius(self, fz: np.ndarray) -> np.ndarray:
        """Loaded radius (m) at loads ``fz`` (N): unloaded radius less the tyre's deflection."""
        return self.tyre_unloaded_radius - np.maximum(fz, 0.0) / self.tyre_vertical_stiffness

    @property
    def wheelbase(self) -> float:
        return self.cg_to_front_axle + self.cg_to_rear_axle

    @property
    def sprung_cg_to_front_axle(self) -> float:
        """m: the unsprung masses sit on the axles, so the sprung CG follows from the vehicle CG."""
        m_u2 = 2.0 * self.unsprung_mass
        return (self.mass_nominal * self.cg_to_front_axle - m_u2 * self.wheelbase) / self.sprung_mass_nominal

    def roll_stiffness(self) -> tuple[float, float]:
        """(front, rear) suspension roll stiffness, N m/rad: springs at the track plus the bars."""
        return (0.5 * self.spring_front * self.track_front**2 + self.antiroll_front,
                0.5 * self.spring_rear * self.track_rear**2 + self.antiroll_rear)

    def _series_damping_factor(self, spring: float) -> float:
        """A damper across the suspension spring, in series with the tyre: at body frequencies
        (far below wheel hop) its effect on the body is reduced by (k_t / (k_s + k_t))^2."""
        k_t = self.tyre_vertical_stiffness
        return (k_t / (spring + k_t)) ** 2

    def roll_damping(self) -> tuple[float, float]:
        """(front, rear) roll damping of the body relative to the road, N m s/rad."""
        return (0.5 * self.damper_front * self.track_front**2 * self._series_damping_factor(self.spring_front),
                0.5 * self.damper_rear * self.track_rear**2 * self._series_damping_factor(self.spring_rear))

    def roll_stiffness_to_road(self) -> float:
        """N m/rad: each axle's suspension in series with its tyres (the body rolls against both)."""
        kf, kr = self.roll_stiffness()
        tf = 0.5 * self.tyre_vertical_stiffness * self.track_front**2
        tr = 0.5 * self.tyre_vertical_stiffness * self.track_rear**2
        return kf * tf / (kf + tf) + kr * tr / (kr + tr)

    def pitch_stiffness_to_road(self) -> float:
        """N m/rad about the sprung CG: springs in series with tyres, per axle."""
        a_s = self.sprung_cg_to_front_axle
        b_s = self.wheelbase - a_s
        kf = 2.0 * self.spring_front * self.tyre_vertical_stiffness / (self.spring_front + self.tyre_vertical_stiffness)
        kr = 2.0 * self.spring_rear * self.tyre_vertical_stiffness / (self.spring_rear + self.tyre_vertical_stiffness)
        return kf * a_s**2 + kr * b_s**2

    def pitch_damping(self) -> float:
        a_s = self.sprung_cg_to_front_axle
        b_s = self.wheelbase - a_s
        return 2.0 * (self.damper_front * a_s**2 * self._series_damping_factor(self.spring_front)
                      + self.damper_rear * b_s**2 * self._series_damping_factor(self.spring_rear))


@dataclass(frozen=True, kw_only=True)
class SensorConfig:
    gyro_var: float = 0.01            # (rad/s)^2
    accel_var: float = 0.0003475      # (m/s^2)^2
    wheel_speed_var: float = 1e-4     # (rad/s)^2
    torque_var: float = 4.0           # (N m)^2
    #: inputs this car lacks by design (`vehcan.inputs.INPUT_NAMES`), e.g. the production sensor
    #: set's ["accel_z", "roll_rate", "pitch_rate"]; with [inputs], its absent ones are added
    absent: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        from .inputs import INPUT_NAMES

        for name in self.absent:
            if name not in INPUT_NAMES:
                raise ConfigError(f"[sensors] absent: unknown input {name!r} "
                                  f"(inputs: {', '.join(INPUT_NAMES)})")
        why = sensor_problem(self)
        if why:
            raise ConfigError(f"[sensors] {why}")




def channel_problem(interface: str, channel: str) -> str:
    """'' if ``channel`` can name a bus of ``interface``, else why not (checked before any bus is
    opened: a name the kernel would refuse, a group that is not multicast)."""
    if not channel:
        return "must not be empty"
    if interface == "socketcan":
        # a Linux network interface name: IFNAMSIZ is 16 bytes with the terminating NUL
        if len(channel.encode()) > 15 or channel in (".", "..") or re.search(r"[\s/:]", channel):
            return (f"{channel!r} is not a network interface name (at most 15 characters, no "
                    "blank, '/' or ':'), e.g. vcan0 or can0")
    elif interface == "udp_multicast":
        try:
            multicast = ipaddress.ip_address(channel).is_multicast
        except ValueError:
            multicast = False
        if not multicast:
            return (f"{channel!r} is not a multicast group address (224.0.0.0/4 or ff00::/8), e.g. "
                    "239.74.163.2")
    return ""


@dataclass(frozen=True, kw_only=True)
class ServiceConfig:
    """How the daemon runs: which bus, which DBC, where it keeps state."""

    interface: str = "socketcan"          # socketcan | udp_multicast | virtual | any python-can one
    channel: str = "vcan0"                # vcan0 / can0, a multicast group, a virtual name, or the
                                          # interface's own (PCAN_USBBUS1, 0, ...)
    dbc: str = ""                         # path of the DBC ("" = the one shipped with vehcan);
                                          # relative to the configuration file's directory
    state_directory: str = "/var/lib/vehcan"   # persisted state (systemd StateDirectory)
    bitrate: int = 0                      # bit/s; 0: the interface's (device's) own setting
    fd: bool = False                      # CAN FD
    # further keywords of the python-can interface (data_bitrate, serial, host, port, ...)
    bus_options: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        from .can.interfaces import InterfaceError, check_interface

        try:
            check_interface(self.interface)
        except InterfaceError as exc:
            raise ConfigError(f"[service] interface: {exc}") from None
        why = channel_problem(self.interface, self.channel)
        if why:
            raise ConfigError(f"[service] channel {why}")
        try:
            self.bus_settings()
        except InterfaceError as exc:
            raise ConfigError(f"[service] {exc}") from None

    def bus_settings(self, channel: str | None = None):
        """The file's bus as `vehcan.can.interfaces.BusSettings` (``channel`` overrides)."""
        from .can.interfaces import BusSettings

        return BusSettings(self.interface, channel or self.channel, self.bitrate or None,
                           self.fd, tuple(self.bus_options.items()))


@dataclass(frozen=True, kw_only=True)
class EstimatorConfig:
    vehicle: VehicleConfig
    sensors: SensorConfig = SensorConfig()
    service: ServiceConfig = ServiceConfig()
    tuning: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: the [inputs] signal map as written (empty: vehcan's own bus) and the directory its
    #: relative DBC path is taken from (`vehcan.can.signal_map`)
    inputs: dict[str, Any] = field(default_factory=dict)
    base_dir: Path = Path(".")
    #: [drivetrain]: the layout of the car's torque path (`vehcan.estimators.drivetrain`)
    drivetrain: Any = None
    #: [tolerances]: what the spec sheet may get wrong (`vehcan.estimators.tolerances`)
    tolerances: Any = None

    @property
    def tolerance_config(self):
        """[tolerances] as a `ToleranceConfig` (the documented defaults when the file has none)."""
        from .estimators.tolerances import ToleranceConfig

        return self.tolerances if self.tolerances is not None else ToleranceConfig()

    @property
    def drivetrain_config(self):
        """[drivetrain] as a `DrivetrainConfig` (in-wheel motors when the file has none)."""
        from .estimators.drivetrain import DrivetrainConfig

        return self.drivetrain if self.drivetrain is not None else DrivetrainConfig()

    @property
    def absent_inputs(self) -> frozenset[str]:
        """Inputs the car lacks by design: [sensors] absent and the [inputs] map's absent ones."""
        mapped = {name for name, entry in self.inputs.items()
                  if isinstance(entry, dict) and entry.get("absent") is True}
        return frozenset(self.sensors.absent) | mapped

    def signal_map(self):
        """The [inputs] section checked against its DBC (`load_signal_map`), or None when the
        inputs come on vehcan's own bus."""
        if not self.inputs:
            return None
        from .can.signal_map import load_signal_map

        return load_signal_map(self.inputs, base_dir=self.base_dir,
                               wheel_radius=self.vehicle.wheel_radius_dynamic,
                               drivetrain=self.drivetrain_config)

    def tuning_for(self, module: str, cls):
        """Build ``cls`` (a module's frozen tuning dataclass) with overrides from [tuning.<module>].
        Each value must have its field's type: a number (int or float, not a bool, not NaN) for a
        float field."""
        overrides = self.tuning.get(module, {})
        for key in overrides:
            moved = _MOVED.get((module, key))
            if moved:
                raise ConfigError(f"[tuning.{module}] {key} has moved: set {moved} instead")
        values = _typed_fields(overrides, cls, f"[tuning.{module}]")
        defaults = {f.name: f.default for f in fields(cls)}
        for key, value in values.items():
            why = tuning_problem(module, key, value, defaults[key])
            if why:
                raise ConfigError(f"[tuning.{module}] {why}")
        try:
            return cls(**values)
        except VehcanError as exc:
            raise ConfigError(f"[tuning.{module}] {exc}") from None
        except (TypeError, ValueError, ArithmeticError) as exc:
            raise ConfigError(f"[tuning.{module}] {_one_line(exc)}") from None


def _typed_fields(table: dict[str, Any], cls, where: str) -> dict[str, Any]:
    """``table``'s values checked against the fields of dataclass ``cls`` (``where``: the table,
    for the errors): an unknown key or a value not of its field's type is a ConfigError."""
    kinds = {f.name: f.type for f in fields(cls)}
    values = {}
    for key, value in table.items():
        if key not in kinds:
            raise ConfigError(f"{where} unknown key {key!r} (allowed: {', '.join(sorted(kinds))})")
        values[key] = _typed(f"{where} {key}", value, kinds[key])
    return values


#: tuning keys that became keys of another table: (module, key) -> where they are now
_MOVED = {("mass", "radius_tolerance"): "[tolerances] rolling_radius (the same 1-sigma, relative)"}

_SECTIONS = ("vehicle", "sensors", "service", "tuning", "inputs", "drivetrain", "car",
             "tolerances")


def _tolerances(table: dict[str, Any], path: Path):
    """[tolerances] as a `ToleranceConfig`: numbers, 0 allowed (a value known exactly)."""
    from .estimators.tolerances import ToleranceConfig

    if not table:
        return None
    try:
        return ToleranceConfig(**_typed_fields(table, ToleranceConfig, f"{path}: [tolerances]"))
    except VehcanError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def _drivetrain(table: dict[str, Any], path: Path):
    """[drivetrain] as a `DrivetrainConfig`: ``kind`` a string, the rest numbers."""
    from .estimators.drivetrain import DrivetrainConfig

    if not table:
        return None
    names = {f.name for f in fields(DrivetrainConfig)}
    for key, value in table.items():
        if key not in names:
            raise ConfigError(f"{path}: [drivetrain] unknown key {key!r} "
                              f"(allowed: {', '.join(sorted(names))})")
        if key == "kind" and not isinstance(value, str):
            raise ConfigError(f"{path}: [drivetrain] kind must be a string, not {_shown(value)}")
    try:
        return DrivetrainConfig(**table)
    except VehcanError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def load_config(path: Path | str = DEFAULT_CONFIG) -> EstimatorConfig:
    path = Path(path)
    raw = _read_toml(path)
    for section in raw:
        if section not in _SECTIONS:
            raise ConfigError(f"{path}: unknown section [{section}] "
                              f"(allowed: {', '.join(_SECTIONS)})")
    if "vehicle" not in raw:
        raise ConfigError(f"{path}: section [vehicle] is missing")
    vehicle = _build(VehicleConfig, _table(raw, "vehicle", path), "vehicle", path)
    sensors = _build(SensorConfig, _table(raw, "sensors", path), "sensors", path)
    tuning = _table(raw, "tuning", path)
    for module, table in tuning.items():
        if not isinstance(table, dict):
            raise ConfigError(f"{path}: [tuning] must hold one table per module, e.g. [tuning.mass]; "
                              f"{module} = {_shown(table)} is not one")
    service_raw = dict(_table(raw, "service", path))
    allowed = {f.name for f in fields(ServiceConfig)}
    for key, value in service_raw.items():
        if key not in allowed:
            raise ConfigError(f"{path}: [service] unknown key {key!r} (allowed: {', '.join(sorted(allowed))})")
        if key == "bitrate":
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f"{path}: [service] bitrate must be an integer bit/s (e.g. "
                                  f"500000; 0 = the interface's setting), not {_shown(value)}")
        elif key == "fd":
            if not isinstance(value, bool):
                raise ConfigError(f"{path}: [service] fd must be true or false, not {_shown(value)}")
        elif key == "bus_options":
            if not isinstance(value, dict) or not all(
                    isinstance(v, (str, int, float, bool)) for v in value.values()):
                raise ConfigError(f"{path}: [service] bus_options must be a table of python-can "
                                  "keywords with string, number or boolean values, e.g. "
                                  "bus_options = { data_bitrate = 2000000 }")
        elif not isinstance(value, str):
            raise ConfigError(f"{path}: [service] {key} must be a string, not {_shown(value)}")
    if service_raw.get("dbc") and not Path(service_raw["dbc"]).is_absolute():
        # relative to the file that names it, so that the same file means the same DBC from
        # any working directory (`check-config` in a shell, `run` under systemd in /)
        service_raw["dbc"] = str(path.parent / service_raw["dbc"])
    try:
        service = ServiceConfig(**service_raw)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    # Tuning sections are checked here too, so that a misspelt tuning key fails at load time.
    from .estimators.tuning import TUNING_SECTIONS

    for module in tuning:
        if module not in TUNING_SECTIONS:
            raise ConfigError(f"{path}: unknown section [tuning.{module}] "
                              f"(allowed: {', '.join(sorted(TUNING_SECTIONS))})")
    inputs = _table(raw, "inputs", path)
    drivetrain = _drivetrain(_table(raw, "drivetrain", path), path)
    tolerances = _tolerances(_table(raw, "tolerances", path), path)
    if "car" in raw:                  # a car profile's description (`vehcan.cars`)
        from .cars import check_car_table

        check_car_table(_table(raw, "car", path), path)
    config = EstimatorConfig(vehicle=vehicle, sensors=sensors, service=service, tuning=tuning,
                             inputs=inputs, base_dir=path.parent, drivetrain=drivetrain,
                             tolerances=tolerances)
    try:
        for module, cls in TUNING_SECTIONS.items():
            config.tuning_for(module, cls)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    return config
