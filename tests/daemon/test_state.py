"""Restarts lose nothing: the learned mass is saved atomically, survives SIGKILL mid-write and a
clean SIGTERM, and a bad file falls back to the nominal mass with a warning."""
from __future__ import annotations

import json
import logging
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import can
import pytest

from sim_ecu.ecu import sample_frames
from vehcan.can.codec import Codec
from vehcan.daemon.loop import Service
from vehcan.daemon.state import FILE_NAME, MassState, StateStore, check_directory
from vehcan.errors import VehcanError
from vehcan.estimators.strategy import Strategy

ROOT = Path(__file__).resolve().parents[2]
NOMINAL = Strategy().vehicle.mass_nominal


def _state(mass=1802.0, std=4.0, frozen=True, saved=None) -> MassState:
    return MassState(mass_kg=mass, std_kg=std, frozen=frozen, mass_nominal_kg=NOMINAL,
                     saved_unix_s=time.time() if saved is None else saved)


def test_save_load_round_trip_leaves_no_temp_files(tmp_path):
    store = StateStore(tmp_path / "state")
    assert store.load() is None                         # missing: nominal, no error
    assert store.save(_state(mass=1790.5))
    assert store.load() == _state(mass=1790.5, saved=store.load().saved_unix_s)
    assert store.save(_state(mass=1801.0)) and store.load().mass_kg == 1801.0
    assert sorted(p.name for p in (tmp_path / "state").iterdir()) == [FILE_NAME]


@pytest.mark.parametrize("content", ["", "{", "[]", '{"format": 99}', '{"format": 1, "mass_kg": 1}',
                                     '{"format": 1, "mass_kg": "x", "std_kg": 1, "frozen": true, '
                                     '"mass_nominal_kg": 1720, "saved_unix_s": 0}',
                                     '{"format": 1, "mass_kg": 1800, "std_kg": 1, "frozen": 1, '
                                     '"mass_nominal_kg": 1720, "saved_unix_s": 0}'])
def test_a_corrupt_file_is_ignored_with_a_warning(tmp_path, caplog, content):
    (tmp_path / FILE_NAME).write_text(content)
    with caplog.at_level(logging.WARNING, logger="vehcan"):
        loaded = StateStore(tmp_path).load()
    if loaded is not None:                              # parsed, but must then be implausible
        assert loaded.plausible(NOMINAL, 700.0, 300.0)
    else:
        assert "corrupt" in caplog.text


def test_implausible_states_are_refused():
    assert _state().plausible(NOMINAL, 700.0, 300.0) == ""
    assert "nominal" in MassState(mass_kg=1800.0, std_kg=4.0, frozen=True, mass_nominal_kg=1500.0,
                                  saved_unix_s=0.0).plausible(NOMINAL, 700.0, 300.0)
    assert "range" in _state(mass=NOMINAL + 900).plausible(NOMINAL, 700.0, 300.0)
    assert _state(mass=float("nan")).plausible(NOMINAL, 700.0, 300.0)
    assert _state(std=-1.0).plausible(NOMINAL, 700.0, 300.0)


def test_unwritable_state_directory_is_a_startup_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(VehcanError, match="state_directory"):
        check_directory(blocker / "sub")


def _service(tmp_path, wall_clock=time.time) -> tuple[Service, can.BusABC]:
    bus = can.Bus(interface="virtual", channel=f"state-{tmp_path.name}", receive_own_messages=False)
    return Service(bus, state_store=StateStore(tmp_path), wall_clock=wall_clock), bus


def test_a_restart_within_the_journey_carries_the_settled_mass_on(tmp_path):
    StateStore(tmp_path).save(_state(mass=1811.0, std=3.5, frozen=True))
    service, bus = _service(tmp_path)
    try:
        learned = service.strategy.learned_state()
        assert learned["mass"] == pytest.approx(1811.0) and learned["frozen"]
        assert learned["std"] == pytest.approx(3.5, rel=1e-6)
    finally:
        bus.shutdown()


def test_after_a_long_gap_the_saved_mass_is_only_the_prior(tmp_path):
    StateStore(tmp_path).save(_state(mass=1811.0, frozen=True, saved=time.time() - 3600.0))
    service, bus = _service(tmp_path)
    try:
        learned = service.strategy.learned_state()
        assert learned["mass"] == pytest.approx(1811.0) and not learned["frozen"]
        assert learned["std"] > 100.0                   # a fresh estimation starts from it
    finally:
        bus.shutdown()


def test_the_service_saves_once_the_mass_settles(tmp_path, run_manoeuvre):
    """A closed-loop dry slalom through the real tick: the file appears when the mass settles and
    holds the estimate the strategy publishes."""
    result = run_manoeuvre("slalom-dry", 0)
    codec = Codec()
    plant = can.Bus(interface="virtual", channel="state-save", receive_own_messages=False)
    dut = can.Bus(interface="virtual", channel="state-save", receive_own_messages=False)
    try:
        clock = [100.0]
        service = Service(dut, codec=codec, clock=lambda: clock[0], state_store=StateStore(tmp_path))
        settled_at = None
        for k in range(800):
            for frame_id, data in sample_frames(result, k, codec, truth=False):
                plant.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
            clock[0] += 0.01
            service.tick()
            if settled_at is None and service.strategy.mass.frozen:
                settled_at = k
        assert settled_at is not None, "the mass settles within 8 s of the slalom"
        saved = StateStore(tmp_path).load()
        assert saved is not None and saved.frozen
        assert saved.mass_kg == pytest.approx(service.strategy.mass.mass, abs=0.01)
    finally:
        plant.shutdown()
        dut.shutdown()


_WRITER = textwrap.dedent("""
    import itertools, sys, time
    from vehcan.daemon.state import MassState, StateStore
    store = StateStore(sys.argv[1])
    print("ready", flush=True)
    for k in itertools.count():
        store.save(MassState(mass_kg=1500.0 + k % 1000, std_kg=1.0 + k % 7, frozen=bool(k % 2),
                             mass_nominal_kg=1720.0, saved_unix_s=time.time()))
""")


def test_sigkill_during_writes_always_leaves_a_valid_file(tmp_path):
    """The daemon's writer saving as fast as it can, killed at random moments 25 times: after
    every kill the file is complete and valid (the next start would find it)."""
    rng = random.Random(7)
    seen = set()
    for _ in range(25):
        proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(tmp_path)], stdout=subprocess.PIPE,
                                text=True, cwd=ROOT)
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(rng.uniform(0.005, 0.05))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        state = StateStore(tmp_path).load()
        assert state is not None, "a valid file survives the kill"
        json.loads((tmp_path / FILE_NAME).read_text())
        seen.add(state.mass_kg)
    assert len(seen) > 5, "the kills landed at different points of the write sequence"
    leftovers = [p for p in tmp_path.iterdir() if p.name != FILE_NAME]
    assert all(p.name.startswith(".mass.") for p in leftovers)   # only orphaned temp files


def test_sigterm_stops_the_daemon_within_a_second_with_state_saved(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "vehcan.cli", "run", "--interface", "virtual",
                             "--channel", "sigterm", "--state-dir", str(tmp_path)],
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        deadline = time.monotonic() + 30.0
        for line in proc.stderr:
            if "vehcan running" in line or time.monotonic() > deadline:
                break
        assert proc.poll() is None, "the daemon is running"
        time.sleep(0.3)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(timeout=5.0)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert rc == 0
    assert took < 1.0, f"shutdown took {took:.2f} s"
    saved = StateStore(tmp_path).load()
    assert saved is not None and saved.mass_kg == pytest.approx(NOMINAL)
    assert os.stat(tmp_path / FILE_NAME).st_size > 0
