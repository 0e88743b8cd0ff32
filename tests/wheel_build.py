"""A wheel of this checkout built from a copy of its sources (so a stale build/ of the checkout
cannot leak in), for the tests that install it (packaging, the service install route)."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "README.md", "vehcan", "sim_ecu", "dbc", "config")


def build_wheel(top: Path) -> tuple[Path, str]:
    """The wheel, built in ``top`` (sources copied to top/src, the wheel in top/dist), and pip's
    output."""
    src = top / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in SOURCES:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, symlinks=True, ignore=ignore)
        else:
            shutil.copy2(path, src / name)
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet",
                          "--wheel-dir", str(top / "dist"), str(src)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    (whl,) = (top / "dist").glob("vehcan-*.whl")
    return whl, res.stdout + res.stderr
