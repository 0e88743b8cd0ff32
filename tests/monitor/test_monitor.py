"""`vehcan monitor`: the plain line (its formatter, and from a log of a real run: at most 80
printable columns, the values of the frames), the terminal view in 80x24, the live bus, and
`vehcan run`'s status line (on or off with --quiet)."""
from __future__ import annotations

import io
import logging
import math
import re
import signal
import subprocess
import sys
import threading
import time

import can
import cantools
import numpy as np
import pytest
from rich.console import Console

from vehcan import cli
from vehcan.can.codec import DEFAULT_DBC
from vehcan.can.publish import Publisher
from vehcan.daemon import status_line
from vehcan.daemon.loop import Service
from vehcan.daemon.status_line import StatusLine
from vehcan.estimators.types import Estimates
from vehcan.monitor.plain import INPUTS, MODULES, WIDTH, Summary, format_line
from vehcan.monitor.session import PlainView, watch_bus, watch_log
from vehcan.monitor.state import MonitorState
from vehcan.monitor.tui import LiveView, render

PRINTABLE = re.compile(r"^[ -~]*$")          # printable ASCII: no \r, no escape codes
DB = cantools.database.load_file(str(DEFAULT_DBC))


def _frames(path):
    """(timestamp s, message name or None, decoded values) of each frame of a candump -L log
    in its order, vehcan's outputs decoded by cantools (not by the code under test)."""
    out = []
    for line in path.read_text().splitlines():
        stamp, _, frame = line.split()[:3]
        ident, data = frame.split("#")
        try:
            msg = DB.get_message_by_frame_id(int(ident, 16))
        except KeyError:
            msg = None
        if msg is not None and (msg.name.startswith("Est") or msg.name == "VehcanStatus"):
            out.append((float(stamp[1:-1]), msg.name, msg.decode(bytes.fromhex(data))))
        else:
            out.append((float(stamp[1:-1]), None, {}))
    return out


def _expected(frames, t_line: float) -> tuple[str, str]:
    """The Vx and mass fields of the line at ``t_line`` s of the log (inf: its last line): the
    line comes before the first frame stamped at or after it (in the log's order), and shows the
    last EstMassVelocity frame before that one."""
    t0 = frames[0][0]
    end = next((i for i, (t, _, _) in enumerate(frames) if t - t0 >= t_line), len(frames))
    last = [v for _, name, v in frames[:end] if name == "EstMassVelocity"][-1]
    vx = f"Vx {last['Vx']:.2f}" if last["Vx_Valid"] else "Vx --"
    mass = f"m {last['Mass']:.0f}" if last["Mass_Valid"] else "m --"
    return vx, mass


# -- the plain formatter ----------------------------------------------------------------------

def test_a_healthy_line_says_each_field():
    line = format_line(Summary(t_s=12.0, vx=16.423, mass=1612.4, mass_std=12.2,
                               mass_converged=True, mu=math.nan, late_ticks=3, rx_per_s=1000.4,
                               pub_hz=99.6))
    assert line == "t 12s est 7/7 Vx 16.42 m 1612+-12 conv mu ? in 6/6 late 3 rx 1000/s pub 100Hz"


def test_invalid_values_are_dashes_and_an_unknown_mu_a_question_mark():
    line = format_line(Summary(modules_bad=("Velocity", "Mass"), inputs_lost=("ImuAccel",)))
    assert line == "est 5/7 -Vx-m Vx -- m -- mu ? in 5/6 -acc late 0"


def test_the_worst_line_fits_80_columns_and_keeps_what_is_wrong():
    s = Summary(t_s=123456.7, vx=-79.99, mass=3999, mass_std=1000, mass_converged=False,
                mu=2.5, modules_bad=tuple(MODULES), inputs_lost=tuple(INPUTS),
                late_ticks=10**8, max_lag_ms=255, dropped=10**6, e2e_errors=10**6,
                rx_per_s=123456, pub_hz=1000)
    line = format_line(s)
    assert len(line) <= WIDTH and PRINTABLE.match(line)
    assert "in 0/6" in line
    assert "est 0/7" in line and "Vx -79.99" in line


def test_a_silent_vehcan_is_said_so():
    assert format_line(Summary(t_s=3.0, silent_s=math.inf, rx_per_s=0.0, pub_hz=0.0)) == \
        "t 3s vehcan silent rx 0/s pub 0Hz"
    assert format_line(Summary(silent_s=2.46)) == "vehcan silent 2.5s"


def test_the_formatter_never_imports_rich():
    code = ("import sys, vehcan.monitor.plain, vehcan.daemon.status_line; "
            "print('rich' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# -- the monitor on a log of a real run -------------------------------------------------------

def test_monitor_plain_from_a_log_prints_the_frames_values(outputs_log, capsys):
    assert cli.main(["monitor", "--log", str(outputs_log), "--plain", "--speed", "10"]) == 0
    lines = capsys.readouterr().out.splitlines()
    frames = _frames(outputs_log)
    duration = max(t for t, _, _ in frames) - frames[0][0]
    assert len(lines) == math.floor(duration) + 1          # one a second, one at the end
    for k, line in enumerate(lines, start=1):
        assert len(line) <= 80 and PRINTABLE.match(line), line
        vx, mass = _expected(frames, k if k < len(lines) else math.inf)
        assert f" {vx} " in line and f" {mass}" in line, (line, vx, mass)
        assert line.startswith(f"t {k}s " if k < len(lines) else "t ")
        assert " in 6/6 " in line and " late " in line
        if k < len(lines):          # the status frames of the second before it, per second
            t0 = frames[0][0]
            n = sum(1 for t, name, _ in frames if name == "VehcanStatus" and k - 1 < t - t0 < k)
            assert abs(int(re.search(r"pub (\d+)Hz", line).group(1)) - n) <= 2, (line, n)
    # the service was driving: V_x grows through the lane change's run-up
    speeds = [float(re.search(r"Vx (\S+)", line).group(1)) for line in lines[1:]]
    assert speeds[-1] > speeds[0] > 0


def test_monitor_is_plain_when_stdout_is_a_pipe(outputs_log):
    out = subprocess.run([sys.executable, "-m", "vehcan", "monitor", "--log", str(outputs_log),
                          "--speed", "20"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("\n") >= 3
    assert all(len(line) <= 80 and PRINTABLE.match(line) for line in out.stdout.splitlines())
    assert "\x1b" not in out.stdout and "\r" not in out.stdout


def test_ctrl_c_stops_the_monitor_with_one_line_and_130(outputs_log):
    proc = subprocess.Popen([sys.executable, "-m", "vehcan", "monitor", "--log", str(outputs_log)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().startswith("t 1s ")      # it is playing
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 130
    assert err == "vehcan: interrupted\n"


def test_a_reader_that_leaves_is_no_error(outputs_log):
    """`vehcan monitor --plain | head -1`: the pipe closes, the monitor ends without a word."""
    proc = subprocess.Popen([sys.executable, "-m", "vehcan", "monitor", "--log", str(outputs_log),
                             "--speed", "20"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert proc.stdout.readline().startswith(b"t ")
        proc.stdout.close()                          # the reader is gone
        err = proc.stderr.read()
        proc.wait(timeout=30)
    finally:
        proc.kill()
        proc.wait()
    assert err == b"", err
    assert proc.returncode == 141


def test_monitor_rejects_log_and_interface_together(outputs_log, capsys):
    assert cli.main(["monitor", "--log", str(outputs_log), "--interface", "virtual"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_the_terminal_view_fits_80x24(outputs_log):
    state = MonitorState()
    watch_log(outputs_log, state, PlainView(io.StringIO()), speed=1000.0)
    console = Console(width=80, height=24, record=True, color_system=None)
    console.print(render(state, outputs_log.name))
    text = console.export_text()
    lines = text.splitlines()
    assert len(lines) <= 24 and max(map(len, lines)) <= 80
    last = [v for _, name, v in _frames(outputs_log) if name == "EstFz"][-1]
    assert f"{last['Fz_FL']:.0f} ±" in text               # the last frame's Fz, with its sigma
    assert "learning" in text or "converged" in text


def test_the_terminal_view_runs_over_a_log(outputs_log):
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=80, height=24)
    with LiveView("test", console=console) as view:
        assert watch_log(outputs_log, MonitorState(), view, speed=1000.0)
    text = out.getvalue()
    assert "\x1b[" in text and "vehcan monitor" in text and "publishing" in text


# -- the state: E2E ---------------------------------------------------------------------------

def test_the_state_counts_bad_crcs_and_counter_jumps_and_keeps_invalid_out():
    state = MonitorState()
    pub = Publisher(state.codec)
    e = Estimates(vx=12.5, vx_valid=True, mass=1500.0, mass_valid=False)
    status = {k: 1.0 for k in state.codec.by_name["VehcanStatus"].signals}
    frames = [pub.frames(e, status) for _ in range(3)]
    for fid, data in frames[0]:
        state.feed(0.0, fid, data)
    fid, data = frames[1][0]
    state.feed(0.01, fid, bytes([data[0] ^ 0xFF]) + data[1:])      # a bad CRC
    for fid, data in frames[2]:                                     # counters skip one
        state.feed(0.02, fid, data)
    assert state.crc_failures == 1
    assert state.counter_jumps == len(frames[2])
    assert state.valid("EstMassVelocity", "Vx") == pytest.approx(12.5)
    assert math.isnan(state.valid("EstMassVelocity", "Mass"))


# -- the monitor on a live bus ----------------------------------------------------------------

def test_monitor_on_a_live_virtual_bus():
    channel = f"monitor-live-{id(object())}"
    tx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    rx = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    state, out, stop = MonitorState(), io.StringIO(), threading.Event()
    pub = Publisher(state.codec)
    e = Estimates(vx=20.0, vx_valid=True, mass=1640.0, mass_valid=True, mass_std=9.0,
                  mass_converged=True)
    status = {k: 1.0 for k in state.codec.by_name["VehcanStatus"].signals}

    def send():
        while not stop.is_set():
            for fid, data in pub.frames(e, status):
                tx.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
            time.sleep(0.01)

    sender = threading.Thread(target=send, daemon=True)
    sender.start()
    start = time.monotonic()
    try:
        watch_bus(rx, state, PlainView(out), stopped=lambda: out.getvalue().count("\n") >= 2
                  or time.monotonic() - start > 20)
    finally:
        stop.set()
        sender.join(timeout=2)
        tx.shutdown()
        rx.shutdown()
    lines = out.getvalue().splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("t 1s ") and lines[1].startswith("t 2s ")
    assert "est 7/7 Vx 20.00 m 1640+-9 conv" in lines[-1]
    assert int(re.search(r"pub (\d+)Hz", lines[-1]).group(1)) > 30


# -- vehcan run's status line -----------------------------------------------------------------

class _Clock:
    def __init__(self):
        self.t = 50.0

    def __call__(self):
        return self.t

    def sleep(self, dt):
        self.t += dt


def test_the_status_line_comes_every_interval_on_the_services_clock(caplog):
    clock = _Clock()
    bus = can.Bus(interface="virtual", channel=f"status-{id(clock)}", receive_own_messages=False)
    try:
        service = Service(bus, clock=clock, sleep=clock.sleep, budget_clock=clock)
        line = StatusLine(service, interval_s=1.0).attach()
        with caplog.at_level(logging.INFO, logger="vehcan"):
            for _ in range(350):
                service.tick()
                clock.t += 0.01
    finally:
        bus.shutdown()
    assert line.interval_s == 1.0
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("status: ")]
    assert len(lines) == 3
    # no sensor frames: every input lost, nothing valid; 100 ticks a second
    assert lines[-1] == "status: est 0/7 Vx -- m -- mu ? in 0/6 late 0 rx 0/s pub 100Hz"


@pytest.mark.parametrize("quiet", [False, True])
def test_vehcan_run_logs_a_status_line_unless_quiet(quiet, monkeypatch, caplog):
    monkeypatch.setattr(status_line, "INTERVAL_S", 0.2)
    argv = ["run", "--interface", "virtual", "--channel", f"run-status-{quiet}",
            "--state-dir", "none", "--max-seconds", "0.7"] + (["--quiet"] if quiet else [])
    with caplog.at_level(logging.INFO, logger="vehcan"):
        assert cli.main(argv) == 0
    lines = [r.getMessage() for r in caplog.records if r.getMessage().startswith("status: ")]
    if quiet:
        assert lines == []
    else:
        assert len(lines) >= 2
        assert all(len(line) <= len("status: ") + 80 for line in lines)
        assert all("est 0/7" in line and "in 0/6" in line for line in lines)


def test_status_line_summary_masks_what_depends_on_a_lost_input():
    clock = _Clock()
    bus = can.Bus(interface="virtual", channel=f"status-mask-{id(clock)}",
                  receive_own_messages=False)
    try:
        service = Service(bus, clock=clock, sleep=clock.sleep, budget_clock=clock)
        service.latest = Estimates(vx=10.0, vx_valid=True, mass=1500.0, mass_valid=True,
                                   fx_valid=np.ones(4, bool))
        summary = StatusLine(service).summary(clock())
    finally:
        bus.shutdown()
    assert summary.inputs_lost == tuple(INPUTS)        # nothing received: all lost
    assert math.isnan(summary.vx) and math.isnan(summary.mass)
