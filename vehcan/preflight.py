"""The start-up checks of `vehcan run`, in one place, so that `vehcan check-config` checks exactly
what `run` checks.

In order: the configuration (`load_config`: syntax, keys, types, ranges, physical cross-checks),
the estimators built from it (`Strategy`), the DBC it names (a regular file, loaded by `Codec`),
every input and output message vehcan needs in it (`Ingest` and `Publisher` built on it, and
one status frame encoded), the bus interface and channel, and the state directory. The first
failure is a one-line `VehcanError` (`ConfigError` for the file's contents).

What depends on the machine rather than on the file — whether the state directory can be created
and written, whether this kernel has SocketCAN and the CAN device — `run` treats as errors and
`check-config` (``for_run=False``) reports as warnings: the file may be meant for another machine.
`check-config` also warns of a mapped signal's DBC range that looks like a placeholder
(`vehcan.can.signal_ranges`): `run` would reject half its readings, counting them.
"""
from __future__ import annotations

import os
import socket
from dataclasses import dataclass
from pathlib import Path

from .can.bus import BusError, socketcan_available
from .can.interfaces import BusSettings, InterfaceError, check_interface
from .can.codec import DEFAULT_DBC, Codec
from .can.ingest import INPUTS, Ingest
from .can.publish import OUTPUTS, Publisher
from .can.signal_map import SignalMap
from .config import (DEFAULT_CONFIG, ConfigError, EstimatorConfig, channel_problem, load_config,
                     read_regular_file)
from .daemon.state import check_directory
from .errors import VehcanError
from .estimators.strategy import Strategy
from .estimators.types import Estimates

MAX_DBC_BYTES = 16 << 20      # bytes; vehcan's DBC is ~20 KiB, a large OEM DBC a few MiB


@dataclass(frozen=True, kw_only=True)
class Preflight:
    """What `vehcan run` starts from, every part checked."""

    config_path: Path
    config: EstimatorConfig
    strategy: Strategy
    codec: Codec
    dbc_path: Path
    interface: str
    channel: str | None               # None: the interface's default channel (`open_bus`)
    bus: BusSettings                  # what `open_bus` is given (interface, channel and the rest)
    state_directory: Path | None      # None: the learned mass is not persisted
    signal_map: SignalMap | None = None   # [inputs]: the car's own DBC (None: vehcan's bus)
    #: machine-dependent findings and placeholder DBC ranges (``for_run=False`` only)
    warnings: tuple[str, ...] = ()

    def summary(self) -> str:
        v, t = self.config.vehicle, self.config.tuning
        state = self.state_directory or "not persisted"
        m = self.signal_map
        inputs = ("" if m is None else
                  f"; inputs from {m.dbc} ({len(m.inputs)} signals in {len(m.messages)} messages"
                  + (f", absent: {', '.join(sorted(m.absent))}" if m.absent else "") + ")")
        return (f"{self.config_path}: OK — vehicle {v.mass_nominal:.0f} kg nominal, wheelbase "
                f"{v.wheelbase:.3f} m; estimators built; DBC {self.dbc_path} "
                f"({len(self.codec.by_name)} messages, every input and output present){inputs}; bus "
                f"{self.bus.describe()}; state directory {state}; "
                f"tuning overrides: {', '.join(t) or 'none'}")


def preflight(config_path: Path | str | None = None, *, interface: str | None = None,
              channel: str | None = None, state_dir: str | None = None,
              bitrate: int | None = None, fd: bool = False, bus_options=(),
              for_run: bool = True) -> Preflight:
    """Check everything `vehcan run` needs before it opens the bus. ``interface``, ``channel``,
    ``bitrate``, ``fd``, ``bus_options`` ((key, value) pairs) and ``state_dir`` are the command
    line's overrides of the file's [service] (``state_dir`` 'none' or '' = do not persist; the
    file's bitrate, fd and bus_options apply only to the file's interface). Raises a one-line
    `VehcanError` at the first problem."""
    path = Path(config_path) if config_path is not None else DEFAULT_CONFIG
    config = load_config(path)
    strategy = _strategy(config, path)
    dbc_path = Path(config.service.dbc) if config.service.dbc else DEFAULT_DBC
    codec = _codec(dbc_path, f"{path}: [service] dbc = {dbc_path}" if config.service.dbc
                   else f"the DBC shipped with vehcan ({dbc_path})")
    signal_map = _signal_map(config, path, codec)
    bus = _bus(config, interface, channel, bitrate, fd, tuple(bus_options))
    bus_interface, bus_channel = bus.interface, bus.channel
    warnings: list[str] = []
    state = state_dir if state_dir is not None else config.service.state_directory
    directory = None if state in ("", "none") else Path(state)
    if directory is not None:
        if for_run:
            check_directory(directory)
        else:
            warnings += _state_directory_warnings(directory)
    if not for_run:
        warnings += _bus_warnings(bus_interface, bus_channel)
        if signal_map is not None:          # a catalogue DBC's placeholder ranges
            from .can.signal_ranges import range_warnings

            warnings += [f"{path}: {w}" for w in range_warnings(signal_map)]
    return Preflight(config_path=path, config=config, strategy=strategy, codec=codec,
                     dbc_path=dbc_path, interface=bus_interface, channel=bus_channel, bus=bus,
                     state_directory=directory, signal_map=signal_map, warnings=tuple(warnings))


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _strategy(config: EstimatorConfig, path: Path) -> Strategy:
    """The estimators, built as `run` builds them. The configuration's checks keep the numbers
    in range, so an arithmetic failure here is a combination they did not foresee: still the
    file's problem, reported as such."""
    try:
        return Strategy(config)
    except VehcanError as exc:
        raise ConfigError(f"{path}: {_one_line(exc)}") from None
    except (ValueError, ArithmeticError) as exc:
        raise ConfigError(f"{path}: the estimators cannot be built from these values "
                          f"({type(exc).__name__}: {_one_line(exc)})") from None


def _signal_map(config: EstimatorConfig, path: Path, codec: Codec) -> SignalMap | None:
    """The [inputs] map against the car's DBC, and its messages apart from vehcan's outputs (a car
    message with the identifier of an estimate frame would be read as our own echo)."""
    try:
        signal_map = config.signal_map()
    except ConfigError as exc:
        raise ConfigError(f"{path}: {_one_line(exc)}") from None
    if signal_map is None:
        kind = config.drivetrain_config.kind
        if kind != "in_wheel":
            raise ConfigError(f"{path}: [drivetrain] kind = \"{kind}\" needs its motor torque and "
                              "brake pressures mapped in [inputs]: vehcan's own bus carries the "
                              "wheel torques of in-wheel motors only")
        return None
    own = {codec.by_name[name].key: name for name in OUTPUTS}
    for m in signal_map.messages:
        if m.key in own:
            raise ConfigError(f"{path}: [inputs] message {m.name} has the identifier of vehcan's "
                              f"output {own[m.key]} (0x{m.key & 0x1FFFFFFF:X}): give vehcan's "
                              "outputs other identifiers in [service] dbc")
    return signal_map


def _codec(dbc_path: Path, where: str) -> Codec:
    """The DBC loaded, and checked to hold every message vehcan receives and sends, with the
    signals it expects (what `Service` builds on it: `Ingest`, `Publisher`, one encoded status)."""
    try:
        read_regular_file(dbc_path, limit=MAX_DBC_BYTES, what="DBC")
        codec = Codec(dbc_path)
    except VehcanError as exc:
        raise ConfigError(f"{where}: {_one_line(exc).removeprefix(f'{dbc_path}: ')}") from None
    missing = [name for name in (*INPUTS, *OUTPUTS) if name not in codec.by_name]
    if missing:
        raise ConfigError(f"{where}: no {', '.join(missing)} message; vehcan needs the inputs "
                          f"{', '.join(INPUTS)} and the outputs {', '.join(OUTPUTS)}")
    try:
        Ingest(codec)
        Publisher(codec).frames(Estimates(), {})
    except (VehcanError, KeyError, ValueError, TypeError) as exc:
        raise ConfigError(f"{where}: vehcan cannot use its messages ({_one_line(exc)})") from None
    return codec


def _bus(config: EstimatorConfig, interface: str | None, channel: str | None,
         bitrate: int | None, fd: bool, options: tuple) -> BusSettings:
    """The bus `run` opens: the command line's interface, else the file's (a command-line
    interface without a channel takes that interface's default channel; the file's bitrate, fd
    and bus options go with the file's interface, the command line's over them)."""
    service = config.service
    if interface is None or interface == service.interface:
        base = service.bus_settings()
        bus_interface = service.interface
        bus_channel = channel or (service.channel if interface is None else None)
        file_opts = dict(base.options)
        bus_bitrate = bitrate if bitrate is not None else base.bitrate
        bus_fd = fd or base.fd
    else:
        bus_interface, bus_channel, file_opts, bus_bitrate, bus_fd = interface, channel, {}, bitrate, fd
    try:
        check_interface(bus_interface)
    except InterfaceError as exc:
        raise BusError(f"--interface: {exc}") from None
    if channel is not None:
        why = channel_problem(bus_interface, channel)
        if why:
            raise BusError(f"--channel {why}")
    merged = {**file_opts, **dict(options)}
    try:
        return BusSettings(bus_interface, bus_channel, bus_bitrate, bus_fd, tuple(merged.items()))
    except InterfaceError as exc:
        raise BusError(str(exc)) from None


def _state_directory_warnings(directory: Path) -> list[str]:
    """check-config's version of `check_directory`: nothing created, findings as warnings."""
    note = ("checked on this machine only; where vehcan runs under systemd, StateDirectory=vehcan "
            "creates it")
    if directory.exists():
        if not directory.is_dir():
            return [f"state directory {directory} is not a directory ({note})"]
        if not os.access(directory, os.W_OK | os.X_OK):
            return [f"state directory {directory} is not writable by this user ({note})"]
        return []
    parent = directory.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not (parent.is_dir() and os.access(parent, os.W_OK | os.X_OK)):
        return [f"state directory {directory} does not exist and this user cannot create it "
                f"({note})"]
    return []


def _bus_warnings(interface: str, channel: str | None) -> list[str]:
    """Whether `run` could open this bus on this machine (check-config only: run finds out)."""
    if interface != "socketcan":
        return []
    ok, why = socketcan_available()
    if not ok:
        return [f"socketcan: {why} (checked on this machine only; `vehcan run` here would stop)"]
    name = channel or "vcan0"
    try:
        socket.if_nametoindex(name)
    except OSError:
        return [f"socketcan: no network interface {name} on this machine (checked here only)"]
    return []
