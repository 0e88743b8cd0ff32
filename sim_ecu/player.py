"""Play a simulated manoeuvre onto a CAN bus in real time at 100 Hz (sensor frames + truth),
optionally through a fault schedule (``sim_ecu.faults``)."""
from __future__ import annotations

import time

from vehcan.can.codec import Codec

from .ecu import sample_frames, truth_frames
from .faults import Fault, FaultInjector
from .simulate import SimResult


class Player:
    """Sends sample k at start + k * 10 ms (deadline based; a late sample is sent at once, the
    schedule is not shifted, so the bus keeps the plant's timing on average). With ``faults``
    each sample's frames go through a ``FaultInjector`` first (truth frames are never faulted);
    fault times are manoeuvre time, so with ``loop`` the schedule repeats every pass."""

    def __init__(self, bus, result: SimResult, *, loop: bool = False, truth: bool = True,
                 faults: tuple[Fault, ...] = (), seed: int = 0, car_bus=None,
                 clock=time.monotonic, sleep=time.sleep) -> None:
        """``car_bus`` (`sim_ecu.car_bus.CarBus`, with its own fault schedule): play the car's
        own messages instead of vehcan's sensor frames; the truth frames go out as ever."""
        self.bus, self.result, self.loop, self.truth = bus, result, loop, truth
        self.codec = Codec()
        self.car_bus = car_bus
        if car_bus is not None and faults:
            raise ValueError("a car's faults are its CarBus's schedule")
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
        if self.car_bus is not None:
            return self.car_bus.injected
        return 0 if self.injector is None else self.injector.injected

    def bus_frames(self, k: int) -> list[tuple[int, bytes, bool, bool]]:
        """What goes on the bus for sample k: (id, data, is_error_frame, 29-bit id)."""
        if self.car_bus is None:
            return [(fid, data, error, False) for fid, data, error in self.frames(k)]
        out = [(fid, data, error, extended)
               for fid, data, extended, error in self.car_bus.bus_frames(self.result, k)]
        if self.truth:
            out += [(fid, data, False, False) for fid, data in truth_frames(self.result, k, self.codec)]
        return out

    def frames(self, k: int) -> list[tuple[int, bytes, bool]]:
        """What goes on the bus for sample k: (id, data, is_error_frame) in sending order."""
        frames = sample_frames(self.result, k, self.codec, truth=self.truth)
        if self.injector is None:
            return [(fid, data, False) for fid, data in frames]
        return list(self.injector.apply(k, frames))

    def run(self, start_at: float | None = None) -> None:
        """Play (until the end, or forever with ``loop``). ``start_at``: the time (on the
        player's clock) of sample 0, e.g. to put the samples half a period after a listener's
        ticks; default now."""
        import gc

        import can

        # what the simulation (and a first compile) left on the heap out of the collector's
        # reach: a full collection of it would stall the real-time schedule by 0.2-0.5 s
        gc.collect()
        gc.freeze()
        start = self.clock()
        if start_at is not None and start_at > start:
            self.sleep(start_at - start)
            start = start_at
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
                for frame_id, data, is_error, extended in self.bus_frames(k):
                    try:
                        self.bus.send(can.Message(arbitration_id=frame_id, data=data,
                                                  is_extended_id=extended,
                                                  is_error_frame=is_error), timeout=0.0)
                        self.sent += 1
                    except (can.CanError, OSError):
                        self.send_failures += 1
                k_total += 1
                self.samples_played = k_total
            if not self.loop:
                return
