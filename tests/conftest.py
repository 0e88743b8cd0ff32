from __future__ import annotations

import functools

import pytest

from sim_ecu.manoeuvres import get_manoeuvre
from sim_ecu.simulate import SimResult, simulate

WHEELS = ("FL", "FR", "RL", "RR")


@functools.lru_cache(maxsize=None)
def _run(name: str, seed: int) -> SimResult:
    return simulate(get_manoeuvre(name), seed=seed)


@pytest.fixture(scope="session")
def run_manoeuvre():
    """Simulate a named manoeuvre once per session (results are immutable arrays: don't modify)."""
    return _run


def _shifted(lines: list[str], seconds: float) -> list[str]:
    """candump -L lines with their timestamps moved by ``seconds`` (another drive later on)."""
    out = []
    for line in lines:
        stamp, rest = line.split(")", 1)
        out.append(f"({float(stamp[1:]) + seconds:.6f}){rest}")
    return out


@pytest.fixture(scope="session")
def shifted():
    """`_shifted`: build multi-drive logs from one drive's lines."""
    return _shifted
