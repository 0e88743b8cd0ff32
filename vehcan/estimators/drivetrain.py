"""The drivetrain: a car's torque signals as the torque at each wheel.

The paper's car has a motor in every wheel, whose measured torque is the wheel's drive torque.
A production car has one motor per driven axle through an open differential and friction
brakes known only as a pressure. Per wheel i, with the motor torque T_m of its axle (at the motor
shaft), the gear ratio g, the brake pressure p_i and the spec's brake gain k_i (N m/bar):

    T_i = g T_m / 2  -  k_i p_i tanh(w_i / w_0)

The open differential gives each wheel of the axle half the axle torque, whatever their speeds
(its internal friction is neglected). A brake torque opposes the wheel's rotation; tanh(w / w_0),
w_0 = 0.5 rad/s (a car below 0.15 m/s), keeps it continuous through a standstill, where a held
brake balances whatever torque there is. ESC traction control brakes a spinning wheel: that is
the same formula. A regenerative axle is its motor's (negative) torque in the same formula.

The brake gain is a spec value known to ``brake_gain_tolerance`` (1-sigma, relative: pad
friction changes with temperature, humidity and wear by 10-20 %). `wheel_torques` returns, beside
the torque, the brake's part of it, k_i p_i tanh(w_i / w_0): the strategy scales that part by the
brake gain it learns (`vehcan.estimators.brake_gain`), whose 1-sigma starts at the tolerance, and
keeps the mass from learning while the brakes act.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import VehcanError

KINDS = ("in_wheel", "front_axle", "rear_axle")
W0 = 0.5          # rad/s, the brake torque's sign through a standstill


@dataclass(frozen=True, kw_only=True)
class DrivetrainConfig:
    """The [drivetrain] section: the layout and the spec values of its torque path."""

    kind: str = "in_wheel"              # in_wheel | front_axle | rear_axle
    gear_ratio: float = 9.0             # 1, motor shaft to wheel
    brake_gain_front: float = 20.0      # N m/bar at each front wheel
    brake_gain_rear: float = 10.0       # N m/bar at each rear wheel
    brake_gain_tolerance: float = 0.1   # 1, relative 1-sigma of both gains
    #: the pressures measured: "wheel" (each wheel's), "axle" (front and rear circuits) or
    #: "master" (the master cylinder's, every wheel's while ABS is not modulating it)
    brake_pressures: str = "wheel"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise VehcanError(f"[drivetrain] kind = {self.kind!r}: one of {', '.join(KINDS)}")
        if self.brake_pressures not in ("wheel", "axle", "master"):
            raise VehcanError(f"[drivetrain] brake_pressures = {self.brake_pressures!r}: one of "
                              "wheel, axle, master")
        for name, lo, hi in (("gear_ratio", 0.5, 50.0), ("brake_gain_front", 0.1, 500.0),
                             ("brake_gain_rear", 0.1, 500.0), ("brake_gain_tolerance", 0.0, 1.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
                raise VehcanError(f"[drivetrain] {name} = {value!r} is outside {lo}..{hi}")

    @property
    def axle_driven(self) -> tuple[bool, bool]:
        """(front, rear) driven by an axle motor."""
        return self.kind == "front_axle", self.kind == "rear_axle"


class Drivetrain:
    """`DrivetrainConfig`'s torque path; stateless."""

    def __init__(self, config: DrivetrainConfig) -> None:
        self.config = config
        c = config
        self._front, self._rear = c.axle_driven
        self._half_ratio = 0.5 * c.gear_ratio
        self._gains = (c.brake_gain_front, c.brake_gain_front, c.brake_gain_rear, c.brake_gain_rear)

    def wheel_torques(self, motor, motor_ok, pressure, pressure_ok, omega
                      ) -> tuple[tuple, tuple, tuple]:
        """(torque (4,) N m, valid (4,), the brakes' part of it (4,) N m at the spec's gain)
        from the axles' motor torques ``motor`` (front, rear) N m with flags, the wheels' brake
        pressures (bar) with flags and their speeds (rad/s, for the brake's sign)."""
        torque, ok, brakes = [], [], []
        driven = (self._front, self._front, self._rear, self._rear)
        for i in range(4):
            axle = 0 if i < 2 else 1
            drive_ok = motor_ok[axle] if driven[i] else True
            drive = self._half_ratio * motor[axle] if driven[i] else 0.0
            w = omega[i]
            good = bool(drive_ok and pressure_ok[i] and math.isfinite(drive)
                        and math.isfinite(pressure[i]) and math.isfinite(w))
            if not good:
                torque.append(math.nan)
                ok.append(False)
                brakes.append(0.0)
                continue
            brake = self._gains[i] * max(pressure[i], 0.0) * math.tanh(w / W0)
            torque.append(drive - brake)
            ok.append(True)
            brakes.append(brake)
        return tuple(torque), tuple(ok), tuple(brakes)


class PairSpin:
    """The largest slip the mass supervisor gates on (inf: unknown), an axle motor's open
    differential in mind. A wheel's moment is known at any slip where its torque is measured, and
    the gate keeps out the wheels whose braking the bus may not show. On an axle motor's wheels
    that is the spin of one wheel against the other: an open differential gives both the same
    torque, the ESC answers a pair that spins together by cutting the motor torque (which the
    motor signal shows) and brakes one wheel only to stop it spinning faster than its partner
    (which a master-cylinder pressure does not show). So the driven pair counts with the slip of
    its left wheel against its right, after the yaw rate's share of their speed difference,
    relative to the speed (at least 3 m/s), instead of each wheel's own slip, which is unknown
    (the slip filter's trust gate) whenever a wheel works near its friction peak, as a driven
    wheel of a two-wheel-drive car does pulling away on a wet road."""

    def __init__(self, pairs: tuple[tuple[int, int, float], ...], radius: float) -> None:
        self._pairs, self._radius = pairs, radius

    @classmethod
    def for_vehicle(cls, vehicle, drivetrain: DrivetrainConfig) -> PairSpin:
        """The driven pairs (left, right, track) of a `VehicleConfig` with this drivetrain."""
        pairs = tuple((i, i + 1, track) for i, track, driven in
                      zip((0, 2), (vehicle.track_front, vehicle.track_rear), drivetrain.axle_driven)
                      if driven)
        return cls(pairs, vehicle.wheel_radius_dynamic)

    def max_abs_slip(self, slips, omega, omega_ok, yaw_rate: float, speed: float) -> float:
        """``slips`` (4,) the wheels' slips (inf where not valid), ``omega`` (4,) rad/s with its
        flags, ``yaw_rate`` rad/s (inf: unknown), ``speed`` m/s: the supervisor's slip."""
        slips = list(slips)
        ref = max(abs(speed), 3.0)
        for left, right, track in self._pairs:
            if omega_ok[left] and omega_ok[right] and math.isfinite(yaw_rate):
                spin = abs((omega[left] - omega[right]) * self._radius + yaw_rate * track) / ref
                for i in (left, right):
                    if not math.isfinite(slips[i]):
                        slips[i] = spin
        return max(abs(s) for s in slips)
