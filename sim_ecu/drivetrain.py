"""The plant's drivetrains as a car's sensors see them.

The plant applies a torque at each wheel: the driver's demand per axle, equal left and right,
after each wheel's slip limiter (`sim_ecu.model.integrate.driver`). That is what every layout
gives the wheels; the layouts differ in what the car *measures*:

* ``in_wheel``: one motor per wheel, its torque measured (the paper's car): the wheel torques.
* ``front_axle`` / ``rear_axle``: one motor driving that axle through an open differential
  (left and right torque equal), friction brakes on every wheel, no regenerative braking. Driving,
  the motor gives the axle the driver's demand (``motor torque x gear ratio = 2 x demand per
  wheel``); where a wheel's slip limiter cut its torque the ESC brakes that wheel by the
  difference (brake-based traction control) after the motor has given up what both wheels lost
  (torque-based: an ESC asks the motor first). Braking, the friction brakes give each wheel its
  limited demand. Measured: the motor torque (at the motor shaft) and each wheel's brake pressure,
  ``p = brake torque / brake gain`` with the car's *true* gain (N m/bar), which may differ from its
  spec (``gain_scale``: pad friction, temperature, wear).

The drivetrain manoeuvres put all drive torque on the driven axle (`driven_manoeuvre`).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .errors import SimEcuError

WHEELS = ("FL", "FR", "RL", "RR")
KINDS = ("in_wheel", "front_axle", "rear_axle")


@dataclass(frozen=True)
class Drivetrain:
    kind: str = "in_wheel"
    gear_ratio: float = 9.0               # 1, motor to wheel (a single-speed EV reduction)
    brake_gain_front: float = 20.0        # N m/bar at each front wheel (spec)
    brake_gain_rear: float = 10.0         # N m/bar at each rear wheel (spec)
    gain_scale: float = 1.0               # 1, the car's true brake gain / its spec
    pressure_noise_std: float = 0.05      # bar, brake-pressure sensor noise (1-sigma)
    #: what the car measures: each wheel's pressure, or the master cylinder's alone (the
    #: driver's: the pressure that gives the demanded braking torque at the spec gains, before
    #: ABS lowers or traction control raises a wheel's)
    brake_pressures: str = "wheel"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise SimEcuError(f"drivetrain {self.kind!r}: one of {', '.join(KINDS)}")
        if self.brake_pressures not in ("wheel", "master"):
            raise SimEcuError(f"drivetrain brake_pressures {self.brake_pressures!r}: wheel or master")
        for name in ("gear_ratio", "brake_gain_front", "brake_gain_rear", "gain_scale"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise SimEcuError(f"drivetrain {name} = {value} must be positive")

    @property
    def driven(self) -> tuple[bool, bool, bool, bool]:
        front = self.kind == "front_axle"
        return (front, front, not front, not front)


def driven_manoeuvre(m, drivetrain: Drivetrain):
    """The TOML manoeuvre ``m`` with all its drive torque on the drivetrain's driven axle; a car
    that measures only the master cylinder's pressure brakes in its brake gains' balance (one
    pressure in every caliper), not in the manoeuvre's."""
    if drivetrain.kind == "in_wheel":
        return m
    m = dataclasses.replace(m, drive_front_share=1.0 if drivetrain.kind == "front_axle" else 0.0)
    if drivetrain.brake_pressures == "master":
        front, rear = drivetrain.brake_gain_front, drivetrain.brake_gain_rear
        m = dataclasses.replace(m, brake_front_share=front / (front + rear))
    return m


def readings(columns: dict[str, np.ndarray], drivetrain: Drivetrain, *, seed: int,
             torque_std: float = 0.0) -> dict[str, np.ndarray]:
    """The drivetrain's sensor columns of a run (its applied torques ``T_*`` and demands
    ``T_demand_*``): ``motor_torque_m_front`` / ``_rear`` (N m at the motor shaft, noise
    ``torque_std``) and ``brake_pressure_m_FL`` ... (bar), with the true ``brake_torque_*``;
    with ``brake_pressures = "master"`` also ``brake_pressure_m`` (bar), the master cylinder's."""
    rng = np.random.default_rng(seed + 7919)
    applied = np.column_stack([columns[f"T_{w}"] for w in WHEELS])
    demand = np.column_stack([columns[f"T_demand_{w}"] for w in WHEELS])
    driven = np.array(drivetrain.driven)
    motor_share = np.where(driven & (demand > 0.0), demand, 0.0)      # per wheel, from the motor
    # traction control: the motor gives up what both driven wheels lost (its torque reaches
    # them in equal halves), the brake takes the rest off the wheel that lost more
    for pair in ((0, 1), (2, 3)):
        if driven[pair[0]]:
            lost = motor_share[:, pair] - np.maximum(applied[:, pair], 0.0)
            cut = np.clip(lost.min(axis=1), 0.0, None)
            motor_share[:, pair] -= np.where(motor_share[:, pair] > 0.0, cut[:, None], 0.0)
    brake = np.maximum(motor_share - applied, 0.0)                     # N m, friction brake
    gains = np.array([drivetrain.brake_gain_front] * 2 + [drivetrain.brake_gain_rear] * 2)
    pressure = brake / (gains * drivetrain.gain_scale)
    out = {}
    for axle, wheels in (("front", (0, 1)), ("rear", (2, 3))):
        motor = motor_share[:, wheels[0]] + motor_share[:, wheels[1]]
        motor = motor / drivetrain.gear_ratio if driven[wheels[0]] else np.zeros(len(motor))
        if torque_std > 0.0:
            motor = motor + rng.normal(0.0, torque_std, motor.shape)
        out[f"motor_torque_m_{axle}"] = motor
    for k, w in enumerate(WHEELS):
        noisy = pressure[:, k] + rng.normal(0.0, drivetrain.pressure_noise_std, len(pressure))
        out[f"brake_pressure_m_{w}"] = np.maximum(noisy, 0.0)
        out[f"brake_torque_{w}"] = brake[:, k]
    if drivetrain.brake_pressures == "master":
        wanted = np.maximum(-demand, 0.0).sum(axis=1)          # N m, the driver's braking
        master = wanted / (gains.sum() * drivetrain.gain_scale)
        master = master + rng.normal(0.0, drivetrain.pressure_noise_std, len(master))
        out["brake_pressure_m"] = np.maximum(master, 0.0)
    return out
