"""A car's own bus replayed as the daemon runs on it (`vehcan.daemon.loop.Service` with a
`MappedIngest`): its 100 Hz ticks on the log's clock, and every sample with the time the
daemon's tick gives it.

The daemon drains, each tick at ``now``, the frames received since the last one and feeds them to
the ingest with ``now`` as their receive time and the frame's bus timestamp as its stamp; then
``due(now)`` makes the tick's sample at ``now`` and, when a message brought two frames since the
last sample (a doubled tick: the car's message phases and jitter put two of a 100 Hz message's
frames between two ticks), first one at the older frame's time, ``now`` less the bus time
between the two. The strategy's dt is the difference of consecutive sample times
(``sample.t - last_t``; 10 ms for the first). Replay does the same: ticks half a period after each
stretch's first frame and every 10 ms from there, on a clock that reads 0 at the stretch's first
tick (sample times count from the stretch, as on vehcan's bus), each frame fed at the tick that
drains it (the first at or after its timestamp), with its timestamp as the stamp. The samples'
times are `MappedIngest`'s, never overwritten: a doubled tick's two samples step with the dts the
daemon's would (tested against the daemon on a fake clock, tests/test_replay_car_bus.py).

After a stretch's last frame (the log's end, or a restart gap) the tick that drains it is run, as
the daemon's next tick would be."""
from __future__ import annotations

from pathlib import Path

from .can.logs import read_log
from .can.mapped_ingest import PERIOD_S, MappedIngest
from .replay_pipeline import _RESTART


class Spans:
    """The log's clock per estimator's stretch: s, first-to-last frame timestamp of each stretch
    (`span_s`: their sum), for the durations of the summary."""

    def __init__(self) -> None:
        self._done = 0.0
        self._first: float | None = None
        self._last: float | None = None

    def frame(self, t: float) -> None:
        """A frame at ``t`` (s, the log's clock) in the current stretch."""
        if self._first is None:
            self._first = t
        self._last = t

    def restart(self) -> None:
        """The current stretch ends (a restart gap): the next frame starts a new one."""
        if self._first is not None:
            self._done += self._last - self._first
        self._first = self._last = None

    @property
    def span_s(self) -> float:
        """s, the summed spans of the stretches so far (the current one to its last frame)."""
        current = 0.0 if self._first is None else self._last - self._first
        return self._done + current


def mapped_stream(log: Path, restart_gap_s: float, signal_map, channel: str | None, reading):
    """The log's samples on a car's own bus as (sample, dt, offset) in order, with `_RESTART`
    where a new estimator starts (a gap in the frames longer than ``restart_gap_s``); ``offset``:
    s, the log time of the current stretch's first frame from the log's first, to 10 ms.
    ``reading`` (`vehcan.replay._Reading`) gets each `MappedIngest`, the restarts and the
    stretches' spans."""
    ingest = MappedIngest(signal_map)
    reading.ingests.append(ingest)
    spans = reading.spans
    last_t = None            # the last sample's time (the daemon's `Service._last_t`)
    first_frame_t = last_frame_t = start = None
    offset = 0.0
    tick = 0                 # the next tick: at log time start + (tick + 0.5) * PERIOD_S
    for t, frame_id, data, is_error in read_log(log, ids=set(ingest.input_ids), channel=channel,
                                                one_channel=True, info=reading.info):
        if first_frame_t is None:
            first_frame_t = start = t
        elif t - last_frame_t > restart_gap_s:
            for item in _tick(ingest, tick * PERIOD_S, last_t, offset):   # drains the last ones
                last_t = item[0].t
                yield item
            spans.restart()
            ingest, last_t, start, tick = MappedIngest(signal_map), None, t, 0
            reading.ingests.append(ingest)
            reading.restarts += 1
            offset = round((t - first_frame_t) / PERIOD_S) * PERIOD_S
            yield _RESTART
        last_frame_t = t
        spans.frame(t)
        while start + (tick + 0.5) * PERIOD_S < t:        # the ticks before this frame came in
            for item in _tick(ingest, tick * PERIOD_S, last_t, offset):
                last_t = item[0].t
                yield item
            tick += 1
        # received by the tick that drains it (at or after its timestamp), stamped by the bus
        ingest.feed(frame_id, data, tick * PERIOD_S, is_error=is_error, stamp_s=t)
    if first_frame_t is not None:
        yield from _tick(ingest, tick * PERIOD_S, last_t, offset)


def _tick(ingest: MappedIngest, now: float, last_t: float | None, offset: float):
    """The tick at ``now`` (s, the stretch's tick clock): its samples as (sample, dt, offset),
    dt as the daemon steps them (`Service._step`: ``sample.t - last_t``, 10 ms for the first)."""
    for sample in ingest.due(now):
        yield sample, PERIOD_S if last_t is None else sample.t - last_t, offset
        last_t = sample.t
