"""Which CAN interfaces vehcan opens, and how a bus is described.

vehcan's own four (`NATIVE`) keep their special handling in `vehcan.can.bus`: socketcan (the
production path), udp_multicast bound to the loopback, udp_multicast_lan (python-can's as it is)
and virtual. Every other interface python-can knows — its own list, ``can.VALID_INTERFACES``,
which includes plugins installed beside it — is opened through ``can.Bus`` with the settings of a
`BusSettings`: ``bitrate`` (bit/s), ``fd`` (CAN FD) and any further keyword python-can's
interface takes (``--bus-option KEY=VALUE``, ``[service] bus_options``), e.g. ``data_bitrate`` for
CAN FD, ``host``/``port`` for socketcand, ``serial`` for a Vector or Kvaser device.

Most of these interfaces need a vendor driver or a Python package that vehcan does not install;
`DRIVERS` names what each one needs, so that a bus that cannot be opened says what to install.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..cli_common import argparse_type
from ..errors import VehcanError

#: vehcan's own interfaces (`vehcan.can.bus.open_bus`)
NATIVE = ("socketcan", "udp_multicast", "udp_multicast_lan", "virtual")

#: what an interface needs besides python-can (the missing piece is named when it cannot open)
DRIVERS = {
    "pcan": "PEAK's PCAN-Basic library (Windows: the PEAK driver; Linux: libpcanbasic from "
            "peak-system.com; or use the kernel's peak_usb driver through --interface socketcan)",
    "kvaser": "Kvaser CANlib (Windows: the Kvaser driver; Linux: linuxcan from kvaser.com)",
    "vector": "Vector's XL Driver Library (vxlapi; Windows only)",
    "ixxat": "the IXXAT VCI driver from HMS (Windows)",
    "slcan": "pyserial (pip install pyserial)",
    "serial": "pyserial (pip install pyserial)",
    "seeedstudio": "pyserial (pip install pyserial)",
    "robotell": "pyserial (pip install pyserial)",
    "gs_usb": "pyusb and gs_usb (pip install gs_usb) and libusb",
    "neovi": "python-ics (pip install python-ics) and Intrepid's libicsneo",
    "nican": "National Instruments' NI-CAN driver (Windows, 32-bit Python)",
    "nixnet": "National Instruments' NI-XNET driver and nixnet (pip install nixnet; Windows)",
    "cantact": "cantact (pip install cantact)",
    "canalystii": "canalystii (pip install canalystii)",
    "systec": "SYS TEC's USB-CANmodul driver (Windows)",
    "usb2can": "8devices' USB2CAN driver and pywin32 (Windows)",
    "etas": "ETAS BOA (Windows)",
    "iscan": "the isCAN driver (iscandrv)",
    "neousys": "Neousys' WDT_DIO library (Windows)",
    "socketcand": "a socketcand server to connect to: --bus-option host=HOST --bus-option port=PORT",
}

#: keywords a bus option may not set: vehcan sets them itself
RESERVED_OPTIONS = frozenset({"interface", "bustype", "channel", "bitrate", "fd",
                              "receive_own_messages"})


class InterfaceError(VehcanError):
    """An interface name, or a bus setting, that vehcan cannot use."""


def python_can_interfaces() -> tuple[str, ...]:
    """The interfaces python-can lists (``can.VALID_INTERFACES``: built in and plugins)."""
    import can

    return tuple(sorted(can.VALID_INTERFACES))


def all_interfaces() -> tuple[str, ...]:
    """Every name ``--interface`` accepts: vehcan's own, then python-can's others."""
    return NATIVE + tuple(i for i in python_can_interfaces() if i not in NATIVE)


def check_interface(name: str) -> str:
    """``name`` if it is one of `all_interfaces`, else `InterfaceError` naming what is."""
    if name in NATIVE or name in python_can_interfaces():
        return name
    raise InterfaceError(f"unknown interface {name!r}; valid: {', '.join(all_interfaces())}")


def parse_option_value(text: str):
    """A bus option's value as python-can's keyword wants it: true/false a bool, an integer
    (decimal or 0x hex) an int, a finite decimal number a float, anything else the text."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return int(text, 0)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        return text
    return value if math.isfinite(value) else text


def parse_bus_option(text: str) -> tuple[str, object]:
    """'KEY=VALUE' (``--bus-option``) as (key, typed value); `InterfaceError` if malformed."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key.isidentifier():
        raise InterfaceError(f"bus option {text!r}: expected KEY=VALUE, KEY a python-can keyword "
                             "such as data_bitrate or serial")
    return check_option_key(key), parse_option_value(value)


def check_option_key(key: str) -> str:
    if key in RESERVED_OPTIONS:
        raise InterfaceError(f"bus option {key!r} is set by vehcan itself"
                             + (" (use --bitrate / [service] bitrate)" if key == "bitrate" else
                                " (use --fd / [service] fd)" if key == "fd" else
                                " (use --interface / --channel)" if key in ("interface", "bustype",
                                                                            "channel") else ""))
    return key


@dataclass(frozen=True)
class BusSettings:
    """How to open one bus. ``channel`` None: the interface's default (`vehcan.can.bus`);
    ``bitrate`` None: the interface's (or the device's) setting; ``options``: further python-can
    keywords, as (key, value) pairs."""

    interface: str
    channel: str | None = None
    bitrate: int | None = None
    fd: bool = False
    options: tuple[tuple[str, object], ...] = ()

    def __post_init__(self) -> None:
        check_interface(self.interface)
        if self.bitrate is not None and (isinstance(self.bitrate, bool)
                                         or not isinstance(self.bitrate, int)
                                         or not 1_000 <= self.bitrate <= 8_000_000):
            raise InterfaceError(f"bitrate {self.bitrate!r} must be an integer bit/s within "
                                 "1000..8000000 (e.g. 500000)")
        if self.interface == "socketcan" and self.bitrate is not None:
            raise InterfaceError("socketcan takes its bitrate from the kernel: set it with "
                                 "'ip link set can0 type can bitrate N' (not --bitrate)")
        for key, _ in self.options:
            check_option_key(key)

    def keywords(self) -> dict:
        """The keywords for ``can.Bus`` beyond interface and channel."""
        out = dict(self.options)
        if self.bitrate is not None:
            out["bitrate"] = self.bitrate
        if self.fd:
            out["fd"] = True
        return out

    def describe(self) -> str:
        """e.g. 'pcan PCAN_USBBUS1, 500000 bit/s, CAN FD, data_bitrate=2000000'."""
        parts = [f"{self.interface} {self.channel or '(default channel)'}"]
        if self.bitrate is not None:
            parts.append(f"{self.bitrate} bit/s")
        if self.fd:
            parts.append("CAN FD")
        parts += [f"{k}={v}" for k, v in self.options]
        return ", ".join(parts)


def missing_driver_hint(interface: str) -> str:
    """'; it needs ...' for an interface with a known dependency, else ''."""
    need = DRIVERS.get(interface)
    return f"; the {interface} interface needs {need}" if need else ""


# -- the command line (`vehcan run`, `sim-ecu run`) ---------------------------------------------
def parse_bitrate(text: str) -> int:
    """``--bitrate``: an integer bit/s (decimal or 0x hex) within `BusSettings`' range."""
    try:
        value = int(text, 0)
    except ValueError:
        raise InterfaceError(f"{text!r} is not a bitrate in bit/s (e.g. 500000)") from None
    BusSettings("virtual", bitrate=value)          # the range check, in one place
    return value


interface_type = argparse_type(check_interface, (InterfaceError,))   # unknown: usage error (exit 2)
_bitrate_type = argparse_type(parse_bitrate, (InterfaceError,))
_option_type = argparse_type(parse_bus_option, (InterfaceError,))


INTERFACE_HELP = ("vehcan's own socketcan, udp_multicast, udp_multicast_lan, virtual, or any "
                  "interface python-can knows (pcan, kvaser, vector, ixxat, slcan, gs_usb, "
                  "socketcand, ...: 'vehcan interfaces' lists them and what each needs)")


def add_bus_arguments(parser) -> None:
    """--bitrate, --fd and --bus-option (repeatable), as `BusSettings` takes them."""
    parser.add_argument("--bitrate", type=_bitrate_type, metavar="BIT/S",
                        help="nominal bitrate, e.g. 500000 (default: the interface's or the "
                        "device's setting; socketcan: set it with 'ip link')")
    parser.add_argument("--fd", action="store_true", default=False, help="open the bus as CAN FD")
    parser.add_argument("--bus-option", type=_option_type, action="append", default=[],
                        metavar="KEY=VALUE", dest="bus_options",
                        help="a further keyword for python-can's interface, e.g. "
                        "data_bitrate=2000000, serial=12345, host=10.0.0.2 (repeatable; numbers "
                        "and true/false are converted)")


def listing() -> str:
    """`vehcan interfaces`: every interface ``--interface`` accepts and what it needs."""
    own = {"socketcan": "Linux SocketCAN (can0, vcan0): the production path, nothing else needed",
           "udp_multicast": "cross-process virtual CAN on this host's loopback (tests, HIL)",
           "udp_multicast_lan": "python-can's udp_multicast onto the LAN (every host on the "
                                "segment sees the frames)",
           "virtual": "python-can's in-process virtual bus"}
    lines = []
    for name in all_interfaces():
        need = own.get(name) or DRIVERS.get(name) or "see python-can's documentation"
        lines.append(f"  {name:18s} {need}")
    return "\n".join(["interfaces (--interface, [service] interface):", *lines])
