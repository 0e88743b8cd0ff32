"""The watchdog pings on time during any backlog: a tick's work is bounded in time (receiving and
stepping together), WATCHDOG=1 means "the loop is alive and its ticks are bounded" (not "it keeps
its rate"), and it is checked inside a long tick too. Everything runs on a fake machine: its wall
clock (the loop's clock) runs on while other processes have the CPU, its work clock (the budget
clock: the loop thread's CPU time) only while the loop works; no test depends on real speed."""
from __future__ import annotations

import itertools
import logging
from collections import deque

import can
import pytest

from sim_ecu.ecu import sample_frames
from vehcan.can.codec import Codec
from vehcan.daemon import timing
from vehcan.daemon.loop import Service
from vehcan.daemon.notify import Notifier
from vehcan.daemon.watchdog import TICK_WORK_BOUND_S

CODEC = Codec()
WATCHDOG_S = 1.0            # WatchdogSec=2s: a ping every second
FRAME_S = 8e-6              # s of work to receive (or send) one frame
STEP_S = 0.25e-3            # s of work to step one sample


class Machine:
    """Fake clocks. ``spend(work_s)`` advances the work clock by ``work_s`` and the wall clock by
    ``starved`` times that (the loop gets 1/starved of a CPU, in small pieces); after each
    ``slice_s`` of work the other processes have the CPU for ``preempted_s`` (a scheduler's time
    slices); ``sleep`` wakes ``wakes_late_s`` late. ``frame_s`` / ``step_s``: what a frame and a
    sample cost now (callables, so a test can change them at a given time)."""

    def __init__(self, *, starved: float = 1.0, slice_s: float = 0.0, preempted_s: float = 0.0,
                 wakes_late_s: float = 0.0) -> None:
        self.wall = 100.0
        self.work = 0.0
        self.starved = starved
        self.slice_s, self.preempted_s, self._slice_left = slice_s, preempted_s, slice_s
        self.wakes_late_s = wakes_late_s
        self.frame_s = lambda: FRAME_S
        self.step_s = lambda: STEP_S
        self.steps = 0                      # samples stepped

    def clock(self) -> float:
        return self.wall

    def work_clock(self) -> float:
        return self.work

    def spend(self, work_s: float) -> None:
        self.work += work_s
        self.wall += work_s * self.starved
        if self.slice_s > 0.0:
            self._slice_left -= work_s
            while self._slice_left <= 0.0:
                self.wall += self.preempted_s
                self._slice_left += self.slice_s

    def sleep(self, seconds: float) -> None:
        self.wall += seconds + self.wakes_late_s


class Bus(can.BusABC):
    """recv() gives the next frame once the wall clock has reached its due time (all at once: a
    backlog; one sample's frames every 10 ms: a live bus), each at ``machine.frame_s()`` of work;
    ``on_dry`` is called when no frame is left at all."""

    def __init__(self, machine: Machine, frames, on_dry=None) -> None:
        super().__init__(channel="fake")
        self.machine = machine
        self.frames = deque(frames)          # (due wall time, can.Message)
        self.on_dry = on_dry
        self.sent = 0

    def recv(self, timeout=None):
        self.machine.spend(self.machine.frame_s())
        if not self.frames:
            if self.on_dry is not None:
                self.on_dry()
            return None
        if self.frames[0][0] > self.machine.wall:
            return None
        return self.frames.popleft()[1]

    def _recv_internal(self, timeout):       # pragma: no cover - recv is overridden
        return None, False

    def send(self, msg, timeout=None):
        self.machine.spend(FRAME_S)
        self.sent += 1


class RecordingNotifier(Notifier):
    """systemd's side: what was notified, at what wall time."""

    def __init__(self, machine: Machine) -> None:
        super().__init__({"WATCHDOG_USEC": str(round(2e6 * WATCHDOG_S))})
        self.machine = machine
        self.log: list[tuple[float, str]] = []

    def notify(self, message: str) -> bool:
        self.log.append((self.machine.wall, message))
        return True

    def pings(self) -> list[float]:
        return [t for t, m in self.log if m == "WATCHDOG=1"]


@pytest.fixture(scope="module")
def messages(run_manoeuvre):
    """Each sample's frames of the double lane change: sensors and truth (the bus's other
    traffic), 10 frames a sample."""
    result = run_manoeuvre("dlc-dry", 0)
    return [[can.Message(arbitration_id=i, data=d, is_extended_id=False)
             for i, d in sample_frames(result, k, CODEC, truth=True)] for k in range(result.n)]


def _backlog(messages, n_frames: int) -> list:
    frames = itertools.chain.from_iterable(itertools.cycle(messages))
    return [(0.0, m) for m in itertools.islice(frames, n_frames)]


def _live(messages, start: float, n_samples: int) -> list:
    return [(start + k * timing.PERIOD_S, m) for k in range(n_samples)
            for m in messages[k % len(messages)]]


def _service(machine: Machine, frames) -> tuple[Service, Bus, RecordingNotifier]:
    """A Service on the machine's clocks, stopping when the bus runs dry; each step costs
    ``machine.step_s()`` of work on top of the real strategy's."""
    notifier = RecordingNotifier(machine)
    bus = Bus(machine, frames)
    service = Service(bus, clock=machine.clock, sleep=machine.sleep, notifier=notifier,
                      budget_clock=machine.work_clock)
    bus.on_dry = service.stop
    step = service.strategy.step

    def costly_step(sample, dt):
        machine.spend(machine.step_s())
        machine.steps += 1
        return step(sample, dt)

    service.strategy.step = costly_step
    return service, bus, notifier


def _count_released(service: Service) -> list[int]:
    """Wrap the service's step stage: per tick, how many samples were released; and check that
    the newest of them was stepped."""
    released_per_tick: list[int] = []
    step = service._step

    def counting(released, now):
        stepped = step(released, now)
        released_per_tick.append(len(released))
        if released:
            assert service._last_t == released[-1].t, "the newest sample is always stepped"
        return stepped

    service._step = counting
    return released_per_tick


def _gaps(start: float, pings: list[float], end: float) -> list[float]:
    return [b - a for a, b in itertools.pairwise([start, *pings, end])]


def test_a_backlog_on_a_starved_machine_gets_a_ping_every_watchdog_interval(messages):
    """A stall's backlog of 50 000 frames (sensors and the bus's other traffic) on a machine whose
    other processes take most of the CPU: after every 4 ms of work the loop waits 15 ms for its
    turn, and wakes 5 ms late, so a tick takes ~4 periods of wall time. The old watchdog ("at
    least half the ticks it should have run since the last ping") went silent until the backlog
    had drained: systemd (WatchdogSec=2 s) would have killed the daemon for being starved."""
    machine = Machine(slice_s=4e-3, preempted_s=0.015, wakes_late_s=0.005)
    service, bus, notifier = _service(machine, _backlog(messages, 50_000))
    released = _count_released(service)
    start = machine.wall
    try:
        service.run()
    finally:
        bus.shutdown()
    end = machine.wall
    assert not bus.frames, "the backlog drained"
    assert end - start > 5 * WATCHDOG_S and (end - start) / service.ticks > 3 * timing.PERIOD_S
    pings = notifier.pings()
    # a ping goes out at the first check once it is due: within a fraction of a tick
    assert max(_gaps(start, pings, end)) <= WATCHDOG_S + 0.05, pings[:5]
    assert service.watchdog.ticks_over_bound == 0
    # and the backlog is stepped in full: its frames wait in the buffer, no sample is skipped
    assert machine.steps == sum(released) == 50_000 // 10 and service.samples_skipped == 0


def test_the_ping_goes_out_inside_a_tick_that_is_long(messages):
    """A tick long in wall time (the loop gets 1/150 of a CPU: a tick's ~10 ms of work take 1.5 s):
    the watchdog is checked
    every 16 frames and every sample, so the ping goes out within ~50 ms of being due, not at the
    end of the tick (the old loop checked once a tick: a gap of up to 2.5 s)."""
    machine = Machine(starved=150.0)
    service, bus, notifier = _service(machine, _backlog(messages, 3000))
    spans = []
    tick = service.tick

    def timed_tick():
        begin = machine.wall
        result = tick()
        spans.append((begin, machine.wall))
        return result

    service.tick = timed_tick
    start = machine.wall
    try:
        service.run(max_ticks=6)
    finally:
        bus.shutdown()
    pings = notifier.pings()
    assert min(b - a for a, b in spans) > WATCHDOG_S, "every tick is longer than the interval"
    assert max(_gaps(start, pings, machine.wall)) <= WATCHDOG_S + 0.05, pings
    assert any(a < t < b for t in pings for a, b in spans), "pinged from inside a tick"


@pytest.mark.parametrize("where", ["step", "receive"])
def test_a_tick_that_works_far_beyond_its_budget_gets_no_ping(messages, where):
    """Ticks complete, but each works 0.2 s or more (a step stuck in a loop; a receive spinning
    in its driver): no ping while it lasts (the bound is 50 ms of a tick's own work); once the
    ticks are bounded again the pings come back."""
    machine = Machine()
    stuck = (103.0, 106.0)
    stuck_now = lambda: stuck[0] <= machine.wall < stuck[1]            # noqa: E731
    if where == "step":
        machine.step_s = lambda: 0.2 if stuck_now() else STEP_S
    else:
        machine.frame_s = lambda: 0.02 if stuck_now() else FRAME_S
    service, bus, notifier = _service(machine, _live(messages, machine.wall, 1000))
    start = machine.wall
    try:
        service.run()
    finally:
        bus.shutdown()
    pings = notifier.pings()
    assert not [t for t in pings if stuck[0] < t <= stuck[1]], "no ping while the ticks are stuck"
    before = [t for t in pings if t <= stuck[0]]
    after = [t for t in pings if t > stuck[1]]
    assert max(_gaps(start, before, stuck[0])) <= WATCHDOG_S + 0.05
    assert after and after[0] < stuck[1] + 2 * WATCHDOG_S + 0.5, "and come back after"
    assert max(_gaps(after[0], after, machine.wall)) <= WATCHDOG_S + 0.05
    assert service.watchdog.ticks_over_bound >= 10 and 0.2 > TICK_WORK_BOUND_S


def test_samples_beyond_the_tick_budget_are_skipped_and_counted(messages, caplog):
    """A backlog, and after 100 samples stepping turns 8 times slower (0.25 -> 2 ms a sample: a
    slow path in the estimators): the first ticks after it release what the old cost fits;
    stepping stops at the end of the period and goes on to the newest sample, and the older ones
    are counted in samples_skipped and logged, none lost silently. Before, a tick stepped up to
    40 samples (80 ms here) whatever they cost."""
    machine = Machine()
    machine.step_s = lambda: 2e-3 if machine.steps >= 100 else STEP_S
    service, bus, notifier = _service(machine, _backlog(messages, 6000))
    released = _count_released(service)
    work = []
    tick = service.tick

    def timed_tick():
        begin = machine.work
        result = tick()
        work.append(machine.work - begin)
        return result

    service.tick = timed_tick
    try:
        with caplog.at_level(logging.WARNING, logger="vehcan"):
            service.run()
    finally:
        bus.shutdown()
    assert not bus.frames
    assert service.samples_skipped > 0
    assert machine.steps + service.samples_skipped == sum(released)
    assert any("older ones skipped" in r.getMessage() for r in caplog.records)
    # the period, the sample under way at its end and the newest one, the tick's publishing and
    # the 16 frames between budget checks
    assert max(work) <= timing.PERIOD_S + 2 * 2e-3 + 30 * FRAME_S
    assert service.samples_skipped < 0.2 * sum(released), "skipping only while the cost is learnt"
