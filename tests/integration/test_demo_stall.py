"""The demo's headline survives a stall: a 0.4 s pause of the plant's thread (its missed samples
then go out in one late burst) or of the service's must score within 0.2 NRMS points of an
unstalled run. Before the fix, a pause like the one a cold first run gets from the garbage
collector (~0.36 s) left the service numbering every later sample 32 ahead, and the demo
printed Fx NRMS 47-57 % for 1.5."""
from __future__ import annotations

import time

import pytest

from sim_ecu import demo
from sim_ecu.player import Player
from vehcan.daemon.loop import Service

DURATION_S = 10.0
STALL_S = 0.4
AT_SAMPLE = 500                 # 5 s in: the slalom is under way


def _cells(row: dict) -> dict[str, float]:
    out = {f"{q}_{w}": v for q, wheels in row["nrms_percent"].items() if isinstance(wheels, dict)
           for w, v in wheels.items()}
    out["Vx"] = row["nrms_percent"]["Vx"]
    out["mass"] = row["mass_error_percent"]
    return out


def _run(tmp_path, name: str) -> dict:
    return _cells(demo.run_demo("slalom-dry", tmp_path / name, live=False, duration_s=DURATION_S))


@pytest.fixture(scope="module")
def unstalled(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("demo"), "plain")


def _assert_close(stalled: dict, unstalled: dict) -> None:
    far = {k: (round(stalled[k], 2), round(unstalled[k], 2)) for k in unstalled
           if not abs(stalled[k] - unstalled[k]) <= 0.2}
    assert not far, f"stalled vs unstalled NRMS beyond 0.2 points: {far}"


def test_a_plant_stall_and_its_burst_leave_the_score(tmp_path, monkeypatch, unstalled):
    original = Player.bus_frames

    def stalling(self, k):
        if k == AT_SAMPLE and not getattr(self, "_stalled", False):
            self._stalled = True
            time.sleep(STALL_S)
        return original(self, k)

    monkeypatch.setattr(Player, "bus_frames", stalling)
    _assert_close(_run(tmp_path, "plant"), unstalled)


def test_a_service_stall_leaves_the_score(tmp_path, monkeypatch, unstalled):
    original = Service.tick

    def stalling(self):
        if self.ticks == AT_SAMPLE and not getattr(self, "_stalled", False):
            self._stalled = True
            time.sleep(STALL_S)
        return original(self)

    monkeypatch.setattr(Service, "tick", stalling)
    _assert_close(_run(tmp_path, "service"), unstalled)
