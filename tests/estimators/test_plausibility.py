"""Issue 11 item 6: in-range but impossible inputs never come out as valid estimates, and the
filters re-initialise from the data when clean data returns instead of latching."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim_ecu.validate import sensor_samples
from vehcan.estimators.plausibility import InputPlausibility, PlausibilityConfig
from vehcan.estimators.strategy import Strategy

R_DYN = Strategy().vehicle.wheel_radius_dynamic
START, END = 600, 700                      # 6-7 s of the DLC: the first lane change


def _max(s):
    """Every sensor signal at its DBC maximum."""
    return dataclasses.replace(s, torque=np.full(4, 1000.0), omega=np.full(4, 300.0),
                               steer_wheel_angle=16.0, accel=np.full(3, 40.0), gyro=np.full(3, 16.0))


def _fast_wheels(s):
    """Wheels at 300 km/h while the accelerometer says the car does not accelerate."""
    return dataclasses.replace(s, omega=np.full(4, 83.33 / R_DYN),
                               accel=np.array([0.0, s.accel[1], s.accel[2]]))


def _upside_down(s):
    return dataclasses.replace(s, accel=np.array([s.accel[0], s.accel[1], -9.81]))


@pytest.fixture(scope="module")
def dlc(run_manoeuvre):
    samples = list(sensor_samples(run_manoeuvre("dlc-dry", 0)))
    strategy = Strategy()
    return samples, [strategy.step(s, 0.01) for s in samples]


_TOLERANCE = {"fx": 300.0, "fy": 800.0, "fz": 500.0, "slip": 0.03}


@pytest.mark.parametrize("fault, implausible", [(_max, {"omega_front", "omega_rear", "accel",
                                                        "gyro", "steer"}),
                                                (_fast_wheels, {"omega_front", "omega_rear"}),
                                                (_upside_down, {"accel"})])
def test_impossible_inputs_never_give_valid_wrong_estimates(dlc, fault, implausible):
    """During the second of impossible data and after it, every estimate published as valid
    agrees with the fault-free run; within 0.3 s of clean data every output is valid again."""
    samples, ref = dlc
    strategy = Strategy()
    seen = set()
    for k, s in enumerate(samples):
        e = strategy.step(fault(s) if START <= k < END else s, 0.01)
        if START <= k < END:
            seen |= strategy.implausible
        r = ref[k]
        for name, tol in _TOLERANCE.items():
            ok = getattr(e, f"{name}_valid")
            assert np.all(np.abs(getattr(e, name) - getattr(r, name))[ok] <= tol), (k, name)
        for name, tol in (("vx", 0.5), ("vx_baseline", 0.5), ("mass", 10.0)):
            if getattr(e, f"{name}_valid"):
                assert abs(getattr(e, name) - getattr(r, name)) <= tol, (k, name)
        if k == END + 30:
            for name in ("fx", "fy", "fz", "slip"):
                assert getattr(e, f"{name}_valid").all() == getattr(r, f"{name}_valid").all(), name
            assert e.vx_valid and e.mass_valid and e.roll_valid and e.pitch_valid
    assert seen == implausible
    assert strategy.implausible == frozenset()


def test_a_car_that_drives_normally_is_plausible_throughout(run_manoeuvre):
    """No false alarm on the paper's three manoeuvres (braking, lane changes, slalom on wet)."""
    for name in ("slalom-dry", "slalom-wet", "dlc-dry", "accel-brake", "step-steer"):
        strategy = Strategy()
        for s in sensor_samples(run_manoeuvre(name, 1)):
            strategy.step(s, 0.01)
            assert not strategy.implausible, name
        assert sum(strategy.plausibility.implausible.values()) == 0


def _checker(**cfg):
    return InputPlausibility(wheel_radius=0.3, wheel_inertia=1.0, loaded_radius=0.3,
                             steering_ratio=15.0, max_mass=2420.0,
                             config=PlausibilityConfig(**cfg))


def _step(chk, omega=(50.0,) * 4, torque=(0.0,) * 4, steer=0.0, accel=(0.0, 0.0, 9.81),
          gyro=(0.0, 0.0, 0.0), dt=0.01):
    return chk.step(list(omega), list(torque), (True,) * 4, (True,) * 4, steer, True, list(accel),
                    True, list(gyro), True, dt)


def test_single_readings_beyond_a_road_car_are_implausible():
    chk = _checker()
    assert _step(chk) == ((True,) * 4, True, True, True, True)
    assert _step(chk, accel=(25.0, 0.0, 9.81))[2] is False
    assert _step(chk, gyro=(0.0, 0.0, 5.0))[3] is False
    assert _step(chk, steer=12.0)[1] is False                    # > 15 * 0.75 rad
    assert _step(chk, omega=(50.0, 50.0, 50.0, 300.0))[0] == (True, True, True, False)


def test_gravity_must_show_on_a_z_and_recovers_at_once():
    chk = _checker()
    for _ in range(50):
        assert _step(chk)[2]
    assert not _step(chk, accel=(0.0, 0.0, -9.81))[2]         # upside down: at once
    for _ in range(100):                                      # a constant offset: after the low-pass
        ok = _step(chk, accel=(0.0, 0.0, 3.0))[2]
    assert not ok
    flags = [_step(chk)[2] for _ in range(60)]
    assert flags[-1] and flags.index(True) < 40               # back within the filter's settling


def test_a_wheel_speed_jump_no_torque_can_make_is_implausible():
    chk = _checker()
    for _ in range(10):
        _step(chk)
    # 50 -> 150 rad/s in 10 ms needs 10 kN m on a 1 kg m^2 wheel: no tyre gives that
    wheels = _step(chk, omega=(150.0, 50.0, 50.0, 50.0))[0]
    assert wheels == (False, True, True, True)
    # a real spin-up under a big torque passes: +5 rad/s in 10 ms with 900 N m
    wheels = _step(chk, omega=(55.0, 50.0, 50.0, 50.0), torque=(900.0, 0.0, 0.0, 0.0))[0]
    assert wheels == (True, True, True, True)


def test_wheel_speeds_that_contradict_the_accelerometer_and_the_resync():
    chk = _checker(speed_resync_s=2.0)
    for _ in range(100):
        assert _step(chk)[4]
    # every wheel ramps up by 20 m/s^2 while a_x says 0: the wheels do not describe the car
    agree = []
    for k in range(100):
        w = 50.0 + (k + 1) * 0.01 * 20.0 / 0.3
        agree.append(_step(chk, omega=(w,) * 4)[4])
    assert agree[5] and not agree[-1]
    # held at the new speed: disagreement until the resync, then the reference follows the wheels
    w_end = 50.0 + 100 * 0.01 * 20.0 / 0.3
    flags = [_step(chk, omega=(w_end,) * 4)[4] for _ in range(300)]
    assert not flags[0] and flags[-1]


def test_wheels_lost_while_accelerating_are_trusted_again_when_they_return():
    """Both wheel-speed messages lost for 3 s while the car accelerates at 2 m/s^2 used to leave
    the reference speed behind, and the wheels flagged for the rest of the drive."""
    chk = _checker()
    v, r = 10.0, 0.3
    for _ in range(100):
        assert _step(chk, omega=(v / r,) * 4, accel=(0.0, 0.0, 9.81))[4]
    for _ in range(300):                                     # 3 s without any wheel speed
        v += 2.0 * 0.01
        chk.step([math.nan] * 4, [0.0] * 4, (True,) * 4, (False,) * 4, 0.0, True,
                 [2.0, 0.0, 9.81], True, [0.0, 0.0, 0.0], True, 0.01)
    flags = []
    for _ in range(200):
        v += 2.0 * 0.01
        flags.append(_step(chk, omega=(v / r,) * 4, accel=(2.0, 0.0, 9.81))[4])
    assert all(flags[10:]), flags.index(False)


def test_a_disagreement_ends_in_agreement_not_in_a_latch():
    """The tolerance widens through a disagreement; one agreeing sample used to reset it (and
    the resync timer), so wheels a little beyond the tolerance flickered bad one sample in two
    for the rest of the drive. Now the agreement must last ``speed_agree_s`` to end it."""
    chk = _checker()
    v = 10.0
    for _ in range(100):
        _step(chk, omega=(v / 0.3,) * 4)
    # the wheels 4.2 m/s faster at once (a jump a tyre can make), a_x says 0: beyond the
    # tolerance (3.6 m/s at this speed) until the disagreement has widened it
    flags = [_step(chk, omega=((v + 4.2) / 0.3,) * 4)[4] for _ in range(500)]
    assert not flags[0]
    # settled within 1.5 s and for good (before: bad in 243 of the last 300 samples)
    assert all(flags[150:]), [i for i, f in enumerate(flags) if not f][-5:]


def test_a_standing_car_feels_gravity_only_so_power_on_frames_are_implausible():
    """A Kona EV's ESP12 power-on frames: +-10.23 m/s^2 and +-40.95 deg/s while parked."""
    chk = _checker()
    for _ in range(50):
        assert _step(chk, omega=(0.0,) * 4)[2:4] == (True, True)
    assert _step(chk, omega=(0.0,) * 4, accel=(0.0, 3.0, 9.3))[2]        # parked on a 18 deg bank
    assert not _step(chk, omega=(0.0,) * 4, accel=(10.23, -10.23, 9.81))[2]
    flags = [_step(chk, omega=(0.0,) * 4, gyro=(0.0, 0.0, 0.715))[3] for _ in range(30)]
    assert not flags[-1] and all(flags[:5])      # low-passed: noise at rest is no alarm
    # four wheels locked at speed are not a standstill: the reference still moves
    chk = _checker()
    for _ in range(100):
        _step(chk)                                            # 15 m/s
    for _ in range(50):
        assert _step(chk, omega=(0.0,) * 4, accel=(-8.0, 0.0, 9.81))[2]


def test_one_plausible_wheel_is_checked_as_four_are():
    """Random in-range wheel speeds: one of them now and then passes the wheel-dynamics check;
    alone, it used to go unchecked against a_x and became V_x (valid at -45 m/s)."""
    chk = _checker()
    for _ in range(100):
        assert _step(chk)[4]                                   # 15 m/s, a_x 0
    wheels, _, _, _, agree = _step(chk, omega=(500.0, 500.0, 500.0, 20.0))
    assert wheels == (False, False, False, True) and not agree


def test_wheels_that_contradict_a_vanishing_accelerometer_stay_unbelieved():
    """Every sensor frame zeroed at once (E2E-valid): the wheels read 0 at 15 m/s and a_z fails
    its gravity check a few samples later; the reference used to take the wheels' 0 from then."""
    chk = _checker(speed_resync_s=2.0)
    for _ in range(100):
        _step(chk)
    flags = []
    for _ in range(150):                                   # 1.5 s: wheels 0, a_z 0 (gravity fails)
        wheels, _, accel_ok, _, agree = _step(chk, omega=(0.0,) * 4, accel=(0.0, 0.0, 0.0))
        flags.append(agree)
    assert not accel_ok and not any(flags)
    flags = [_step(chk, omega=(0.0,) * 4, accel=(0.0, 0.0, 0.0))[4] for _ in range(100)]
    assert flags[-1], "after the resync time the wheels are all there is"


def test_a_frozen_imu_on_a_moving_car_is_implausible_but_a_steady_drive_is_not():
    chk = _checker()
    for _ in range(100):
        _step(chk)
    # a slalom's yaw rate moves u r by 6 m/s^2 while the accelerometer repeats one frame
    flags = []
    for k in range(60):
        r = 0.4 * math.sin(2 * math.pi * 0.5 * k * 0.01)
        flags.append(_step(chk, accel=(0.1, 1.0, 9.8), gyro=(0.0, 0.0, r))[2])
    assert all(flags[:15]) and not any(flags[25:]), "frozen within 0.2 s of the witness moving"
    assert _step(chk, accel=(0.1, 1.01, 9.8), gyro=(0.0, 0.0, 0.1))[2], "readings that change: back"
    # a straight steady drive on a coarse bus: the same codes for 5 s, nothing moves to tell
    chk = _checker()
    flags = [_step(chk, accel=(0.0, 0.0, 9.81), gyro=(0.0, 0.0, 0.0))[2:4] for _ in range(500)]
    assert all(a and g for a, g in flags)


def test_a_steering_wheel_turns_no_faster_than_a_robot_can_turn_it():
    """Random in-range angles (E2E-valid) jump by radians between frames; the fastest step steer
    of the vocabulary turns the wheel at 22 rad/s, which passes."""
    chk = _checker()
    _step(chk, steer=0.0)
    flags = [_step(chk, steer=0.22 * (k + 1))[1] for k in range(20)]          # 22 rad/s
    assert all(flags)
    assert not _step(chk, steer=-3.0)[1]                                       # 7.4 rad in 10 ms
    assert _step(chk, steer=4.4)[1], "the last plausible angle is the reference, not the lie"
