"""The monitor's two loops: a live bus (`watch_bus`) and a log played at real time (`watch_log`),
each feeding a `MonitorState` and telling a view (`PlainView`, or the TUI's) when a second has
passed (``line``) and when it may redraw (``tick``).

Log time drives a log's view: its lines fall on each whole second of the log's time line (the
same lines at any ``speed``), plus one at its end. A live bus's time is the monitor's clock.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from ..can.codec import frame_key
from ..can.logs import LogError, LogInfo, read_log
from ..play import Timeline, wait_until
from .plain import format_line
from .state import MonitorState

#: s: the line interval
LINE_S = 1.0
#: s: the longest a receive waits, so that a stop and the next line are not missed
RECV_TIMEOUT_S = 0.05


class PlainView:
    """One `format_line` a second on ``stream`` (flushed: a pipe reads it at once)."""

    def __init__(self, stream=None) -> None:
        self.stream = sys.stdout if stream is None else stream
        self.lines = 0

    def __enter__(self) -> PlainView:
        return self

    def __exit__(self, *exc) -> None:
        return None

    def line(self, state: MonitorState, t_s: float | None = None) -> None:
        self.stream.write(format_line(state.summary(t_s=t_s)) + "\n")
        self.stream.flush()
        self.lines += 1

    def tick(self, state: MonitorState, wall_s: float) -> None:
        pass


def watch_log(path: Path | str, state: MonitorState, view, *, speed: float = 1.0,
              channel: str | None = None, clock=time.monotonic, sleep=time.sleep,
              stopped=lambda: False) -> bool:
    """Play the log ``path`` through ``state`` at ``speed`` x real time; True when it ended,
    False when stopped. `LogError` if it holds no frame."""
    info = LogInfo()
    timeline = Timeline()
    start = None
    next_line = LINE_S
    for t, key, data, is_error in read_log(path, channel=channel, info=info):
        p = timeline(t)
        if start is None:
            start = clock()
            state.start_s = 0.0
        while p >= next_line:
            if not wait_until(start + next_line / speed, clock, sleep, stopped):
                return False
            state.advance(next_line)
            view.line(state)
            next_line += LINE_S
        if not wait_until(start + p / speed, clock, sleep, stopped):
            return False
        state.feed(p, key, data, is_error)
        view.tick(state, clock())
    if start is None:
        raise LogError(f"{path}: no frame to show ({info.describe()})")
    if timeline.last > next_line - LINE_S:          # frames after the last line: one more
        state.advance(timeline.last)
        view.line(state)
    return True


def watch_bus(bus, state: MonitorState, view, *, clock=time.monotonic, sleep=time.sleep,
              stopped=lambda: False) -> int:
    """Receive from ``bus`` until ``stopped()``; returns the receive calls that raised (each
    one counted and waited out for `RECV_TIMEOUT_S`: an interface that went away)."""
    start = clock()
    state.start_s = start
    state.advance(start)
    next_line = start + LINE_S
    errors = 0
    while not stopped():
        try:
            msg = bus.recv(timeout=max(0.0, min(RECV_TIMEOUT_S, next_line - clock())))
        except Exception:          # noqa: BLE001 - any backend, any error: count, go on
            errors += 1
            msg = None
            sleep(RECV_TIMEOUT_S)
        now = clock()
        if msg is not None and not msg.is_remote_frame:
            state.feed(now, frame_key(msg.arbitration_id, msg.is_extended_id), bytes(msg.data),
                       bool(msg.is_error_frame))
        else:
            state.advance(now)
        if now >= next_line:
            view.line(state, next_line - start)          # the second it is for
            next_line += LINE_S
            if next_line <= now:                   # a stall: the next line a second from now
                next_line = now + LINE_S
        view.tick(state, now)
    return errors


def speed_factor(text: str) -> float:
    """``--speed``: a finite factor > 0 on the log's time."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{text!r} is not a speed factor > 0 (1 = real time)")
    return value
