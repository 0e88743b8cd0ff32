"""The estimator's typed boundary: what comes in from the bus and what goes out.

Arrays of per-wheel values are (4,) float64, order FL FR RL RR. SI units throughout.
"""
from __future__ import annotations

import math

from dataclasses import dataclass, field

import numpy as np


def _wheels(value: float = np.nan) -> np.ndarray:
    return np.full(4, value)


@dataclass(frozen=True, kw_only=True)
class SensorSample:
    """One 100 Hz sample of the sensors the paper's strategy uses (its Table 1).

    A signal whose ``*_valid`` flag is False (timed out, failed its CRC, implausible) must not be used;
    its value may be anything, NaN included.
    """

    t: float                          # s, sample time
    torque: np.ndarray                # (4,) N m, motor torque, + drives forward
    omega: np.ndarray                 # (4,) rad/s, wheel spin
    steer_wheel_angle: float          # rad, + turns left
    accel: np.ndarray                 # (3,) m/s^2, specific force a_x, a_y, a_z (a_z = +g at rest)
    gyro: np.ndarray                  # (3,) rad/s, roll, pitch, yaw rate (body axes)
    torque_valid: np.ndarray = field(default_factory=lambda: np.ones(4, bool))
    omega_valid: np.ndarray = field(default_factory=lambda: np.ones(4, bool))
    steer_valid: bool = True
    accel_valid: bool = True
    gyro_valid: bool = True
    #: (4,) N m: the friction brakes' part of ``torque`` at the spec's brake gain, signed as it
    #: opposes the rotation (+ while rolling forward; a drivetrain with brakes known as a
    #: pressure, `vehcan.estimators.drivetrain`); 0 for the paper's in-wheel motors
    brake_torque: np.ndarray = field(default_factory=lambda: np.zeros(4))
    #: (6,) whether each IMU channel (a_x, a_y, a_z, p, q, r) is a new reading at this sample;
    #: False where a car's slower message was held or extrapolated (`vehcan.can.mapped_ingest`)
    imu_fresh: np.ndarray = field(default_factory=lambda: np.ones(6, bool))
    #: s: the bus receive time of the newest frame in the sample, on a car's bus (where the tick
    #: makes the sample: it names the sample for a test bench); NaN on vehcan's own bus
    newest_frame_s: float = math.nan


@dataclass(kw_only=True)
class Estimates:
    """Outputs of one strategy step. A quantity whose flag is False must not be used (NaN or held)."""

    t: float = np.nan
    fx: np.ndarray = field(default_factory=_wheels)          # N, along the wheel heading
    fy: np.ndarray = field(default_factory=_wheels)          # N, across the wheel heading, + left
    fz: np.ndarray = field(default_factory=_wheels)          # N
    slip: np.ndarray = field(default_factory=_wheels)        # 1, slip ratio (paper eq. 2)
    mass: float = np.nan                                     # kg
    vx: float = np.nan                                       # m/s, slip-aware (the paper's)
    vx_baseline: float = np.nan                              # m/s, wheel speeds only (Rezaeian)
    roll: float = np.nan                                     # rad, body roll relative to the road
    pitch: float = np.nan                                    # rad, body pitch relative to the road
    fx_valid: np.ndarray = field(default_factory=lambda: np.zeros(4, bool))
    fy_valid: np.ndarray = field(default_factory=lambda: np.zeros(4, bool))
    fz_valid: np.ndarray = field(default_factory=lambda: np.zeros(4, bool))
    slip_valid: np.ndarray = field(default_factory=lambda: np.zeros(4, bool))
    mass_valid: bool = False
    vx_valid: bool = False
    vx_baseline_valid: bool = False
    roll_valid: bool = False
    pitch_valid: bool = False
    # 1-sigma of each estimate, in its units (NaN: none; an output valid is never without one)
    fx_std: np.ndarray = field(default_factory=_wheels)      # N
    fy_std: np.ndarray = field(default_factory=_wheels)      # N
    fz_std: np.ndarray = field(default_factory=_wheels)      # N
    slip_std: np.ndarray = field(default_factory=_wheels)    # 1
    mass_std: float = np.nan                                 # kg
    vx_std: float = np.nan                                   # m/s
    roll_std: float = np.nan                                 # rad
    pitch_std: float = np.nan                                # rad
    mass_converged: bool = False                             # 1-sigma < 1 % of the mass (MassConfig)
    # road friction (peak |F| / F_z of the tyres on this road), the vehicle's and per axle
    mu: float = np.nan                                       # 1
    mu_front: float = np.nan
    mu_rear: float = np.nan
    mu_valid: bool = False
    mu_front_valid: bool = False
    mu_rear_valid: bool = False
    mu_std: float = np.nan
    mu_front_std: float = np.nan
    mu_rear_std: float = np.nan
