"""`vehcan play`: a log's frames go out with the spacing of their timestamps (fake clock: exact;
python-can's virtual bus: within the machine's jitter), at --speed, in a --loop, from candump
and .asc logs; what it cannot send is counted, a log without frames is one line."""
from __future__ import annotations

import can
import pytest

from vehcan import cli
from vehcan.can.codec import Codec
from vehcan.play import LOOP_GAP_S, LogPlayer

CODEC = Codec()


class FakeClock:
    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        return self.t

    def sleep(self, dt):
        assert dt >= 0
        self.t += dt


class FakeBus:
    """Records (clock time, id, data) of each frame sent; ``stop_after`` frames stop ``player``."""

    def __init__(self, clock, stop_after=None):
        self.clock, self.sent, self.stop_after, self.player = clock, [], stop_after, None

    def send(self, msg, timeout=None):
        self.sent.append((self.clock(), msg.arbitration_id, bytes(msg.data)))
        self.extended = getattr(self, "extended", []) + [msg.is_extended_id]
        if self.stop_after is not None and len(self.sent) >= self.stop_after:
            self.player.stop()


def _candump(path, rows):
    """rows: (t s, id text, data hex); a candump -L log."""
    path.write_text("".join(f"({t:.6f}) vcan0 {ident}#{data}\n" for t, ident, data in rows))
    return path


ROWS = [(100.000, "100", "0102"), (100.010, "101", "03"), (100.250, "102", ""),
        (100.300, "18DAF110", "AA"),           # a 29-bit frame: sent as one
        (100.400, "20000004", "0000000000000000"),    # an error frame: counted, not sent
        (101.000, "103", "0405060708090A0B")]


@pytest.mark.parametrize("speed", [1.0, 2.0, 0.5])
def test_frames_go_out_with_the_logs_spacing(tmp_path, speed):
    log = _candump(tmp_path / "a.log", ROWS)
    clock = FakeClock()
    bus = FakeBus(clock)
    stats = LogPlayer(bus, log, speed=speed, clock=clock, sleep=clock.sleep).run()
    start = 1000.0
    assert [(round((t - start) * speed, 6), i, d) for t, i, d in bus.sent] == [
        (0.0, 0x100, b"\x01\x02"), (0.01, 0x101, b"\x03"), (0.25, 0x102, b""),
        (0.3, 0x18DAF110, b"\xaa"), (1.0, 0x103, bytes.fromhex("0405060708090A0B"))]
    assert bus.extended == [False, False, False, True, False]
    assert (stats.sent, stats.not_sent, stats.passes) == (5, 1, 1)


def test_a_loop_starts_again_a_cycle_after_the_last_frame(tmp_path):
    log = _candump(tmp_path / "a.log", [(5.0, "100", "01"), (5.5, "101", "02")])
    clock = FakeClock()
    bus = FakeBus(clock, stop_after=5)
    player = LogPlayer(bus, log, loop=True, clock=clock, sleep=clock.sleep)
    bus.player = player
    stats = player.run()
    times = [round(t - 1000.0, 6) for t, _, _ in bus.sent]
    assert times == [0.0, 0.5, 0.5 + LOOP_GAP_S, 1.0 + LOOP_GAP_S, 1.0 + 2 * LOOP_GAP_S]
    assert stats.passes == 2


def test_a_step_back_in_time_goes_on_without_a_wait(tmp_path):
    # two logs joined (an hour back), and a little jitter between senders (5 ms back)
    log = _candump(tmp_path / "a.log", [(3600.0, "100", "01"), (3600.5, "101", "02"),
                                        (10.0, "102", "03"), (10.2, "103", "04"),
                                        (10.195, "104", "05"), (10.3, "105", "06")])
    clock = FakeClock()
    bus = FakeBus(clock)
    LogPlayer(bus, log, clock=clock, sleep=clock.sleep).run()
    assert [round(t - 1000.0, 6) for t, _, _ in bus.sent] == [0.0, 0.5, 0.5, 0.7, 0.7, 0.8]


def _received(bus):
    out = []
    while (msg := bus.recv(timeout=0.0)) is not None:
        out.append(msg)
    return out


def test_vehcan_play_onto_a_virtual_bus_keeps_the_timing(tmp_path, capsys):
    # one second of vehcan's status frame at 100 Hz, then a 200 ms gap and one more
    spec = CODEC.by_name["VehcanStatus"]
    rows = [(50.0 + 0.01 * k, f"{spec.frame_id:03X}",
             CODEC.encode("VehcanStatus", {s: 0.0 for s in spec.signals}, k & 15).hex())
            for k in range(100)]
    rows.append((51.19, rows[0][1], rows[-1][2]))
    log = _candump(tmp_path / "status.log", rows)
    channel = f"play-{id(log)}"
    rx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    try:
        assert cli.main(["play", str(log), "--interface", "virtual", "--channel", channel]) == 0
        got = _received(rx)
    finally:
        rx.shutdown()
    assert [bytes(m.data).hex() for m in got] == [r[2] for r in rows]
    # python-can's virtual bus stamps a frame when it is sent: the log's spacing, never early,
    # late by the scheduling jitter of a loaded VM (a stall delays a few frames, not the rest)
    t0 = got[0].timestamp
    late = sorted((msg.timestamp - t0) - (t - 50.0) for msg, (t, _, _) in zip(got, rows))
    assert late[0] >= -0.002
    assert late[len(late) // 2] < 0.005 and late[int(0.9 * len(late))] < 0.02
    assert got[-1].timestamp - got[0].timestamp == pytest.approx(1.19, abs=0.05)
    out = capsys.readouterr()
    assert out.out == (f"played 101 frames onto virtual {channel}, 1.2 s of log time, 1 "
                       "complete pass\n")
    assert out.err == ""


def test_vehcan_play_reads_asc_logs(tmp_path):
    path = tmp_path / "b.asc"
    writer = can.ASCWriter(str(path))
    for k in range(5):
        writer.on_message_received(can.Message(timestamp=20.0 + 0.02 * k, arbitration_id=0x120 + k,
                                               data=bytes([k] * 8), is_extended_id=False,
                                               channel=0))
    writer.stop()
    channel = f"play-asc-{id(path)}"
    tx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    rx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    try:
        stats = LogPlayer(tx, path, speed=4.0).run()
        got = _received(rx)
    finally:
        tx.shutdown()
        rx.shutdown()
    assert stats.sent == 5
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == \
        [(0x120 + k, bytes([k] * 8)) for k in range(5)]
    assert got[-1].timestamp - got[0].timestamp == pytest.approx(0.08 / 4.0, abs=0.03)


def test_a_log_without_frames_is_one_line(tmp_path, capsys):
    log = tmp_path / "empty.log"
    log.write_text("not a frame\n")
    assert cli.main(["play", str(log), "--interface", "virtual", "--channel", "play-empty"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("vehcan: error: ") and err.count("\n") == 1 and "no frame" in err


@pytest.mark.parametrize("speed", ["0", "-1", "nan", "fast"])
def test_a_speed_that_is_no_factor_is_a_usage_error(tmp_path, speed, capsys):
    log = _candump(tmp_path / "a.log", ROWS)
    with pytest.raises(SystemExit) as exc:
        cli.main(["play", str(log), "--speed", speed])
    assert exc.value.code == 2
    assert "speed factor" in capsys.readouterr().err
