"""The systemd units (verify, offline security) and the notify / watchdog protocol."""
import re
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from vehcan.daemon.notify import Notifier

ROOT = Path(__file__).resolve().parents[1]
ANALYZE = shutil.which("systemd-analyze")
needs_analyze = pytest.mark.skipif(ANALYZE is None, reason="systemd-analyze not installed "
                                   "(Debian package 'systemd'; .ci/run installs it)")


def _unit_copy(tmp_path: Path, name: str) -> Path:
    """The unit with ExecStart pointing at this environment's console script (verify checks it)."""
    bindir = Path(sys.executable).parent
    text = (ROOT / "systemd" / name).read_text()
    text = re.sub(r"ExecStart=/opt/vehcan/bin/(\S+)", lambda m: f"ExecStart={bindir / m.group(1)}", text)
    path = tmp_path / name
    path.write_text(text)
    return path


@needs_analyze
@pytest.mark.parametrize("name", ["vehcan.service", "sim-ecu.service"])
def test_units_verify_clean(tmp_path, name):
    path = _unit_copy(tmp_path, name)
    res = subprocess.run([ANALYZE, "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert res.stderr.strip() == "", res.stderr


def _exposure(path: Path) -> tuple[float, str]:
    res = subprocess.run([ANALYZE, "security", "--offline=yes", str(path)], capture_output=True,
                         text=True, timeout=60)
    match = re.search(r"Overall exposure level for \S+: ([0-9.]+)", res.stdout + res.stderr)
    assert match, res.stdout[-500:] + res.stderr[-500:]
    return float(match.group(1)), res.stdout


@needs_analyze
def test_vehcan_unit_exposure_at_most_1_0(tmp_path):
    exposure, report = _exposure(_unit_copy(tmp_path, "vehcan.service"))
    flagged = [line.split()[1] for line in report.splitlines() if line.startswith("\u2717")]
    assert exposure <= 1.0, f"exposure {exposure}; flagged: {flagged}"
    # what is left is what a CAN service on the host's network namespace cannot drop (the unit
    # says why for each)
    assert set(flagged) <= {"RootDirectory=/RootImage=", "RestrictAddressFamilies=~AF_UNIX",
                            "RestrictAddressFamilies=~\u2026", "PrivateNetwork=", "DeviceAllow="}, flagged


def _settings(name: str) -> dict[str, list[str]]:
    """The unit's Key=value lines (comments left out), values per key in file order."""
    out: dict[str, list[str]] = {}
    for line in (ROOT / "systemd" / name).read_text().splitlines():
        if "=" in line and not line.startswith(("#", ";", "[")):
            key, _, value = line.partition("=")
            out.setdefault(key.strip(), []).append(value.strip())
    return out


def test_unit_has_the_required_settings():
    s = _settings("vehcan.service")
    required = {"Type": "notify", "Restart": "on-failure", "StateDirectory": "vehcan",
                "DynamicUser": "yes", "NoNewPrivileges": "yes", "ProtectSystem": "strict",
                "ProtectHome": "yes", "PrivateTmp": "yes", "PrivateDevices": "yes",
                "PrivateMounts": "yes", "CapabilityBoundingSet": "", "ProtectClock": "yes",
                "RestrictAddressFamilies": "AF_CAN AF_UNIX", "IPAddressDeny": "any",
                "SystemCallArchitectures": "native"}
    for key, value in required.items():
        assert s.get(key) == [value], (key, s.get(key))
    assert s["SystemCallFilter"][0] == "@system-service"
    assert "WatchdogSec" in s
    for name in ("vehcan.service", "sim-ecu.service"):
        families = " ".join(_settings(name)["RestrictAddressFamilies"])
        assert "AF_NETLINK" not in families and "AF_INET" not in families, (name, families)


@pytest.mark.parametrize("name, directory", [("vehcan.service", "vehcan"),
                                             ("sim-ecu.service", "sim-ecu")])
def test_numba_caches_in_a_directory_the_unit_provides(name, directory):
    """The venv is read-only to a DynamicUser= unit and it has no home: numba's cache goes to the
    unit's own CacheDirectory= (each unit its own: their dynamic users differ)."""
    s = _settings(name)
    assert s["CacheDirectory"] == [directory]
    assert f"NUMBA_CACHE_DIR=%C/{directory}/numba" in s["Environment"]


def test_units_run_the_prefix_venv_that_systemd_install_makes():
    """ExecStart= names /opt/vehcan/bin (systemd/install's default prefix, which it replaces with
    --prefix); vehcan runs on the configuration the install puts in /etc/vehcan."""
    for name, script in (("vehcan.service", "vehcan"), ("sim-ecu.service", "sim-ecu")):
        (exec_start,) = _settings(name)["ExecStart"]
        assert exec_start.split()[0] == f"/opt/vehcan/bin/{script}", exec_start
    assert "--config /etc/vehcan/vehcan.toml" in _settings("vehcan.service")["ExecStart"][0]


def test_memory_max_leaves_room_above_the_daemons_budget_and_still_bounds_it():
    """MemoryMax= in MB: above `vehcan bench`'s RSS budget for the daemon (150 MB; measured peak
    ~70-78 MB) plus socket buffers and page cache, and low enough to stop a leak early."""
    value = _settings("vehcan.service")["MemoryMax"]
    assert len(value) == 1
    match = re.fullmatch(r"(\d+)([KMG])", value[0])
    assert match, value
    mb = int(match.group(1)) * {"K": 1 / 1024, "M": 1, "G": 1024}[match.group(2)]
    assert 200 <= mb <= 512, mb


def test_documentation_points_at_the_readme_the_wheel_installs():
    """Documentation= names the README that pyproject's data-files install into
    <prefix>/share/doc/vehcan/, the prefix being the one whose bin/ holds ExecStart's script (the
    wheel test checks the file is in the wheel, .ci/run that it is there after an install)."""
    import tomllib

    s = _settings("vehcan.service")
    (doc,) = s["Documentation"]
    assert doc.startswith("file://"), doc
    script = Path(s["ExecStart"][0].split()[0])
    assert script.parent.name == "bin"
    assert Path(doc[len("file://"):]) == script.parent.parent / "share" / "doc" / "vehcan" / "README.md"
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "README.md" in project["tool"]["setuptools"]["data-files"]["share/doc/vehcan"]


@pytest.fixture
def notify_socket(tmp_path):
    path = tmp_path / "notify.sock"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(path))
    sock.settimeout(0.5)
    yield path, sock
    sock.close()


def _received(sock) -> list[str]:
    out = []
    while True:
        try:
            out.append(sock.recv(256).decode())
        except (BlockingIOError, socket.timeout):
            return out


def test_notifier_sends_ready_and_is_a_no_op_outside_systemd(notify_socket):
    path, sock = notify_socket
    n = Notifier({"NOTIFY_SOCKET": str(path), "WATCHDOG_USEC": "2000000"})
    assert n.enabled and n.watchdog_s == pytest.approx(1.0)
    assert n.notify("READY=1")
    assert _received(sock) == ["READY=1"]
    assert not Notifier({}).notify("READY=1")
