"""vehcan as a product: the wheel carries the DBC, the default configuration and the README the
systemd unit names, and an installed copy finds them from outside the checkout.

The build takes ~6 s (pip's isolated build environment: setuptools >= 77 from the index or its
cache). `.ci/run` goes further: a fresh venv with the dependencies, then `vehcan check-config`,
`sim-ecu record`, `vehcan replay` and a short `vehcan demo` from a directory outside the checkout.
"""
from __future__ import annotations

import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from wheel_build import ROOT, build_wheel



@pytest.fixture(scope="module")
def built(tmp_path_factory) -> tuple[Path, str]:
    """A wheel built from a copy of the sources (a stale build/ of the checkout cannot leak in)."""
    return build_wheel(tmp_path_factory.mktemp("wheel"))


@pytest.fixture(scope="module")
def wheel(built) -> Path:
    return built[0]


def test_the_wheel_ships_the_dbc_the_default_config_and_the_readme(built):
    wheel, log = built
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        assert "vehcan/data/vehcan.dbc" in names
        assert "vehcan/data/vehicle_midsize.toml" in names
        # the files themselves, not symlinks: the repository's dbc/ and config/ are the source
        assert zf.read("vehcan/data/vehcan.dbc") == (ROOT / "dbc" / "vehcan.dbc").read_bytes()
        assert (zf.read("vehcan/data/vehicle_midsize.toml")
                == (ROOT / "config" / "vehicle_midsize.toml").read_bytes())
        readme = [n for n in names if n.endswith(".data/data/share/doc/vehcan/README.md")]
        assert len(readme) == 1, "systemd/vehcan.service's Documentation= file"
        assert zf.read(readme[0]) == (ROOT / "README.md").read_bytes()
        (metadata,) = [n for n in names if n.endswith(".dist-info/METADATA")]
        text = zf.read(metadata).decode()
    assert "License-Expression: MIT" in text     # an SPDX string, not the deprecated table
    assert "deprecated" not in log.lower(), log[-2000:]
    assert not any(n.startswith(("tests/", "dbc/", "config/")) for n in names)


def test_an_installed_wheel_finds_its_files_outside_the_checkout(wheel, tmp_path):
    """Installed (no dependencies: those of this venv serve) into a directory of its own and run
    with ``python -S`` from outside the checkout, so that this venv's editable install of the
    checkout (a .pth hook) cannot answer for it."""
    target = tmp_path / "site"
    res = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-compile",
                          "--quiet", "--target", str(target), str(wheel)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    env = {"PYTHONPATH": f"{target}:{sysconfig.get_paths()['purelib']}", "PATH": "/usr/bin:/bin"}
    where = subprocess.run(
        [sys.executable, "-S", "-c", "import vehcan, vehcan.config as c, vehcan.can.codec as k; "
         "k.Codec(); print(vehcan.__file__); print(c.DEFAULT_CONFIG); print(k.DEFAULT_DBC)"],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120)
    assert where.returncode == 0, where.stderr[-2000:]
    for line in where.stdout.split():
        assert Path(line).is_relative_to(target), line
        assert not Path(line).resolve().is_relative_to(ROOT), line
    config = target / "vehcan" / "data" / "vehicle_midsize.toml"
    chk = subprocess.run([sys.executable, "-S", "-m", "vehcan.cli", "check-config", str(config)],
                         capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120)
    assert chk.returncode == 0 and "OK" in chk.stdout, chk.stderr


def test_demo_duration_plays_only_the_first_seconds(tmp_path):
    """`vehcan demo --duration S` (the install check's short demo): S seconds of the manoeuvre
    on the bus, scored; a duration under 1 s is a usage error (exit 2, one line)."""
    import json

    out = tmp_path / "demo"
    res = subprocess.run([sys.executable, "-m", "vehcan.cli", "demo", "--manoeuvre", "dlc-dry",
                          "--duration", "3", "--out", str(out)],
                         capture_output=True, text=True, timeout=240, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    stamps = [float(line.split()[0][1:-1]) for line in (out / "dlc-dry.log").read_text().splitlines()]
    assert 2.5 < stamps[-1] - stamps[0] < 4.5        # 3 s of traffic, not the manoeuvre's 15 s
    assert json.loads((out / "result.json").read_text())["mass_error_percent"] < 5.0
    bad = subprocess.run([sys.executable, "-m", "vehcan.cli", "demo", "--duration", "0.5"],
                         capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
    assert "--duration" in bad.stderr and "Traceback" not in bad.stderr
