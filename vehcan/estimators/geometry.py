"""Steering geometry shared by the modules (the estimator's own copy: vehcan never imports the plant)."""
from __future__ import annotations

import math


def ackermann(delta: float, wheelbase: float, track: float) -> tuple[float, float]:
    """Front road-wheel angles (FL, FR), rad, for a mean angle ``delta``; the inner wheel steers more."""
    if abs(delta) < 1e-9:
        return delta, delta
    cot = 1.0 / math.tan(delta)
    half = 0.5 * track / wheelbase
    return math.atan(1.0 / (cot - half)), math.atan(1.0 / (cot + half))


class RoadWheels:
    """The front road-wheel angles from the steering-wheel angle: the steering ratio, then
    Ackermann's geometry (`ackermann`)."""

    def __init__(self, *, steering_ratio: float, wheelbase: float, track_front: float) -> None:
        self._ratio, self._wheelbase, self._track = steering_ratio, wheelbase, track_front

    @classmethod
    def for_vehicle(cls, vehicle) -> RoadWheels:
        """The steering of a `VehicleConfig`."""
        return cls(steering_ratio=vehicle.steering_ratio, wheelbase=vehicle.wheelbase,
                   track_front=vehicle.track_front)

    def angles(self, steer_wheel_angle: float, ok: bool) -> tuple[float, float, float]:
        """(mean road-wheel angle, FL, FR), rad; straight ahead while the reading is not ``ok``."""
        delta = steer_wheel_angle / self._ratio if ok else 0.0
        d_fl, d_fr = ackermann(delta, self._wheelbase, self._track)
        return delta, d_fl, d_fr
