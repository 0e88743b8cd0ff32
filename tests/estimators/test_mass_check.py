"""The mass against the journey's own data (`vehcan.estimators.mass_check`): a window that
contradicts what the journey has learnt is undone and holds the learning, honest data never
trip it, and a forged torque on the bus no longer moves the persisted mass."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sim_ecu.campaign.case import estimate
from vehcan.estimators.mass_check import MassCheck, MassCheckConfig

K = 570.0          # kg m, k = m R of the mid-size car
FS = 100.0
ACCEL_VAR = 0.05 ** 2


class Journey:
    """A stand-in regression: its state is a number; rollback records what it went back to."""

    def __init__(self):
        self.state, self.rolled_back = 0, []

    def snapshot(self):
        return self.state

    def rollback(self, snap):
        self.rolled_back.append(snap)
        self.state = snap


def _run(check, journey, gain, seconds, data_rel=0.005, t0=0.0):
    """Band-passed accelerations of a 0.5 Hz drive, the moments ``gain`` times k of them; returns
    the first time the check disagreed (NaN: never)."""
    first = math.nan
    for i in range(int(seconds * FS)):
        t = t0 + i / FS
        journey.state = round(t * FS)              # the sample the regression stands at
        phi = 1.5 * math.sin(2 * math.pi * 0.5 * t)
        learn = check.step(journey, phi if abs(phi) > 0.05 else None, gain * K * phi, K, data_rel)
        if check.disagreeing and math.isnan(first):
            first = t
        assert learn == (not check.disagreeing) or abs(phi) <= 0.05
    return first


def test_a_window_off_the_journey_by_30_percent_is_caught_undone_and_ends_when_data_agree():
    check, journey = MassCheck(FS, ACCEL_VAR), Journey()
    assert math.isnan(_run(check, journey, 1.0, 5.0))
    caught = _run(check, journey, 1.3, 2.0, t0=5.0)
    assert 5.0 < caught < 5.5 and check.disagreements == 1
    assert journey.rolled_back and journey.rolled_back[0] <= 500, \
        "rolled back to before the window that contradicted it (from 5 s)"
    assert check.disagreeing
    _run(check, journey, 1.0, 2.0, t0=7.0)
    assert not check.disagreeing and check.disagreements == 1


@pytest.mark.parametrize("gain", [0.95, 1.03, 1.08])
def test_honest_data_a_few_percent_off_never_trip_it(gain):
    """Brake balance, pitch, a radius: events disagree by a few per cent, not by the tolerance."""
    check = MassCheck(FS, ACCEL_VAR)
    _run(check, Journey(), 1.0, 3.0)
    assert math.isnan(_run(check, Journey(), gain, 5.0, t0=3.0))


def test_nothing_is_judged_before_the_journey_has_learnt_the_mass():
    check = MassCheck(FS, ACCEL_VAR)
    assert math.isnan(_run(check, Journey(), 1.5, 5.0, data_rel=0.05))


def test_a_bad_config_is_refused():
    with pytest.raises(Exception, match="window_s"):
        MassCheckConfig(window_s=0.0)


def _forged(result, faults):
    persisted = {}
    trace, valid, published = estimate(result, bus=True, faults=faults, persisted=persisted)
    return trace, valid, published, persisted


def test_a_forged_torque_no_longer_moves_the_persisted_mass(run_manoeuvre):
    """Torques 30 % high on the bus from 4 s of the dry slalom (E2E-valid): before, the mass went
    from 1891 to 2376 kg in 2 s, valid, and was saved; now it stays within 2 sigma, and the
    forces go out invalid once the contradiction is seen."""
    result = run_manoeuvre("slalom-dry", 0)
    _, valid, published, persisted = _forged(result, "scale:MotorTorques=1.3@4+11")
    before, after = persisted["before"], persisted["after"]
    assert abs(after["mass"] - before["mass"]) < 2.0 * before["std"]
    truth = float(result.columns["mass"][0])
    mass = published["mass"]
    ok = mass.valid & np.isfinite(mass.value)
    assert np.all(np.abs(mass.value[ok] - truth) <= 3.0 * mass.std[ok]), "no valid mass off by 3 sigma"
    assert valid["fx"][:400].all(axis=1)[100:].all(), "valid before the forging"
    assert not valid["fx"][500:].any(), "the forces rest on the lying torques: invalid within 1 s"


def test_a_truthful_drive_has_no_disagreement(run_manoeuvre):
    from vehcan.estimators.strategy import Strategy
    from sim_ecu.validate import sensor_samples

    for name in ("slalom-dry", "slalom-wet", "dlc-dry"):
        strategy = Strategy()
        for sample in sensor_samples(run_manoeuvre(name, 0)):
            strategy.step(sample, 0.01)
        assert strategy.mass.check.disagreements == 0, name


def test_a_mass_that_steps_faster_than_3_sigma_a_second_goes_out_invalid(run_manoeuvre):
    """Whatever pulls it (here: the regression's state moved 15 % at once), a valid mass never
    steps by more than 3 of its 1-sigmas within a second; the loads rest on it and go with it."""
    from vehcan.estimators.strategy import Strategy
    from sim_ecu.validate import sensor_samples

    strategy = Strategy()
    # (the journey's own check would undo such a step at once: off, to see the publication's rule)
    strategy.mass.check = MassCheck(FS, ACCEL_VAR, MassCheckConfig(rel_tolerance=100.0))
    flags = []
    for k, sample in enumerate(sensor_samples(run_manoeuvre("slalom-dry", 0))):
        if k == 500:
            before = strategy.mass.mass
            strategy.mass._rls.theta *= 1.15
            assert strategy.mass.mass - before > 3.0 * strategy.mass.std
        e = strategy.step(sample, 0.01)
        flags.append((e.mass_valid, any(e.fz_valid), e.mass, e.mass_std))
    assert all(f[0] for f in flags[300:500])
    assert not any(m or fz for m, fz, _, _ in flags[500:530]), "the step: invalid, the loads too"
    for k in range(500, 800):
        if flags[k][0]:
            assert abs(flags[k][2] - flags[k - 100][2]) <= 3.0 * max(flags[k][3], flags[k - 100][3])
    assert all(f[0] for f in flags[601:800]), "valid again once the step is a second old"
