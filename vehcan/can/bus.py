"""Open the CAN bus by python-can configuration: socketcan (vcan0/can0, production), udp_multicast
(cross-process virtual CAN on this host's loopback; `vehcan.can.udp_loopback`), udp_multicast_lan
(python-can's udp_multicast as it is: onto the LAN), virtual (in-process), and any other interface
python-can knows (pcan, kvaser, vector, ...; `vehcan.can.interfaces`). Reading bus logs is
`vehcan.can.logs`, whose public names are re-exported here."""
from __future__ import annotations

import logging
import socket

from ..errors import VehcanError
from .interfaces import NATIVE, BusSettings, missing_driver_hint
# log reading, re-exported: `from vehcan.can.bus import read_log, LogError` goes on working
from .logs import (CAN_ERR_FLAG, CSV_HEADER, MAX_LINE, LogError, LogInfo,  # noqa: F401
                   MixedChannelsError, check_log_file, read_log)

INTERFACES = NATIVE                # vehcan's own; `interfaces.all_interfaces` for every one
DEFAULT_CHANNEL = {"socketcan": "vcan0", "udp_multicast": "239.74.163.2",
                   "udp_multicast_lan": "239.74.163.2", "virtual": "vehcan"}
RCVBUF_BYTES = 4 * 1024 * 1024     # rides through VM stalls of ~1 s at 2 kframes/s

log = logging.getLogger(__name__)


class BusError(VehcanError):
    """The bus cannot be opened (missing kernel support, no such device, bad settings)."""


def socketcan_available() -> tuple[bool, str]:
    """Whether this kernel supports AF_CAN, and if not, why."""
    if not hasattr(socket, "AF_CAN"):
        return False, "this Python has no AF_CAN support"
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        s.close()
    except OSError as exc:
        return False, f"the kernel has no SocketCAN ({exc.strerror})"
    return True, ""


def open_bus(interface: str, channel: str | None = None, *, bitrate: int | None = None,
             fd: bool = False, options=()):
    """A python-can bus; `BusError` (one line, naming a missing driver) if it cannot be opened.
    ``interface``: one of `interfaces.all_interfaces`; ``bitrate`` bit/s, ``fd`` and ``options``
    ((key, value) pairs of python-can keywords) as `interfaces.BusSettings`. udp_multicast is
    bound to the loopback (`vehcan.can.udp_loopback`: nothing leaves this host); both
    udp_multicast variants warn on stderr (the log) when other hosts could be reached, i.e. when
    this process is not in a private network namespace (`lan_interfaces`)."""
    try:
        settings = BusSettings(interface, channel, bitrate, bool(fd), tuple(options))
    except VehcanError as exc:
        raise BusError(str(exc)) from None
    if interface not in NATIVE:
        return _open_python_can(settings)
    import can

    channel = channel or DEFAULT_CHANNEL[interface]
    if interface == "socketcan":
        ok, why = socketcan_available()
        if not ok:
            raise BusError(f"socketcan: {why}; use --interface virtual, or udp_multicast")
    try:
        if interface == "udp_multicast":
            from .udp_loopback import LoopbackMulticastBus, check_group

            if settings.keywords():
                raise BusError("udp_multicast (vehcan's, on the loopback) takes no bitrate, fd or "
                               "bus options")
            check_group(channel)
            bus = LoopbackMulticastBus(channel)
        else:
            bus = can.Bus(interface=interface.removesuffix("_lan"), channel=channel,
                          receive_own_messages=False, **settings.keywords())
    except (OSError, can.CanError, ValueError, TypeError) as exc:
        raise BusError(f"cannot open {interface} channel {channel}: {exc}") from None
    if interface.startswith("udp_multicast"):
        _warn_if_not_private(interface, channel)
    _enlarge_receive_buffer(bus)
    return bus


def _open_python_can(settings: BusSettings):
    """Any interface python-can knows but vehcan has no special handling for. A failure of any
    kind (python-can's backends raise OSError, ImportError, NameError, TypeError ... when their
    vendor library is missing) is one `BusError` line with what the interface needs; the
    backends' own import-time warnings are kept off the log (their gist is in that line)."""
    import can

    quiet = logging.getLogger("can")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)
    try:
        return can.Bus(interface=settings.interface, channel=settings.channel,
                       **settings.keywords())
    except Exception as exc:      # noqa: BLE001 - a third-party backend on any machine: one line
        detail = " ".join(str(exc).split())[:200].rstrip(".") or type(exc).__name__
        raise BusError(f"cannot open {settings.describe()}: {detail}"
                       f"{missing_driver_hint(settings.interface)}") from None
    finally:
        quiet.setLevel(level)


def _warn_if_not_private(interface: str, channel: str) -> None:
    lan = lan_interfaces()
    if not lan:
        return
    up = ", ".join(lan[:4]) + (" ..." if len(lan) > 4 else "")
    if interface == "udp_multicast":
        log.warning("udp_multicast %s: not in a private network namespace (up: %s); the frames "
                    "stay on this host (loopback, TTL 0), but every process on it can read and "
                    "inject them", channel, up)
    else:
        log.warning("udp_multicast_lan %s: CAN FRAMES GO OUT ON THE LAN (up: %s; TTL 1): every "
                    "host on this network segment can read and inject them; use udp_multicast "
                    "to stay on this host", channel, up)


_SIOCGIFFLAGS = 0x8913
_IFF_UP, _IFF_LOOPBACK = 0x1, 0x8


def lan_interfaces() -> list[str]:
    """The network interfaces of this process's network namespace that are up and not a
    loopback: none inside a private namespace such as `sim_ecu.hil`'s. Read from the kernel for
    this namespace (``if_nameindex`` and the SIOCGIFFLAGS ioctl): /sys/class/net shows the
    namespace that mounted /sys, which inside ``unshare -n`` is still the host's. An interface
    whose flags cannot be read counts as up."""
    try:
        names = [name for _, name in socket.if_nameindex()]
    except OSError:
        return []
    out = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for name in names:
            flags = _IFF_UP
            try:
                import fcntl
                import struct

                req = struct.pack("16sH", name.encode()[:15], 0)
                flags = struct.unpack("16sH", fcntl.ioctl(sock.fileno(), _SIOCGIFFLAGS, req)[:18])[1]
            except (OSError, ImportError):
                pass
            if flags & _IFF_UP and not flags & _IFF_LOOPBACK:
                out.append(name)
    return out


def _enlarge_receive_buffer(bus) -> None:
    """Best effort: the kernel default keeps only ~256 datagrams/frames through a stall."""
    for attr in ("socket", "_multicast"):
        obj = getattr(bus, attr, None)
        sock = getattr(obj, "_socket", obj)
        if isinstance(sock, socket.socket):
            try:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
            except OSError:
                pass


def send_frame(bus, frame_id: int, data: bytes, *, extended: bool = False) -> None:
    """Send one data frame (a standard ID; ``extended``: a 29-bit one) without blocking; raises
    ``SendError`` when the bus refuses it (ENOBUFS, bus-off, queue full), which the loop counts
    and survives. More than 8 bytes go out as a CAN FD frame."""
    import can

    try:
        bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=extended,
                             is_fd=len(data) > 8), timeout=0.0)
    except (can.CanError, OSError) as exc:
        raise SendError(str(exc)) from None


class SendError(VehcanError):
    """A frame could not be sent."""
