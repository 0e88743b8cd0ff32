"""Issue 11 items 1, 2 and 7: the loop never dies on a receive error (and reopens a bus that keeps
failing), the watchdog pings while the loop runs whatever the inputs do, and a burst cannot
starve the outputs."""
from __future__ import annotations

import itertools

import can
import pytest

from sim_ecu.ecu import sample_frames
from vehcan.can.publish import OUTPUTS
from vehcan.can.codec import Codec
from vehcan.daemon import loop, timing
from vehcan.daemon.loop import Service
from vehcan.daemon.notify import Notifier

CODEC = Codec()
STATUS_ID = CODEC.by_name["VehcanStatus"].frame_id


class ScriptedBus(can.BusABC):
    """recv() plays ``script``: a can.Message, None (nothing more this tick) or an exception to
    raise; sends are kept."""

    def __init__(self, channel="scripted"):
        super().__init__(channel=channel)
        self.script: list = []
        self.sent: list[can.Message] = []
        self.closed = False

    def recv(self, timeout=None):            # the public method, as python-can's backends raise there
        if not self.script:
            return None
        item = self.script.pop(0)
        if isinstance(item, BaseException):
            raise item
        return item

    def _recv_internal(self, timeout):       # pragma: no cover - recv is overridden
        return None, False

    def send(self, msg, timeout=None):
        self.sent.append(msg)

    def shutdown(self):
        self.closed = True
        super().shutdown()


def _frames(result, k):
    return [can.Message(arbitration_id=i, data=d, is_extended_id=False)
            for i, d in sample_frames(result, k, CODEC, truth=False)]


@pytest.fixture
def dlc(run_manoeuvre):
    return run_manoeuvre("dlc-dry", 0)


def test_a_receive_error_is_counted_and_the_loop_goes_on(dlc):
    """Item 1: python-can's udp_multicast raises CanOperationError on a datagram it cannot unpack
    (a 0x800 frame sent with check=False, or any non-msgpack datagram); the tick used to let it
    out and the daemon exited."""
    bus = ScriptedBus()
    clock = [0.0]
    service = Service(bus, clock=lambda: clock[0], budget_clock=lambda: 0.0)
    for k in range(40):
        frames = _frames(dlc, k)
        if k == 20:
            frames.insert(3, can.CanOperationError("could not unpack received message"))
        if k == 21:
            frames.insert(0, ValueError("Arbitration ID 0x800 too large"))
        bus.script = frames
        clock[0] += 0.01
        service.tick()
    assert service.rx_errors == 2
    assert service.strategy.steps == 40, "no sample lost: the frames after the error were read"
    assert sum(m.arbitration_id == STATUS_ID for m in bus.sent) == 40
    bus.shutdown()


def test_a_bus_that_keeps_failing_is_reopened_with_backoff(dlc):
    broken = ScriptedBus("broken")
    fresh = ScriptedBus("fresh")
    attempts = []

    def reopen():
        attempts.append(clock[0])
        if len(attempts) < 3:
            raise can.CanInitializationError("No such device")
        return fresh

    clock = [0.0]
    service = Service(broken, clock=lambda: clock[0], budget_clock=lambda: 0.0, reopen=reopen)
    for _ in range(800):                        # 8 s of an interface that is down
        broken.script = [can.CanOperationError("Network is down")] * 3
        clock[0] += 0.01
        service.tick()
        if service.bus is fresh:
            break
    assert service.bus is fresh and broken.closed and service.reopens == 1
    gaps = [round(b - a, 2) for a, b in itertools.pairwise(attempts)]
    assert attempts[0] == pytest.approx(loop.REOPEN_AFTER_S, abs=0.02)
    assert gaps == pytest.approx([1.0, 2.0], abs=0.02), "retried after 1 s, then 2 s"
    for k in range(20):                          # and the service works on the new bus
        fresh.script = _frames(dlc, k)
        clock[0] += 0.01
        service.tick()
    assert service.strategy.steps == 20


def test_a_burst_is_bounded_per_tick_and_the_status_frame_keeps_going(dlc):
    """Item 7: a 50 000-frame burst of sensor frames (a replayed log dumped at once) released up
    to 1162 samples in one tick (135-190 ms ticks): now each tick takes at most its frame budget
    and steps at most MAX_SAMPLES_PER_TICK samples, the newest, and counts the rest."""
    bus = ScriptedBus()
    clock = [0.0]
    service = Service(bus, clock=lambda: clock[0], budget_clock=lambda: 0.0)
    burst = [m for k in range(50_000 // 6) for m in _frames(dlc, k % dlc.n)]
    bus.script = list(burst)
    ticks = []
    while bus.script:
        clock[0] += 0.01
        result = service.tick()
        ticks.append(result)
        assert result.frames_in <= loop.MAX_FRAMES_PER_TICK
        assert result.samples <= loop.MAX_SAMPLES_PER_TICK
    assert all(r.frames_out == len(OUTPUTS) for r in ticks), "every tick published all its frames"
    assert service.samples_skipped > 0
    assert service.samples_skipped + sum(r.samples for r in ticks) <= len(burst) // 6 + 1
    assert sum(m.arbitration_id == STATUS_ID for m in bus.sent) == len(ticks)


def test_the_receive_budget_stops_a_tick_in_time(dlc):
    """With a slow receive path (each frame costs 0.1 ms on the fake budget clock) the tick stops
    at RX_BUDGET_S (checked every 16 frames) and leaves the rest in the buffer."""
    bus = ScriptedBus()
    total = 600
    bus.script = [m for k in range(total // 6) for m in _frames(dlc, k)]
    service = Service(bus, clock=lambda: 0.0,
                      budget_clock=lambda: (total - len(bus.script)) * 1e-4)
    result = service.tick()
    budget_frames = round(timing.RX_BUDGET_S / 1e-4)
    assert budget_frames <= result.frames_in < budget_frames + 16
    assert service.rx_budget_hits == 1 and len(bus.script) == total - result.frames_in


class _Clock:
    def __init__(self):
        self.t = 50.0

    def __call__(self):
        return self.t


def _pings(sock) -> list[str]:
    out = []
    while True:
        try:
            out.append(sock.recv(512).decode())
        except BlockingIOError:
            return out


@pytest.mark.parametrize("lost", [None, "Steering", "all"])
def test_the_watchdog_pings_while_the_loop_runs_whatever_the_inputs(dlc, lost, tmp_path):
    """Item 2: with one sensor lost (or all: ignition off, sensors starting late) the daemon used
    to stop pinging and systemd restarted it again and again; input health is the status frame's
    business and the STATUS= text's."""
    import socket

    path = tmp_path / "notify.sock"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(path))
    sock.setblocking(False)
    sent = []
    try:
        clock = _Clock()
        bus = ScriptedBus()
        notifier = Notifier({"NOTIFY_SOCKET": str(path), "WATCHDOG_USEC": "200000"})  # ping every 0.1 s
        service = Service(bus, clock=clock, notifier=notifier, budget_clock=lambda: 0.0)
        steer_id = CODEC.by_name["Steering"].frame_id
        for k in range(200):
            frames = _frames(dlc, k)
            if lost == "Steering":
                frames = [m for m in frames if m.arbitration_id != steer_id]
            elif lost == "all":
                frames = []
            bus.script = frames
            clock.t += 0.01
            service.tick()
            service.watchdog.poll(clock())
            sent += _pings(sock)
        assert sent.count("WATCHDOG=1") >= 18, sent[:5]
        status = [m for m in sent if m.startswith("STATUS=")]
        assert status
        if lost == "Steering":
            assert "lost: Steering" in status[-1]
        elif lost == "all":
            assert "0/6 ok" in status[-1]
        else:
            assert status[-1].startswith("STATUS=inputs ok")
        # a loop that stops ticking (hung) gets no ping once the interval of its last ticks is over
        clock.t += 0.1
        service.watchdog.poll(clock())
        _pings(sock)
        for _ in range(20):
            clock.t += 0.05
            service.watchdog.poll(clock())
        assert "WATCHDOG=1" not in _pings(sock)
    finally:
        sock.close()


def test_implausible_readings_show_in_the_status_frame(dlc):
    """Item 6 on the bus: an accelerometer upside down (a_z = -9.81, every frame fine) clears
    In_ImuAccel_Ok and the loads' validity, then both come back with clean data."""
    bus = ScriptedBus()
    clock = [0.0]
    service = Service(bus, clock=lambda: clock[0], budget_clock=lambda: 0.0)
    acc = CODEC.by_name["ImuAccel"]
    status_spec, fz_spec = CODEC.by_name["VehcanStatus"], CODEC.by_name["EstFz"]
    seen = []
    for k in range(300):
        frames = _frames(dlc, k)
        if 100 <= k < 150:
            for i, m in enumerate(frames):
                if m.arbitration_id == acc.frame_id:
                    v = CODEC.decode(acc, bytes(m.data))
                    data = CODEC.encode("ImuAccel", dict(v, AccelZ=-9.81), k & 0x0F)
                    frames[i] = can.Message(arbitration_id=acc.frame_id, data=data,
                                            is_extended_id=False)
        bus.script = frames
        bus.sent.clear()
        clock[0] += 0.01
        service.tick()
        out = {m.arbitration_id: bytes(m.data) for m in bus.sent}
        status = CODEC.decode(status_spec, out[status_spec.frame_id])
        fz = CODEC.decode(fz_spec, out[fz_spec.frame_id])
        seen.append((status["In_ImuAccel_Ok"], fz["Fz_FL_Valid"]))
    assert seen[99] == (1.0, 1.0)
    assert all(s == (0.0, 0.0) for s in seen[101:150])
    assert seen[-1] == (1.0, 1.0)


def test_any_send_error_backs_off_and_never_ends_the_loop(dlc):
    """A backend raising something other than CanError on send (here a TypeError from a broken
    driver) is a send failure like any other: counted, backed off, the loop goes on."""
    class Broken(ScriptedBus):
        def send(self, msg, timeout=None):
            raise TypeError("driver bug")

    bus = Broken()
    clock = [0.0]
    service = Service(bus, clock=lambda: clock[0], budget_clock=lambda: 0.0)
    for k in range(50):
        bus.script = _frames(dlc, k)
        clock[0] += 0.01
        service.tick()
    assert service.strategy.steps == 50 and 0 < service.send_failures < 50
    bus.shutdown()
