"""A campaign's data and processes under accidents: a power cut while a case file is written, a
case file left empty or corrupt, a seed that does not fit the results table, a config that is no
config, TOML nested without end, a campaign killed while its workers run."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sim_ecu.campaign import store
from sim_ecu.campaign.errors import SpecError
from sim_ecu.campaign.spec import parse_spec

REPO = Path(__file__).resolve().parents[2]
FAMILY = '[[family]]\nname = "paper-dlc-dry"\n'


def _spec(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(text)
    return path


def test_a_case_file_reaches_the_disk_before_its_rename_and_the_rename_after(tmp_path, monkeypatch):
    """Without the fsyncs a power cut can leave the renamed file empty (the rename is on disk,
    its data not yet)."""
    calls = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        calls.append(("fsync", "dir" if os.path.isdir(f"/proc/self/fd/{fd}") else "file"))
        real_fsync(fd)

    def replace(src, dst):
        calls.append(("replace", Path(dst).name))
        real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    store.write_text(tmp_path / "x.json", "{}\n")
    assert calls == [("fsync", "file"), ("replace", "x.json"), ("fsync", "dir")]
    assert (tmp_path / "x.json").read_text() == "{}\n"
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize("text, why", [
    ("", "empty"),
    ('{"case": {"case_id": "a"', "not valid JSON"),
    ("{}", "no case and row"),
    ('{"case": {}, "row": {"case_id": "a"}}', "no error field"),
    ('{"case": {}, "row": {"case_id": "a", "error": ""}}', "no nrms_Vx, mass_error_percent, cpu_s"),
])
def test_a_case_file_without_a_result_is_not_a_result(tmp_path, text, why):
    store.prepare(tmp_path)
    store.case_path(tmp_path, "a").write_text(text)
    store.case_path(tmp_path, "b").write_text(
        '{"case": {}, "row": {"case_id": "b", "error": "ValueError: x"}}')   # a failed case is one
    good, bad = store.scan(tmp_path)
    assert good == {"b"} and bad == {"a": why}
    assert store.stored_ids(tmp_path) == {"b"}


@pytest.mark.parametrize("text, names", [
    ("seeds = [18446744073709551617]\n" + FAMILY, ["seeds[0]", "64-bit"]),
    ("seeds = 18446744073709551617\n" + FAMILY, ["seeds", "<= 100000"]),
    ("sample_seed = 9223372036854775808\n" + FAMILY, ["sample_seed", "64-bit"]),
    ('[[family]]\nname = "slalom"\nseeds = [0, 99999999999999999999]\n', ["seeds[1]", "64-bit"]),
    ('[[family]]\nname = "slalom"\ncases = 1000001\nranges = { mu = [0.3, 1.0] }\n',
     ["cases", "<= 100000"]),
    ('[[family]]\nname = "slalom"\nfixed = { mu = 1' + "0" * 400 + ' }\n', ["fixed.mu", "finite number"]),
])
def test_an_integer_that_does_not_fit_is_refused_naming_the_key(tmp_path, text, names):
    with pytest.raises(SpecError) as info:
        parse_spec(_spec(tmp_path, text))
    message = str(info.value)
    assert "\n" not in message and str(tmp_path / "c.toml") in message
    for name in names:
        assert name in message, message


def test_the_largest_seed_the_table_holds_is_accepted(tmp_path):
    spec = parse_spec(_spec(tmp_path, f"seeds = [0, {2**63 - 1}]\n" + FAMILY))
    assert spec.families[0].seeds == (0, 2**63 - 1)


@pytest.mark.parametrize("config, needle", [
    ("/etc/passwd", "/etc/passwd: line 1: not valid TOML"),
    ("bad.toml", "bad.toml: [tuning.mass] max_extra"),
])
def test_a_config_that_does_not_load_is_refused_when_the_spec_is_read(tmp_path, config, needle):
    from vehcan.config import DEFAULT_CONFIG

    (tmp_path / "bad.toml").write_text(DEFAULT_CONFIG.read_text() + "\n[tuning.mass]\nmax_extra = 1e308\n")
    with pytest.raises(SpecError) as info:
        parse_spec(_spec(tmp_path, f'config = "{config}"\n' + FAMILY))
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{tmp_path / 'c.toml'}: config: ")
    assert needle in message, message


def test_the_cli_refuses_a_config_that_is_no_config_before_running_anything(tmp_path):
    spec = _spec(tmp_path, 'config = "/etc/passwd"\n' + FAMILY)
    proc = subprocess.run([sys.executable, "-m", "sim_ecu", "campaign", str(spec), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "config: /etc/passwd" in lines[0], proc.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("nested", ["[" * 5000 + "]" * 5000, "{a = " * 5000 + "1" + "}" * 5000])
def test_toml_nested_thousands_deep_is_one_line(tmp_path, nested):
    path = _spec(tmp_path, f"x = {nested}\n")
    with pytest.raises(SpecError, match="nested too deep"):
        parse_spec(path)
    for cmd in (["-m", "sim_ecu", "campaign", str(path), "--out", str(tmp_path / "o")],
                ["-m", "vehcan.cli", "check-config", str(path)]):
        proc = subprocess.run([sys.executable, *cmd], capture_output=True, text=True, timeout=120,
                              cwd=REPO)
        assert proc.returncode in (1, 2) and "Traceback" not in proc.stderr, proc.stderr[-2000:]
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "nested too deep" in lines[0], proc.stderr


# --------------------------------------------------------------------------------------------
# Processes: no worker outlives its campaign
# --------------------------------------------------------------------------------------------
def _alive(pids: list[int]) -> list[int]:
    import psutil

    out = []
    for pid in pids:
        try:
            if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                out.append(pid)
        except psutil.NoSuchProcess:
            pass
    return out


def _wait_gone(pids: list[int], seconds: float) -> list[int]:
    deadline = time.monotonic() + seconds
    while _alive(pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return _alive(pids)


def _kill(pids: list[int]) -> None:
    for pid in _alive(pids):
        os.kill(pid, signal.SIGKILL)


BUSY = """
import os, sys, time
from sim_ecu.campaign.cluster import client
with client(workers=1, warm=False) as c:
    print(*c.run(os.getpid).values(), flush=True)
    busy = c.submit(sum, range(10**13), pure=False)   # minutes in C, holding the GIL
    time.sleep(1.0)
    print("busy", flush=True)
    busy.result()
"""


def test_a_worker_busy_in_compiled_code_dies_with_its_killed_campaign():
    """Dask's own watch is a Python thread, which a case in compiled code (holding the GIL)
    keeps from running: the kernel's parent-death signal ends the worker all the same."""
    proc = subprocess.Popen([sys.executable, "-c", BUSY], stdout=subprocess.PIPE, text=True,
                            cwd=REPO, start_new_session=True)
    workers: list[int] = []
    try:
        workers = [int(p) for p in proc.stdout.readline().split()]
        assert len(workers) == 1 and proc.stdout.readline().strip() == "busy"
        os.kill(proc.pid, signal.SIGKILL)                # the parent only, as the OOM killer does
        proc.wait(timeout=10)
        assert _wait_gone(workers, 5.0) == [], "the worker outlived its killed campaign"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        _kill(workers)


@pytest.mark.parametrize("signum, seconds", [(signal.SIGKILL, 5.0), (signal.SIGTERM, 5.0),
                                             (signal.SIGINT, 5.0)])
def test_no_worker_outlives_a_killed_campaign(tmp_path, signum, seconds):
    import psutil

    proc = subprocess.Popen([sys.executable, "-m", "sim_ecu", "campaign",
                             str(REPO / "campaigns" / "smoke.toml"), "--out", str(tmp_path / "o"),
                             "--workers", "2", "--no-plots"], stderr=subprocess.PIPE, text=True,
                            cwd=REPO, start_new_session=True)
    children: list[int] = []
    try:
        for line in proc.stderr:
            if "[1/8]" in line:
                break
        children = [c.pid for c in psutil.Process(proc.pid).children(recursive=True)]
        assert len(children) >= 2                        # the two workers (and dask's helpers)
        os.kill(proc.pid, signum)                        # the campaign's process only
        killed = time.monotonic()
        rest = proc.stderr.read()
        status = proc.wait(timeout=60)
        assert status == {signal.SIGKILL: -9, signal.SIGTERM: 143, signal.SIGINT: 130}[signum], rest
        left = _wait_gone(children, max(0.1, seconds - (time.monotonic() - killed)))
        assert left == [], f"a worker outlived its campaign by {seconds} s"
        if signum != signal.SIGKILL:                     # one line, the results kept
            assert "Traceback" not in rest
            assert [ln for ln in rest.splitlines() if not ln.startswith("campaign: [")][-1].startswith(
                "sim-ecu: interrupted" if signum == signal.SIGINT else "sim-ecu: terminated")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        _kill(children)
