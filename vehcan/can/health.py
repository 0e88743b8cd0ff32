"""Per-message health as data (the opendbc CANParser model): timeout, counter, CRC, DLC, range.

No exceptions: a bad frame is counted and dropped; ``ok`` says whether the message may be used.
A message turns unhealthy at once on any sign of trouble — a rejected frame (CRC, DLC, implausible
value), a repeated or skipped counter, a sample released without it (``missed``) — and after
``TIMEOUT_PERIODS`` without a frame; it is healthy again after ``GOOD_FRAMES_TO_RECOVER`` good
frames in sequence. Time is passed in (seconds, any monotonic clock); nothing here reads a clock.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

TIMEOUT_PERIODS = 9         # a message not seen for 9 periods has timed out (detected by the
                            # next tick: within ~100 ms of its first missing frame)
GOOD_FRAMES_TO_RECOVER = 2  # after a counter error, this many in-sequence frames clear it


@dataclass
class MessageHealth:
    period_s: float
    modulus: int = 16             # the alive counter's range: 16 for a 4-bit counter (vehcan's)
    last_seen_s: float | None = None
    last_counter: int | None = None
    counter_errors: int = 0
    crc_errors: int = 0
    dlc_errors: int = 0
    range_errors: int = 0
    missed: int = 0
    frames: int = 0
    _good_run: int = field(default=GOOD_FRAMES_TO_RECOVER)
    _last_stamp: float = 0.0

    def reject(self, reason: str) -> None:
        """A frame dropped for ``reason`` ('crc', 'dlc' or 'range'): unhealthy until it recovers."""
        if reason == "crc":
            self.crc_errors += 1
        elif reason == "dlc":
            self.dlc_errors += 1
        elif reason == "range":
            self.range_errors += 1
        self._good_run = 0

    def miss(self) -> None:
        """A sample was released without this message (its frame never came in time)."""
        self.missed += 1
        self._good_run = 0

    def accept(self, counter: int, t_s: float, stamp_s: float | None = None, *,
               on_time: bool = False) -> bool:
        """A frame that passed DLC and CRC. Returns False for a repeated frame (not to be used).
        ``stamp_s``, the frame's bus timestamp, tells a counter that wrapped over a long gap (16
        frames lost: a skip) from a repeat (the same value again one period later). ``on_time``:
        the caller knows the frame is the counter's step on, whatever the time since the last
        frame says (a sender's late burst, `vehcan.can.ingest`)."""
        self.frames += 1
        stamp = t_s if stamp_s is None else stamp_s
        last_stamp, self._last_stamp = self._last_stamp, stamp
        if self.last_counter is not None:
            wrap = self.modulus
            step = (counter - self.last_counter) % wrap
            # the step the timestamps say it is, among step, step + wrap, ... (whole wraps lost);
            # time since the last frame received at all, so that a stuck counter stays a repeat
            elapsed = (stamp - last_stamp) / self.period_s
            if not on_time and math.isfinite(elapsed) and elapsed > step + wrap // 2:
                step += wrap * round((elapsed - step) / wrap)
            if step == 0:                       # repeated: stale data, do not use, no timeout reset
                self.counter_errors += 1
                self._good_run = 0
                return False
            if step != 1:                       # skipped frames
                self.counter_errors += 1
                self._good_run = 0
            else:
                self._good_run += 1
        self.last_counter = counter
        self.last_seen_s = t_s
        return True

    @property
    def usable(self) -> bool:
        """Its latest data may be used: enough good frames in sequence since the last trouble
        (the timeout is the caller's business: a frame in hand is not late)."""
        return self.last_seen_s is not None and self._good_run >= GOOD_FRAMES_TO_RECOVER

    def ok(self, now_s: float) -> bool:
        if self.last_seen_s is None:
            return False
        if now_s - self.last_seen_s > TIMEOUT_PERIODS * self.period_s:
            return False
        return self._good_run >= GOOD_FRAMES_TO_RECOVER
