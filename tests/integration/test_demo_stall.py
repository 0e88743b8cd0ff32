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

STALL_S = 0.4
AT_SAMPLE = 500                 # 5 s into the 15 s slalom: it is under way


def _cells(row: dict) -> dict[str, float]:
    out = {f"{q}_{w}": v for q, wheels in row["nrms_percent"].items() if isinstance(wheels, dict)
           for w, v in wheels.items()}
    out["Vx"] = row["nrms_percent"]["Vx"]
    out["mass"] = row["mass_error_percent"]
    out["scored"] = row["timing"]["samples_scored"]
    return out


def _run(tmp_path, name: str) -> dict:
    """The whole demo, as `make demo` plays it (a shorter run's NRMS is normalised by a smaller
    peak force, which makes the samples a stall leaves unscored weigh more)."""
    return _cells(demo.run_demo("slalom-dry", tmp_path / name, live=False))


@pytest.fixture(scope="module")
def unstalled(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("demo"), "plain")


def _assert_close(stalled: dict, unstalled: dict) -> None:
    # the stall happened: the service caught up on its backlog in a few ticks, each publishing
    # (so the recorder scoring) only its newest sample
    assert stalled["scored"] <= unstalled["scored"] - 20, (stalled["scored"], unstalled["scored"])
    far = {k: (round(stalled[k], 2), round(unstalled[k], 2)) for k in unstalled
           if k != "scored" and not abs(stalled[k] - unstalled[k]) <= 0.2}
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
