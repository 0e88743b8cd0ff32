"""IMU offsets learnt where observable (`vehcan.estimators.imu_bias`)."""
import math

import numpy as np
import pytest

from vehcan.errors import VehcanError
from vehcan.estimators.imu_bias import ImuBias, ImuBiasConfig

G = 9.81
GYRO_VAR, ACCEL_VAR = 0.01, 0.0003475
R_DYN, TRACK = 0.3043, 1.55


def _bias(**config):
    return ImuBias(track_rear=TRACK, wheel_radius=R_DYN, gyro_var=GYRO_VAR, accel_var=ACCEL_VAR,
                   wheel_speed_var=1e-4, gravity=G, config=ImuBiasConfig(**config))


def _drive(est, seconds, *, gyro_bias=(0.0, 0.0, 0.0), az_bias=0.0, speed=0.0, yaw_rate=0.0,
           roll=0.0, pitch=0.0, seed=0, fx=(0.0,) * 4):
    rng = np.random.default_rng(seed)
    omega_mean = speed / R_DYN
    half = yaw_rate * TRACK / 2 / R_DYN
    omega = (omega_mean - half, omega_mean + half, omega_mean - half, omega_mean + half)
    # the body rates a gyro sees for constant roll / pitch angles while yawing (Euler kinematics)
    p_true = -yaw_rate * math.tan(pitch)
    q_true = yaw_rate * math.sin(roll) / math.cos(roll)
    for _ in range(int(seconds / 0.01)):
        noise = rng.normal(0.0, math.sqrt(GYRO_VAR), 3)
        gyro = (p_true + gyro_bias[0] + noise[0], q_true + gyro_bias[1] + noise[1],
                yaw_rate + gyro_bias[2] + noise[2])
        az = G + az_bias + rng.normal(0.0, math.sqrt(ACCEL_VAR)) - est.accel_z.value
        est.step(gyro, True, roll, pitch, az, True, omega, (True,) * 4, fx, (True,) * 4,
                 (4000.0,) * 4, 0.0, speed, 0.01)


def test_at_a_standstill_every_gyro_offset_is_learnt():
    est = _bias()
    bias = (0.008, -0.006, 0.012)
    _drive(est, 20.0, gyro_bias=bias)
    prior = ImuBiasConfig().gyro_bias_std
    for name, true in zip(("roll_rate", "pitch_rate", "yaw_rate"), bias):
        value, std = est.estimates()[name]
        assert abs(value - true) <= 2 * std, name
        # roll and pitch keep the bound of an angle excursion over the 20 s; yaw has none at rest
        assert std < (0.5 if name == "yaw_rate" else 0.7) * prior, name


def test_rolling_slowly_the_rear_wheels_give_the_yaw_offset():
    """At 4 m/s a 0.2 % left/right radius mismatch reads as 0.005 rad/s: the offset is learnt
    to about that; at 20 m/s (0.026 rad/s) the wheels say less than the data sheet's prior."""
    est = _bias()
    _drive(est, 60.0, gyro_bias=(0.0, 0.0, 0.01), speed=4.0)
    value, std = est.estimates()["yaw_rate"]
    assert abs(value - 0.01) <= 2 * std and std < 0.006
    # turning gently: the wheel-speed yaw rate follows the turn, the offset stays
    _drive(est, 20.0, gyro_bias=(0.0, 0.0, 0.01), speed=4.0, yaw_rate=0.3, seed=1)
    value2, std2 = est.estimates()["yaw_rate"]
    assert abs(value2 - 0.01) <= 2 * std2
    fast = _bias()
    _drive(fast, 60.0, gyro_bias=(0.0, 0.0, 0.01), speed=20.0)
    assert fast.estimates()["yaw_rate"][1] > 0.8 * ImuBiasConfig().gyro_bias_std


def test_driven_rear_wheels_teach_nothing_about_yaw():
    est = _bias()
    _drive(est, 30.0, gyro_bias=(0.0, 0.0, 0.01), speed=15.0, fx=(0.0, 0.0, 1500.0, 1500.0))
    value, std = est.estimates()["yaw_rate"]
    assert value == 0.0 and std == ImuBiasConfig().gyro_bias_std


def test_the_roll_of_a_long_turn_is_not_read_as_a_pitch_gyro_offset():
    """In a turn with roll phi the pitch gyro reads r sin(phi) / cos(phi) with no offset at all:
    without the kinematic term that is 0.5 x 0.05 = 0.025 rad/s of 'offset'."""
    est = _bias()
    _drive(est, 60.0, speed=20.0, yaw_rate=0.5, roll=0.05, pitch=-0.01)
    for name in ("roll_rate", "pitch_rate"):
        value, std = est.estimates()[name]
        assert abs(value) <= 2 * std and abs(value) < 0.003, name


def test_the_vertical_offset_is_learnt_and_taken_off():
    est = _bias()
    _drive(est, 10.0, az_bias=0.3, speed=20.0)
    value, std = est.estimates()["accel_z"]
    assert abs(value - 0.3) <= 2 * std and std <= 0.035
    accel, gyro = est.correct((0.5, -0.2, G + 0.3), (0.0, 0.0, 0.0))
    assert accel[:2] == (0.5, -0.2) and accel[2] == pytest.approx(G, abs=2 * std)


def test_bad_readings_never_reach_the_offsets():
    est = _bias()
    _drive(est, 5.0, gyro_bias=(0.01, 0.01, 0.01), az_bias=0.2)
    before = est.estimates()
    nan = math.nan
    for gyro, ok, az in (((nan, 0.0, 0.0), True, G), ((0.0, 0.0, math.inf), True, G),
                         ((5.0, 5.0, 5.0), False, nan), ((0.0, 0.0, 0.0), True, nan)):
        est.step(gyro, ok, 0.0, 0.0, az, True, (0.0,) * 4, (True,) * 4, (0.0,) * 4,
                 (True,) * 4, (4000.0,) * 4, 0.0, 0.0, 0.01)
        est.step(gyro, ok, nan, nan, az, False, (nan,) * 4, (False,) * 4, (nan,) * 4,
                 (False,) * 4, (nan,) * 4, nan, nan, 0.01)
    after = est.estimates()
    for name, (value, std) in after.items():
        assert math.isfinite(value) and math.isfinite(std), name
        assert abs(value - before[name][0]) < 1e-3, name


def test_disabled_it_changes_nothing():
    est = _bias(enabled=False)
    _drive(est, 5.0, gyro_bias=(0.01, 0.01, 0.01), az_bias=0.3)
    accel, gyro = (0.1, 0.2, 9.9), (0.01, 0.02, 0.03)
    assert est.correct(accel, gyro) == (accel, gyro)
    assert all(v == 0.0 for v, _ in est.estimates().values())


@pytest.mark.parametrize("field, value", [("window_s", 0.0), ("gyro_bias_std", -1.0),
                                          ("enabled", 1), ("max_ay", math.nan)])
def test_a_bad_setting_is_named(field, value):
    with pytest.raises(VehcanError, match=field):
        ImuBiasConfig(**{field: value})


def test_on_the_plant_an_a_z_offset_no_longer_scales_every_load():
    """The paper's lane change with a 0.3 m/s^2 a_z offset: unlearnt, it scaled every load by
    1 + 0.3 / g (worst-wheel Fz NRMS 2.1 % against 1.2 % without it); learnt, it costs nothing."""
    from sim_ecu.campaign import case as C

    rows = {}
    for label, params in (("clean", {}), ("offset", {"accel_bias_z": 0.3})):
        c = C.build_case(label="t", family="paper-dlc-dry", params=params, seed=0, bus=False,
                         config_text=None)
        rows[label] = C.run_case(c)
        assert rows[label]["error"] == ""
    worst = {k: max(r[f"nrms_Fz_{w}"] for w in ("FL", "FR", "RL", "RR")) for k, r in rows.items()}
    assert worst["offset"] <= worst["clean"] * 1.1 + 0.05
    assert abs(rows["offset"]["mass_error_percent"]) < 0.2
