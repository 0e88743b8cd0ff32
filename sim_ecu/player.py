"""Play a simulated manoeuvre onto a CAN bus in real time at 100 Hz (sensor frames + truth),
optionally through a fault schedule (``sim_ecu.faults``)."""
from __future__ import annotations

import time

from vehcan.can.codec import Codec

from .ecu import sample_frames
from .faults import Fault, FaultInjector
from .simulate import SimResult


class Player:
    """Sends sample k at start + k * 10 ms (deadline based; a late sample is sent at once, the
    schedule is not shifted, so the bus keeps the plant's timing on average). With ``faults``
    each sample's frames go through a ``FaultInjector`` first (truth frames are never faulted);
    fault times are manoeuvre time, so with ``loop`` the schedule repeats every pass."""

    def __init__(self, bus, result: SimResult, *, loop: bool = False, truth: bool = True,
                 faults: tuple[Fault, ...] = (), seed: int = 0,
                 clock=time.monotonic, sleep=time.sleep) -> None:
        self.bus, self.result, self.loop, self.truth = bus, result, loop, truth
        self.codec = Codec()
        self.injector = FaultInjector.from_codec(faults, self.codec, seed=seed) if faults else None
        self.clock, self.sleep = clock, sleep
        self.sent = 0
        self.send_failures = 0
        self._stop = False
        self.started_at: float | None = None
        self.samples_played = 0

    def stop(self) -> None:
        self._stop = True

    @property
    def faulted(self) -> int:
        """Frames dropped, changed or added by the fault schedule so far."""
        return 0 if self.injector is None else self.injector.injected

    def frames(self, k: int) -> list[tuple[int, bytes, bool]]:
        """What goes on the bus for sample k: (id, data, is_error_frame) in sending order."""
        frames = sample_frames(self.result, k, self.codec, truth=self.truth)
        if self.injector is None:
            return [(fid, data, False) for fid, data in frames]
        return list(self.injector.apply(k, frames))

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
                for frame_id, data, is_error in self.frames(k):
                    try:
                        self.bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False,
                                                  is_error_frame=is_error), timeout=0.0)
                        self.sent += 1
                    except (can.CanError, OSError):
                        self.send_failures += 1
                k_total += 1
                self.samples_played = k_total
            if not self.loop:
                return
