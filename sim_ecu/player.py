"""Play a simulated manoeuvre onto a CAN bus in real time at 100 Hz (sensor frames + truth)."""
from __future__ import annotations

import time

from vehcan.can.codec import Codec

from .ecu import sample_frames
from .simulate import SimResult


class Player:
    """Sends sample k at start + k * 10 ms (deadline based; a late sample is sent at once, the
    schedule is not shifted, so the bus keeps the plant's timing on average)."""

    def __init__(self, bus, result: SimResult, *, loop: bool = False, truth: bool = True,
                 clock=time.monotonic, sleep=time.sleep) -> None:
        self.bus, self.result, self.loop, self.truth = bus, result, loop, truth
        self.codec = Codec()
        self.clock, self.sleep = clock, sleep
        self.sent = 0
        self.send_failures = 0
        self._stop = False
        self.started_at: float | None = None
        self.samples_played = 0

    def stop(self) -> None:
        self._stop = True

    def run(self) -> None:
        import can

        start = self.clock()
        self.started_at = start
        k_total = 0
        while not self._stop:
            for k in range(self.result.n):
                if self._stop:
                    return
                due = start + k_total * 0.01
                now = self.clock()
                if due > now:
                    self.sleep(due - now)
                for frame_id, data in sample_frames(self.result, k, self.codec, truth=self.truth):
                    try:
                        self.bus.send(can.Message(arbitration_id=frame_id, data=data,
                                                  is_extended_id=False), timeout=0.0)
                        self.sent += 1
                    except (can.CanError, OSError):
                        self.send_failures += 1
                k_total += 1
                self.samples_played = k_total
            if not self.loop:
                return
