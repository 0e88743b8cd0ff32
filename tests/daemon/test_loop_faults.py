"""The loop under bus trouble: send failures back off and retry, a junk flood is bounded per
tick, bus silence invalidates everything, internal errors are contained."""
from __future__ import annotations

import itertools

import can
import pytest

from sim_ecu.ecu import sample_frames
from vehcan.can.publish import OUTPUTS
from vehcan.can.codec import Codec
from vehcan.daemon import loop
from vehcan.daemon.loop import Service

CODEC = Codec()


@pytest.fixture
def refusing():
    bus = RefusingBus()
    yield bus
    bus.shutdown()


class RefusingBus(can.BusABC):
    """A bus whose sends fail while ``refuse`` is set (ENOBUFS / bus-off)."""

    def __init__(self):
        super().__init__(channel="refusing")
        self.refuse = True
        self.sent: list[int] = []
        self.attempts = 0
        self.inbox: list[can.Message] = []

    def send(self, msg, timeout=None):
        self.attempts += 1
        if self.refuse:
            raise can.CanOperationError("No buffer space available [Error Code 105]")
        self.sent.append(msg.arbitration_id)

    def _recv_internal(self, timeout):
        return (self.inbox.pop(0) if self.inbox else None), False


def test_send_failures_back_off_exponentially_and_recover(refusing):
    bus = refusing
    clock = [0.0]
    service = Service(bus, clock=lambda: clock[0])
    attempts_at = []
    for _ in range(200):
        clock[0] += 0.01
        before = bus.attempts
        service.tick()
        attempts_at.append(bus.attempts - before)
    tried = [k for k, a in enumerate(attempts_at) if a]
    assert all(attempts_at[k] == 1 for k in tried), "one refused frame ends the tick's sending"
    gaps = [b - a for a, b in itertools.pairwise(tried)]
    assert gaps[:6] == [2, 3, 5, 9, 17, 33] and max(gaps) == loop.MAX_BACKOFF_TICKS + 1
    assert service.send_failures == len(tried)
    bus.refuse = False
    for _ in range(loop.MAX_BACKOFF_TICKS + 2):
        clock[0] += 0.01
        service.tick()
    assert bus.sent, "sending resumes once the bus takes frames again"
    n = len(bus.sent)
    clock[0] += 0.01
    service.tick()
    assert len(bus.sent) == n + len(OUTPUTS), "and every frame of a tick goes out again"


def test_a_flood_is_drained_in_bounded_chunks(refusing):
    bus = refusing
    bus.refuse = False
    bus.inbox = [can.Message(arbitration_id=0x5A5, data=bytes(8), is_extended_id=False)
                 for _ in range(loop.MAX_FRAMES_PER_TICK + 500)]
    clock = [0.0]
    service = Service(bus, clock=lambda: clock[0], budget_clock=lambda: 0.0)   # frame cap only
    first = service.tick()
    assert first.frames_in == loop.MAX_FRAMES_PER_TICK
    second = service.tick()
    assert second.frames_in == 500
    status = CODEC.decode(CODEC.by_name["VehcanStatus"],
                          _last_frame(service, "VehcanStatus"))
    assert status["RxJunk"] == 1.0


def _last_frame(service, name):
    frames = service.publisher.frames(service.latest, service._status(service.clock(), service.latest))
    return dict(frames)[CODEC.by_name[name].frame_id]


def test_internal_errors_are_contained_and_counted(refusing, run_manoeuvre):
    result = run_manoeuvre("dlc-dry", 0)
    bus = refusing
    bus.refuse = False
    clock = [0.0]
    service = Service(bus, clock=lambda: clock[0])

    def broken(sample, dt):
        raise ZeroDivisionError("a bug")

    service.strategy.step = broken
    for k in range(30):
        bus.inbox = [can.Message(arbitration_id=i, data=d, is_extended_id=False)
                     for i, d in sample_frames(result, k, CODEC, truth=False)]
        clock[0] += 0.01
        service.tick()
    assert service.internal_errors >= 25
    assert not service.latest.fx_valid.any(), "nothing is published as valid"


@pytest.mark.parametrize("silent_ticks, valid", [(5, True), (12, False)])
def test_bus_silence_invalidates_every_output(refusing, run_manoeuvre, silent_ticks, valid):
    result = run_manoeuvre("dlc-dry", 0)
    bus = refusing
    bus.refuse = False
    clock = [0.0]
    service = Service(bus, clock=lambda: clock[0])
    for k in range(60):
        bus.inbox = [can.Message(arbitration_id=i, data=d, is_extended_id=False)
                     for i, d in sample_frames(result, k, CODEC, truth=False)]
        clock[0] += 0.01
        service.tick()
    for _ in range(silent_ticks):
        clock[0] += 0.01
        service.tick()
    fx = CODEC.decode(CODEC.by_name["EstFx"], _sent_now(service, "EstFx"))
    assert (fx["Fx_FL_Valid"] == 1.0) is valid


def _sent_now(service, name):
    bus = service.bus
    captured = {}
    orig = bus.send

    def grab(msg, timeout=None):
        captured[msg.arbitration_id] = bytes(msg.data)
        return orig(msg, timeout)

    bus.send = grab
    later = service.clock() + 0.01
    service.clock = lambda: later
    service.tick()
    bus.send = orig
    return captured[CODEC.by_name[name].frame_id]


def test_no_silence_is_reported_before_the_bus_could_have_spoken(refusing, caplog):
    """A service starts before its plant or car: its first ticks used to warn "no complete
    sensor sample for 9 periods" at every start; a silence now counts from the start."""
    import logging

    bus = refusing
    bus.refuse = False
    clock = [0.0]
    service = Service(bus, clock=lambda: clock[0])
    with caplog.at_level(logging.WARNING, logger="vehcan"):
        for _ in range(9):
            clock[0] += 0.01
            service.tick()
        assert "no complete sensor sample" not in caplog.text
        assert not service.latest.fx_valid.any()
        for _ in range(3):
            clock[0] += 0.01
            service.tick()
        assert "no complete sensor sample" in caplog.text, "a real silence still warns"
