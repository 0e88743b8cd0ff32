"""Ctrl-C in every long-running command (issue 11 item 12): exit 130, one line ("interrupted"),
no traceback from any process, nothing half-written left that looks complete, no process left.

Real subprocesses, interrupted once they are demonstrably at work (a progress line, a growing
temporary file, a worker process), never after a fixed sleep: the tests do not depend on the
machine's speed. "group" sends SIGINT to the whole process group, as a terminal's Ctrl-C does;
"process" to the command's own process only (its children must not outlive it either)."""
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from sim_ecu.ecu import write_log


class Running:
    """A command in its own session (process group), its stdout and stderr read as they come."""

    def __init__(self, args: list[str], cwd: Path) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", *args], cwd=cwd,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     start_new_session=True)
        self.out = bytearray()
        self.err = bytearray()
        self._threads = [threading.Thread(target=self._pump, args=(s, b), daemon=True)
                         for s, b in ((self.proc.stdout, self.out), (self.proc.stderr, self.err))]
        for t in self._threads:
            t.start()

    @staticmethod
    def _pump(stream, buf: bytearray) -> None:
        while chunk := stream.read1(4096):
            buf.extend(chunk)

    def wait_for(self, what: str, condition, timeout: float = 180.0) -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            if self.proc.poll() is not None:
                pytest.fail(f"ended (exit {self.proc.returncode}) before {what}: "
                            f"{bytes(self.err).decode(errors='replace')[-1500:]}")
            if time.monotonic() > deadline:
                self.kill()
                pytest.fail(f"no {what} within {timeout} s")
            time.sleep(0.01)

    def interrupt(self, mode: str) -> None:
        if mode == "group":
            os.killpg(self.proc.pid, signal.SIGINT)
        else:
            os.kill(self.proc.pid, signal.SIGINT)

    def finish(self, timeout: float = 60.0) -> tuple[int, str, str]:
        try:
            rc = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail("still running after the interrupt")
        for t in self._threads:
            t.join(timeout=10)
        return rc, bytes(self.out).decode(errors="replace"), bytes(self.err).decode(errors="replace")

    def kill(self) -> None:
        for pid in [self.proc.pid, *descendants(self.proc.pid)]:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def descendants(pid: int) -> list[int]:
    """Every living process below ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if fields[0] not in ("Z", "X"):
                children.setdefault(int(fields[1]), []).append(int(entry))
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except OSError:
        return False


def cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            return fh.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def open_files(pid: int) -> list[str]:
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return []
    out = []
    for fd in fds:
        try:
            out.append(os.readlink(f"/proc/{pid}/fd/{fd}"))
        except OSError:
            pass
    return out


def assert_one_interrupted_line(rc: int, err: str, prog: str) -> None:
    assert rc == 130, err[-2000:]
    assert "Traceback" not in err, err[-3000:]
    lines = [line for line in err.replace("\r", "\n").splitlines() if line.strip()]
    assert lines and lines[-1] == f"{prog}: interrupted", err[-1500:]
    assert sum("interrupted" in line for line in lines) == 1, err[-1500:]


def assert_gone(pids: list[int]) -> None:
    deadline = time.monotonic() + 10
    while any(map(alive, pids)) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = [pid for pid in pids if alive(pid)]
    for pid in left:                     # never leave one behind, even on failure
        os.kill(pid, signal.SIGKILL)
    assert not left, [cmdline(p) for p in left]


@pytest.fixture(scope="module")
def long_log(run_manoeuvre, tmp_path_factory):
    """40 drives back to back, no gap (60000 samples, ~29 MB): several seconds of replay."""
    result = run_manoeuvre("dlc-dry", 0)
    folder = tmp_path_factory.mktemp("long")
    one = folder / "one.log"
    write_log(result, one)
    lines = one.read_text().splitlines(keepends=True)
    path = folder / "long.log"
    with open(path, "w") as fh:
        for k in range(40):
            shift = k * result.n * 0.01
            fh.writelines(f"({float(line[1:line.index(')')]) + shift:.6f}){line[line.index(')') + 1:]}"
                          for line in lines)
    return path


def _growing_temporary(folder: Path, minimum: int):
    """A condition: some file in ``folder`` other than inputs has grown past ``minimum`` bytes."""
    def condition() -> bool:
        return any(p.is_file() and p.stat().st_size > minimum for p in folder.iterdir())
    return condition


@pytest.mark.parametrize("jobs, mode", [("1", "group"), ("2", "group"), ("2", "process")])
def test_ctrl_c_in_replay(long_log, tmp_path, jobs, mode):
    """Mid-log: the CSV is being written (its temporary file grows), with --jobs 2 the worker
    runs. Afterwards: no CSV, no temporary file, no worker, no traceback from either process."""
    out = tmp_path / "est.csv"
    run = Running(["vehcan.cli", "replay", str(long_log), "--out", str(out), "--jobs", jobs],
                  tmp_path)
    workers: list[int] = []
    try:
        run.wait_for("CSV rows", _growing_temporary(tmp_path, 50_000))
        workers = descendants(run.proc.pid)
        assert len(workers) == (1 if jobs == "2" else 0), [cmdline(p) for p in workers]
        run.interrupt(mode)
        rc, stdout, err = run.finish()
    finally:
        run.kill()
    assert_one_interrupted_line(rc, err, "vehcan")
    assert stdout == ""
    assert list(tmp_path.iterdir()) == [], "nothing left: no CSV, no temporary file"
    assert_gone(workers)


def test_ctrl_c_in_demo(tmp_path):
    """While it plays (the live view is on stdout): no demo folder is left (none existed), no
    traceback from the main thread or the plant's and vehcan's threads."""
    out = tmp_path / "demo"
    run = Running(["vehcan.cli", "demo", "--manoeuvre", "dlc-dry", "--out", str(out)], tmp_path)
    try:
        run.wait_for("the live view", lambda: b" Vx " in run.out and b" m/s " in run.out)
        run.interrupt("group")
        rc, _, err = run.finish()
    finally:
        run.kill()
    assert_one_interrupted_line(rc, err, "vehcan")
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_in_demo_keeps_an_earlier_demo(tmp_path):
    out = tmp_path / "demo"
    out.mkdir()
    (out / "nrms.md").write_text("an earlier, complete demo\n")
    run = Running(["vehcan.cli", "demo", "--manoeuvre", "dlc-dry", "--out", str(out)], tmp_path)
    try:
        run.wait_for("the live view", lambda: b" Vx " in run.out and b" m/s " in run.out)
        run.interrupt("group")
        rc, _, err = run.finish()
    finally:
        run.kill()
    assert_one_interrupted_line(rc, err, "vehcan")
    assert [p.name for p in out.iterdir()] == ["nrms.md"]
    assert (out / "nrms.md").read_text() == "an earlier, complete demo\n"


@pytest.mark.parametrize("after", ["[1/", "[2/"])
def test_ctrl_c_in_validate(tmp_path, after):
    """Right after a progress line the next seed's plant runs (numba-compiled, ~0.2 s of the
    ~0.7 s a seed takes): the interrupt lands in compiled code or next to it. No JSON, no
    Markdown, no plots folder (the first manoeuvre's plots were made already), one line, on a
    line of its own after the progress line."""
    json_out, md, plots = tmp_path / "v.json", tmp_path / "v.md", tmp_path / "plots"
    run = Running(["sim_ecu", "validate", "--manoeuvre", "all", "--seeds", "0-4", "--json",
                   str(json_out), "--markdown", str(md), "--plots", str(plots)], tmp_path)
    try:
        run.wait_for(f"progress {after}", lambda: after.encode() in run.err)
        run.interrupt("group")
        rc, _, err = run.finish()
    finally:
        run.kill()
    assert_one_interrupted_line(rc, err, "sim-ecu")
    assert list(tmp_path.iterdir()) == []


def test_ctrl_c_in_bench_while_its_replay_child_runs(tmp_path, run_manoeuvre):
    """The bench's own replay CLI child gets the terminal's Ctrl-C too: still one line."""
    log = tmp_path / "in" / "drive.log"
    log.parent.mkdir()
    write_log(run_manoeuvre("dlc-dry", 0), log)
    out = tmp_path / "out"
    out.mkdir()
    run = Running(["vehcan.cli", "bench", "--log", str(log), "--repeats", "1", "--json",
                   str(out / "b.json")], tmp_path)

    def child_replay() -> bool:
        """The CLI child is replaying: it has its CSV (or the CSV's temporary file) open."""
        for pid in descendants(run.proc.pid):
            args = cmdline(pid).split()
            if "replay" in args and "--out" in args:
                name = Path(args[args.index("--out") + 1]).name
                return any(name in target for target in open_files(pid))
        return False

    try:
        run.wait_for("the bench's replay child", child_replay)
        children = descendants(run.proc.pid)
        run.interrupt("group")
        rc, _, err = run.finish()
    finally:
        run.kill()
    assert_one_interrupted_line(rc, err, "vehcan")
    assert list(out.iterdir()) == []
    assert_gone(children)


def _can_make_netns() -> bool:
    return os.geteuid() == 0 and bool(shutil.which("unshare")) and bool(shutil.which("ip"))


@pytest.mark.skipif(not _can_make_netns(), reason="needs root with unshare/ip (the HIL's netns)")
@pytest.mark.parametrize("mode", ["group", "process"])
def test_ctrl_c_in_hil(tmp_path, mode):
    """While the plant plays and the log grows: every process of the HIL (the namespace's
    process, the vehcan daemon, the sim-ECU) is gone afterwards; no JSON, no log."""
    run = Running(["sim_ecu", "hil", "--manoeuvre", "dlc-dry", "--json", str(tmp_path / "h.json"),
                   "--log", str(tmp_path / "h.log")], tmp_path)
    procs: list[int] = []
    try:
        run.wait_for("frames in the log", _growing_temporary(tmp_path, 20_000), timeout=120)
        procs = descendants(run.proc.pid)
        assert any(" run " in cmdline(p) and "vehcan" in cmdline(p) for p in procs)
        run.interrupt(mode)
        rc, _, err = run.finish(timeout=90)
    finally:
        run.kill()
    assert_one_interrupted_line(rc, err, "sim-ecu")
    assert list(tmp_path.iterdir()) == []
    assert_gone(procs)


def _numba_like(*_args):
    """What numba makes of a KeyboardInterrupt raised in a Python callback of compiled code
    (seen in 'sim-ecu validate': "_numba_unpickle returned a result with an exception set")."""
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("<function _numba_unpickle> returned a result with an exception "
                              "set") from exc
    except SystemError as exc:
        raise SystemError("<function _numba_unpickle> returned a result with an exception "
                          "set") from exc


def test_an_interrupt_that_numba_turned_into_a_system_error_is_still_an_interrupt(
        monkeypatch, capsys):
    import sim_ecu.cli as sim_cli
    import vehcan.cli as vehcan_cli

    monkeypatch.setattr(sim_cli, "_cmd_manoeuvres", _numba_like)
    assert sim_cli.main(["manoeuvres"]) == 130
    assert capsys.readouterr().err == "sim-ecu: interrupted\n"
    monkeypatch.setattr(vehcan_cli, "_cmd_replay", _numba_like)
    assert vehcan_cli.main(["replay", "x.log", "--out", "x.csv"]) == 130
    assert capsys.readouterr().err == "vehcan: interrupted\n"


def test_main_leaves_the_signal_handlers_as_it_found_them(tmp_path):
    """main() may be called in-process (tests): Ctrl-C must then behave as before."""
    from vehcan.cli import main as vehcan_main

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    (tmp_path / "empty.log").write_text("")
    assert vehcan_main(["replay", str(tmp_path / "empty.log"), "--out", str(tmp_path / "x.csv")]) == 1
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    assert "VEHCAN_PARENT_REPORTS_INTERRUPT" not in os.environ


@pytest.mark.parametrize("command, prog, started", [
    (["vehcan.cli", "run", "--interface", "virtual", "--channel", "ctrl-c", "--state-dir", "none"],
     "vehcan", b"vehcan running"),
    (["sim_ecu", "run", "--manoeuvre", "dlc-dry", "--loop", "--interface", "virtual",
      "--channel", "ctrl-c"], "sim-ecu", b"sim-ecu: playing"),
])
def test_ctrl_c_stops_a_run_cleanly_with_exit_130_and_sigterm_with_0(tmp_path, command, prog, started):
    """The service and the plant stop cleanly on both; Ctrl-C is still an interrupt to the shell
    (130, one line: they used to exit 0), SIGTERM is systemd's stop (0)."""
    for stop, expected in ((signal.SIGINT, 130), (signal.SIGTERM, 0)):
        run = Running(command, tmp_path)
        try:
            run.wait_for("it to run", lambda: started in run.err)
            run.proc.send_signal(stop)
            rc, _, err = run.finish()
        finally:
            run.kill()
        if expected == 130:
            assert_one_interrupted_line(rc, err, prog)
        else:
            assert rc == 0 and "Traceback" not in err, err[-2000:]
