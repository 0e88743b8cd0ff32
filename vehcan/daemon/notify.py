"""systemd's notify protocol (sd_notify), without libsystemd: datagrams to $NOTIFY_SOCKET.

READY=1 once the bus is up; WATCHDOG=1 at half the WatchdogSec interval while the loop is alive
and its ticks are bounded, so that systemd restarts a daemon that hangs; STATUS= lines with input
health (`vehcan.daemon.watchdog` decides when). The socket never blocks: a notification systemd
has no room for is dropped. Outside systemd (no NOTIFY_SOCKET) every call is a no-op.
"""
from __future__ import annotations

import os
import socket


class Notifier:
    def __init__(self, environ=os.environ) -> None:
        address = environ.get("NOTIFY_SOCKET", "")
        if address.startswith("@"):
            address = "\0" + address[1:]          # abstract namespace
        self._address = address or None
        self._sock = None
        usec = environ.get("WATCHDOG_USEC")
        try:
            self.watchdog_s = int(usec) / 2e6 if usec else None   # ping at half the timeout
        except ValueError:
            self.watchdog_s = None
        self.sent: list[str] = []

    @property
    def enabled(self) -> bool:
        return self._address is not None

    def notify(self, message: str) -> bool:
        """Send one state line (e.g. 'READY=1'); False if there is no socket or it failed."""
        if self._address is None:
            return False
        try:
            if self._sock is None:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
                # never block the 100 Hz loop: a notification systemd has no room for is dropped
                self._sock.setblocking(False)
            self._sock.sendto(message.encode(), self._address)
        except OSError:
            return False
        self.sent.append(message)
        return True

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
