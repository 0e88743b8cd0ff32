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
