"""The service install route (`systemd/install`, docs/service.md) and the installed product run by a
service account: a root-owned venv, an account without a home (what DynamicUser= and ProtectHome=
give a unit), numba's cache where that account can write, or none and one warning line.

The module builds a wheel from a copy of the sources and installs it with `systemd/install` once
(~1 min: the dependencies from the index or pip's cache); the runs as `nobody` compile their kernels
without a cache (~15-20 s each). `.ci/service-install` does the same install from CI.
"""
from __future__ import annotations

import os
import pwd
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

from vehcan import _numba_cache
from wheel_build import build_wheel
from vehcan.replay import COMPILE_ABOVE_BYTES

ROOT = Path(__file__).resolve().parents[1]
ANALYZE = shutil.which("systemd-analyze")
RUNUSER = shutil.which("runuser")
CACHE_OFF = "numba's on-disk cache is off"


# --- where numba's cache goes (in this process; "unwritable" = below a regular file, even for root)

@pytest.fixture
def places(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    return tmp_path, blocker


def test_an_explicit_writable_numba_cache_dir_is_kept(places):
    tmp, blocker = places
    env = {"NUMBA_CACHE_DIR": str(tmp / "mine"), "HOME": str(blocker)}
    assert _numba_cache.decide(blocker / "pkg", env) == (True, None)
    assert env["NUMBA_CACHE_DIR"] == str(tmp / "mine")


def test_a_writable_source_tree_keeps_numbas_own_cache(places):
    tmp, blocker = places
    env = {"HOME": str(blocker), "CACHE_DIRECTORY": str(tmp / "unit")}
    assert _numba_cache.decide(tmp / "pkg", env) == (True, None)
    assert "NUMBA_CACHE_DIR" not in env


def test_a_read_only_install_caches_in_the_units_cache_directory_first(places):
    tmp, blocker = places
    env = {"HOME": str(tmp / "home"), "CACHE_DIRECTORY": f"{tmp / 'unit'}:{tmp / 'other'}",
           "XDG_CACHE_HOME": str(blocker)}
    assert _numba_cache.decide(blocker / "pkg", env) == (True, None)
    assert env["NUMBA_CACHE_DIR"] == str(tmp / "unit" / "numba")


def test_then_the_home_cache(places):
    tmp, blocker = places
    env = {"HOME": str(tmp / "home"), "XDG_CACHE_HOME": str(blocker)}
    assert _numba_cache.decide(blocker / "pkg", env) == (True, None)
    assert env["NUMBA_CACHE_DIR"] == str(tmp / "home" / ".cache" / "vehcan" / "numba")


def test_nowhere_writable_turns_the_cache_off_with_the_places_tried(places):
    _, blocker = places
    env = {"HOME": str(blocker), "NUMBA_CACHE_DIR": ""}
    ok, reason = _numba_cache.decide(blocker / "pkg", env)
    assert not ok and str(blocker / "pkg" / "__pycache__") in reason
    assert not env["NUMBA_CACHE_DIR"]


def test_an_unwritable_explicit_dir_is_reported_not_redirected(places):
    tmp, blocker = places
    env = {"HOME": str(blocker), "NUMBA_CACHE_DIR": str(blocker / "x"),
           "CACHE_DIRECTORY": str(tmp / "unit")}
    ok, reason = _numba_cache.decide(blocker / "pkg", env)
    assert not ok and "NUMBA_CACHE_DIR" in reason
    assert env["NUMBA_CACHE_DIR"] == str(blocker / "x")


# --- the install route ---------------------------------------------------------------------------

needs_system_python = pytest.mark.skipif(
    not Path("/usr/bin/python3").exists(),
    reason="no /usr/bin/python3: the install needs an interpreter other accounts can run")


@needs_system_python
def test_dry_run_changes_nothing(tmp_path):
    res = subprocess.run(["bash", str(ROOT / "systemd" / "install"), "--dry-run",
                          "--prefix", str(tmp_path / "opt"), "--units-dir", str(tmp_path / "units"),
                          "--etc-dir", str(tmp_path / "etc")],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "+ " in res.stdout and "-m venv" in res.stdout
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def installed():
    """`systemd/install --prefix` of a wheel built from a copy of the sources, into a directory
    that other accounts can read (a root-owned install, as /opt/vehcan would be)."""
    if not Path("/usr/bin/python3").exists():
        pytest.skip("no /usr/bin/python3: the install needs an interpreter other accounts can run")
    top = Path(tempfile.mkdtemp(prefix="vehcan-service-", dir="/tmp"))
    top.chmod(0o755)
    try:
        wheel, _ = build_wheel(top)
        res = subprocess.run(["bash", str(ROOT / "systemd" / "install"), "--wheel", str(wheel),
                              "--prefix", str(top / "opt" / "vehcan"),
                              "--units-dir", str(top / "units"),
                              "--etc-dir", str(top / "etc" / "vehcan")],
                             capture_output=True, text=True, timeout=900)
        assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
        yield top, res.stdout
    finally:
        shutil.rmtree(top, ignore_errors=True)


def test_install_makes_a_venv_the_config_and_units_pointing_into_it(installed):
    top, log = installed
    prefix = top / "opt" / "vehcan"
    for script in ("vehcan", "sim-ecu"):
        assert os.access(prefix / "bin" / script, os.X_OK)
    # the package's default configuration (the installed copy's, not this checkout's)
    assert ((top / "etc" / "vehcan" / "vehcan.toml").read_bytes()
            == (top / "src" / "config" / "vehicle_midsize.toml").read_bytes())
    assert f"install -D -m 0644 {prefix}/lib/" in log
    unit = (top / "units" / "vehcan.service").read_text()
    assert f"ExecStart={prefix}/bin/vehcan run --config {top}/etc/vehcan/vehcan.toml" in unit
    assert f"Documentation=file://{prefix}/share/doc/vehcan/README.md" in unit
    assert (prefix / "share" / "doc" / "vehcan" / "README.md").is_file()
    assert f"ExecStart={prefix}/bin/sim-ecu run" in (top / "units" / "sim-ecu.service").read_text()
    # no extras: the service needs none of them
    res = subprocess.run([str(prefix / "bin" / "python"), "-c", "import asammdf"],
                         capture_output=True, text=True)
    assert res.returncode != 0
    if not Path("/run/systemd/system").is_dir():
        assert "not running as PID 1" in log and "+ systemctl" not in log


@pytest.mark.skipif(ANALYZE is None, reason="systemd-analyze not installed (Debian package "
                    "'systemd'; .ci/run installs it)")
def test_the_installed_units_verify_with_their_real_execstart(installed):
    top, _ = installed
    units = [str(top / "units" / name) for name in ("vehcan.service", "sim-ecu.service")]
    res = subprocess.run([ANALYZE, "verify", *units], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and res.stderr.strip() == "", res.stderr


# --- the installed product run by an account without a home -------------------------------------

needs_runuser = pytest.mark.skipif(os.geteuid() != 0 or RUNUSER is None,
                                   reason="needs root and runuser(1) to run as 'nobody'")


@pytest.fixture(scope="module")
def nobody_dir(installed):
    """A directory the account 'nobody' owns, for its outputs and its cache."""
    top, _ = installed
    path = top / "nobody"
    path.mkdir()
    user = pwd.getpwnam("nobody")
    os.chown(path, user.pw_uid, user.pw_gid)
    return path


def _as_nobody(installed, cwd: Path, *argv: str, **env: str) -> subprocess.CompletedProcess:
    top, _ = installed
    environment = {"PATH": "/usr/bin:/bin", "HOME": "/nonexistent", "NUMBA_CACHE_DIR": "", **env}
    command = [RUNUSER, "-u", "nobody", "--", "env", "-i",
               *(f"{k}={v}" for k, v in environment.items()),
               str(top / "opt" / "vehcan" / "bin" / argv[0]), *argv[1:]]
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=600)


@needs_runuser
def test_simulate_without_a_writable_cache_compiles_and_warns_once(installed, nobody_dir):
    res = _as_nobody(installed, nobody_dir, "sim-ecu", "simulate", "-m", "dlc-dry",
                     "--out", str(nobody_dir / "x.csv"))
    assert res.returncode == 0, res.stderr[-3000:]
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and CACHE_OFF in lines[0], res.stderr
    assert (nobody_dir / "x.csv").stat().st_size > 0


@needs_runuser
def test_record_caches_in_cache_directory_and_a_compiled_replay_runs_without(installed,
                                                                             nobody_dir, shifted):
    cache = nobody_dir / "cache"          # as systemd's CacheDirectory= gives it, in $CACHE_DIRECTORY
    res = _as_nobody(installed, nobody_dir, "sim-ecu", "record", "-m", "dlc-dry",
                     "--out", str(nobody_dir / "x.log"), CACHE_DIRECTORY=str(cache))
    assert res.returncode == 0 and res.stderr.strip() == "", res.stderr[-3000:]
    assert list((cache / "numba").rglob("*.nbi")), "the plant's kernels were not cached"

    # a log long enough that replay runs the compiled kernels (vehcan.replay.COMPILE_ABOVE_BYTES)
    lines = (nobody_dir / "x.log").read_text().splitlines()
    drive_s = float(lines[-1].split(")")[0][1:]) - float(lines[0].split(")")[0][1:]) + 1.0
    copies = COMPILE_ABOVE_BYTES[1] // (nobody_dir / "x.log").stat().st_size + 1
    long_log = nobody_dir / "long.log"
    long_log.write_text("\n".join(line for k in range(copies)
                                  for line in shifted(lines, k * drive_s)) + "\n")
    long_log.chmod(0o644)
    res = _as_nobody(installed, nobody_dir, "vehcan", "replay", str(long_log), "--jobs", "1",
                     "--out", str(nobody_dir / "r.csv"))
    assert res.returncode == 0, res.stderr[-3000:]
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and CACHE_OFF in lines[0], res.stderr   # it took the compiled path
    assert sum(1 for _ in open(nobody_dir / "r.csv")) > 1000
