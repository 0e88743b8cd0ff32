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


@pytest.fixture(scope="module")
def learned(run_manoeuvre):
    """A strategy's learned state after 8 s of the dry slalom (the drive has taught the mass all it
    can; with the spec sheet's radius tolerance it is not published as converged)."""
    from sim_ecu.validate import sensor_samples

    strategy = Strategy()
    for k, sample in enumerate(sensor_samples(run_manoeuvre("slalom-dry", 0))):
        strategy.step(sample, 0.01)
        if k == 800:
            break
    state = strategy.learned_state()
    assert state["learnt"] and not state["converged"]
    return state


def _state(learned, saved=None, **changes) -> MassState:
    values = {"mass_kg": learned["mass"], "std_kg": learned["std"], "estimator": learned["estimator"],
              "mass_nominal_kg": NOMINAL, "saved_unix_s": time.time() if saved is None else saved}
    values.update(changes)
    return MassState(**values)


def test_save_load_round_trip_leaves_no_temp_files(tmp_path, learned):
    store = StateStore(tmp_path / "state")
    assert store.load() is None                         # missing: nominal, no error
    assert store.save(_state(learned, mass_kg=1790.5))
    assert store.load() == _state(learned, mass_kg=1790.5, saved=store.load().saved_unix_s)
    assert store.save(_state(learned, mass_kg=1801.0)) and store.load().mass_kg == 1801.0
    assert sorted(p.name for p in (tmp_path / "state").iterdir()) == [FILE_NAME]


@pytest.mark.parametrize("content", ["", "{", "[]", '{"format": 99}', '{"format": 1, "mass_kg": 1}',
                                     ('{"format": 1, "mass_kg": "x", "std_kg": 1, "estimator": {}, '
                                      '"mass_nominal_kg": 1720, "saved_unix_s": 0}'),
                                     ('{"format": 1, "mass_kg": 1800, "std_kg": 1, "estimator": [1], '
                                      '"mass_nominal_kg": 1720, "saved_unix_s": 0}')])
def test_a_corrupt_file_is_ignored_with_a_warning(tmp_path, caplog, content):
    (tmp_path / FILE_NAME).write_text(content)
    with caplog.at_level(logging.WARNING, logger="vehcan"):
        loaded = StateStore(tmp_path).load()
    if loaded is not None:                              # parsed, but must then be implausible
        assert loaded.plausible(NOMINAL, 700.0, 300.0)
    else:
        assert "corrupt" in caplog.text


def test_implausible_states_are_refused(learned):
    assert _state(learned).plausible(NOMINAL, 700.0, 300.0) == ""
    assert "nominal" in _state(learned, mass_nominal_kg=1500.0).plausible(NOMINAL, 700.0, 300.0)
    assert "range" in _state(learned, mass_kg=NOMINAL + 900).plausible(NOMINAL, 700.0, 300.0)
    assert _state(learned, mass_kg=float("nan")).plausible(NOMINAL, 700.0, 300.0)
    assert _state(learned, std_kg=-1.0).plausible(NOMINAL, 700.0, 300.0)
    bad = dict(learned["estimator"], theta=float("inf"))
    assert "finite" in _state(learned, estimator=bad).plausible(NOMINAL, 700.0, 300.0)


def test_a_state_the_estimator_rejects_falls_back_to_nominal(tmp_path, learned, caplog):
    bad = dict(learned["estimator"], prior_kg=NOMINAL + 5000.0)      # finite, but out of range
    StateStore(tmp_path).save(_state(learned, estimator=bad))
    with caplog.at_level(logging.WARNING, logger="vehcan"):
        service, bus = _service(tmp_path)
    try:
        assert "ignoring saved state" in caplog.text
        assert service.strategy.learned_state()["mass"] == pytest.approx(NOMINAL)
    finally:
        bus.shutdown()


def test_unwritable_state_directory_is_a_startup_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(VehcanError, match="state_directory"):
        check_directory(blocker / "sub")


def _service(tmp_path, wall_clock=time.time) -> tuple[Service, can.BusABC]:
    bus = can.Bus(interface="virtual", channel=f"state-{tmp_path.name}", receive_own_messages=False)
    return Service(bus, state_store=StateStore(tmp_path), wall_clock=wall_clock), bus


def test_a_restart_within_the_journey_re_estimates_from_the_saved_mass(tmp_path, learned):
    """The saved mass is kept, as the prior of a fresh estimation at least ``restore_std`` wide
    (so that a wrong saved value cannot be locked in); it is not converged until confirmed."""
    StateStore(tmp_path).save(_state(learned))
    service, bus = _service(tmp_path)
    try:
        now = service.strategy.learned_state()
        assert now["mass"] == pytest.approx(learned["mass"], abs=1e-9)
        assert now["std"] == pytest.approx(max(learned["std"],
                                               service.strategy.mass.config.restore_std))
        assert not now["converged"] and not now["learnt"]
    finally:
        bus.shutdown()


def test_after_a_long_gap_the_saved_mass_is_only_the_prior(tmp_path, learned):
    StateStore(tmp_path).save(_state(learned, saved=time.time() - 3600.0))
    service, bus = _service(tmp_path)
    try:
        now = service.strategy.learned_state()
        assert now["mass"] == pytest.approx(learned["mass"], abs=1e-6)
        assert not now["converged"] and now["std"] > 100.0   # a fresh estimation starts from it
    finally:
        bus.shutdown()


def test_the_service_saves_once_the_mass_is_learnt(tmp_path, run_manoeuvre):
    """A closed-loop dry slalom through the real tick: the file appears when the drive has taught
    the mass all it can (`MassEstimator.learnt`) and holds the estimate the strategy publishes."""
    result = run_manoeuvre("slalom-dry", 0)
    codec = Codec()
    plant = can.Bus(interface="virtual", channel="state-save", receive_own_messages=False)
    dut = can.Bus(interface="virtual", channel="state-save", receive_own_messages=False)
    try:
        clock = [100.0]
        service = Service(dut, codec=codec, clock=lambda: clock[0], state_store=StateStore(tmp_path))
        converged_at = None
        for k in range(400):
            for frame_id, data in sample_frames(result, k, codec, truth=False):
                plant.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
            clock[0] += 0.01
            service.tick()
            if converged_at is None and service.strategy.mass.learnt()[1]:
                converged_at = k
                saved = StateStore(tmp_path).load()
                assert saved is not None, "saved once learnt"
                assert saved.mass_kg == pytest.approx(service.strategy.mass.mass, abs=1e-9)
        assert converged_at is not None, "the mass is learnt within 4 s of the slalom"
        assert service.save_state()
        assert StateStore(tmp_path).load().mass_kg == pytest.approx(service.strategy.mass.mass)
    finally:
        plant.shutdown()
        dut.shutdown()


_WRITER = textwrap.dedent("""
    import itertools, sys, time
    from vehcan.daemon.state import MassState, StateStore
    store = StateStore(sys.argv[1])
    for k in itertools.count():
        ok = store.save(MassState(mass_kg=1500.0 + k % 1000, std_kg=1.0 + k % 7,
                                  estimator={"prior_kg": 1720.0, "theta": float(k)},
                                  mass_nominal_kg=1720.0, saved_unix_s=time.time()))
        print(f"saved {k}" if ok else "failed", flush=True)
""")


def test_sigkill_during_writes_always_leaves_a_valid_file(tmp_path):
    """The daemon's writer saving as fast as it can, SIGKILLed 25 times, each time as soon as it
    has reported a number of completed saves drawn at random (not after a random sleep: how many
    saves fit in a sleep depends on the machine's speed and load, and under load every kill
    landed within the first few saves). After every kill the file is complete and valid (the
    next start would find it), and it holds the last save reported complete or a newer one (the
    writer goes on saving until the signal lands, so the kill falls at a random point of a later
    write)."""
    rng = random.Random(7)
    seen = set()
    for target in rng.sample(range(1, 120), 25):
        completed = 0
        proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(tmp_path)], stdout=subprocess.PIPE,
                                text=True, cwd=ROOT)
        try:
            for completed, line in enumerate(proc.stdout, start=1):
                assert line.startswith("saved "), line
                if completed == target:
                    break
            proc.send_signal(signal.SIGKILL)
        finally:
            proc.kill()
            proc.wait()
            proc.stdout.close()
        assert completed == target, f"the writer died after {completed} saves"
        state = StateStore(tmp_path).load()
        assert state is not None, "a valid file survives the kill"
        json.loads((tmp_path / FILE_NAME).read_text())
        assert state.estimator["theta"] >= target - 1, "a save reported complete was lost"
        seen.add(state.estimator["theta"])
    # the file's contents follow the kill points: with no lag they are the 25 distinct targets
    assert len(seen) > 5, "the kills landed at different points of the write sequence"
    leftovers = [p for p in tmp_path.iterdir() if p.name != FILE_NAME]
    assert all(p.name.startswith(".mass.") for p in leftovers)   # only orphaned temp files


def test_sigterm_stops_the_daemon_with_exit_0_and_state_saved(tmp_path):
    """SIGTERM: exit status 0 and the learned mass saved. The time bound is there only to tell a
    hang (the loop never seeing the stop) from a slow machine: the shutdown itself is one tick and
    one save (a few ms), but this VM stalls for tens of ms at times and for longer under load, so
    the former 1 s bound could fail without a bug. In production systemd enforces the unit's
    TimeoutStopSec=3s."""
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
        rc = proc.wait(timeout=30.0)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert rc == 0
    assert took < 5.0, f"shutdown took {took:.2f} s: the daemon hangs on SIGTERM"
    saved = StateStore(tmp_path).load()
    assert saved is not None and saved.mass_kg == pytest.approx(NOMINAL)
    assert os.stat(tmp_path / FILE_NAME).st_size > 0
