"""``vehcan play``: a recorded bus log (candump -L, .asc, .blf, .trc, .csv: what `vehcan.can.logs`
reads) onto a bus at real time, i.e. with the spacing of the frames' timestamps (``speed``
times faster), once or in a loop: a recorded drive for ``vehcan run`` and ``vehcan monitor``.

The schedule is deadline based: frame i goes out at start + (t_i - t_0) / speed; a frame that is
late (the machine stalled) goes out at once and the schedule is not shifted, so the bus keeps the
log's timing on average. A timestamp that steps back by more than a second (two logs joined)
continues the schedule without a wait (`Timeline`). The bus is any vehcan opens (`vehcan.can.bus.open_bus`); frames go
out through `vehcan.can.bus.send_frame`, 11-bit and 29-bit data frames as the log has them
(more than 8 bytes as CAN FD); error frames of the log are counted and not sent.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

from .can.bus import SendError, read_log, send_frame
from .can.codec import EFF_FLAG
from .can.logs import LogError, LogInfo

#: s: the longest single sleep, so that a stop (Ctrl-C) is seen within it
SLEEP_SLICE_S = 0.05
#: s: from the last frame of a pass to the first of the next (``loop``): one 10 ms cycle
LOOP_GAP_S = 0.01
#: a frame the bus refuses (its queue full) is tried again this often, 1 ms apart
SEND_TRIES = 20


#: s: a timestamp this far before the newest one starts a new stretch of the log (two logs
#: joined); a smaller step back is jitter between a log's senders (the frame is due at once)
STEP_BACK_S = 1.0


class Timeline:
    """A log's timestamps (s) as a time line that never runs backwards: s since the first frame.
    A frame stamped before the newest one is due with it; one more than `STEP_BACK_S` before it
    starts a new stretch, continued from there without a wait. `rebase` continues the time
    line with a new pass of the log."""

    def __init__(self) -> None:
        self._ref: float | None = None
        self._base = 0.0
        self.last = 0.0

    def __call__(self, t_s: float) -> float:
        if self._ref is None:
            self._ref = t_s
        p = self._base + (t_s - self._ref)
        if p < self.last - STEP_BACK_S:
            self._ref, self._base, p = t_s, self.last, self.last
        elif p < self.last:
            return self.last
        self.last = p
        return p

    def rebase(self, gap_s: float) -> None:
        """The next timestamp is ``gap_s`` after the last one, whatever its value."""
        self._ref, self._base = None, self.last + gap_s


def wait_until(due_s: float, clock, sleep, stopped) -> bool:
    """Sleep until ``clock()`` reaches ``due_s``, in slices of at most `SLEEP_SLICE_S`; False if
    ``stopped()`` turned true meanwhile."""
    while True:
        if stopped():
            return False
        left = due_s - clock()
        if left <= 0:
            return True
        sleep(min(left, SLEEP_SLICE_S))


@dataclass
class PlayStats:
    sent: int = 0                 # frames put on the bus
    not_sent: int = 0             # 29-bit and error frames of the log (not sent: see the module)
    send_failures: int = 0        # frames the bus refused `SEND_TRIES` times
    passes: int = 0               # complete passes through the log
    log_s: float = 0.0            # s of log time played


class LogPlayer:
    """Plays ``path`` onto ``bus`` (`run`); ``stop`` ends it within `SLEEP_SLICE_S`. ``speed``:
    > 0, a factor on the log's time; ``channel``: play only that channel's frames of a log of
    several buses (candump's interface column). Time is injected (``clock``, ``sleep``)."""

    def __init__(self, bus, path: Path | str, *, speed: float = 1.0, loop: bool = False,
                 channel: str | None = None, clock=time.monotonic, sleep=time.sleep) -> None:
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed {speed!r} must be a finite number > 0")
        self.bus, self.path, self.speed, self.loop = bus, Path(path), speed, loop
        self.channel = channel
        self.clock, self.sleep = clock, sleep
        self.stats = PlayStats()
        self.info = LogInfo()
        self._stop = False

    def stop(self) -> None:
        self._stop = True

    def _stopped(self) -> bool:
        return self._stop

    def run(self) -> PlayStats:
        """Play until the log ends (or, with ``loop``, until `stop`). `LogError` if the log
        holds no frame to play."""
        timeline = Timeline()
        start = self.clock()
        first = True
        while not self._stop:
            self.info = LogInfo()
            played = 0
            for t, key, data, is_error in read_log(self.path, channel=self.channel,
                                                   info=self.info):
                p = timeline(t)
                if not wait_until(start + p / self.speed, self.clock, self.sleep, self._stopped):
                    return self.stats
                played += 1
                self.stats.log_s = p
                if is_error:
                    self.stats.not_sent += 1
                    continue
                self._send(key & ~EFF_FLAG, data, extended=bool(key & EFF_FLAG))
            if played == 0:
                if first:
                    raise LogError(f"{self.path}: no frame to play ({self.info.describe()})")
                break
            first = False
            self.stats.passes += 1
            if not self.loop:
                break
            timeline.rebase(LOOP_GAP_S)
        return self.stats

    def _send(self, frame_id: int, data: bytes, *, extended: bool = False) -> None:
        for attempt in range(SEND_TRIES):
            try:
                send_frame(self.bus, frame_id, data, extended=extended)
                self.stats.sent += 1
                return
            except SendError:
                if attempt + 1 < SEND_TRIES:
                    self.sleep(0.001)
        self.stats.send_failures += 1
