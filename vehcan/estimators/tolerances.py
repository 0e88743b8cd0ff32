"""What the spec sheet may get wrong: the [tolerances] table, and the unknown payload's place.

Every published 1-sigma carries, beside what the filters know (their covariances), the error a
spec-sheet value can put into the estimate (`vehcan.estimators.uncertainty` carries them to each
output by linearisation). Each default is a 1-sigma of what a spec sheet is typically good for:

- ``rolling_radius`` 0.029: a tyre's effective rolling radius anywhere within +-5 % of the spec
  value, uniform (5 / sqrt 3 %): tread new to worn ~2.5-3 % of the radius, one size across
  (run-flat, another make) ~+-1 %, inflation and speed ~0.5-1 %, the ETRTO rolling-circumference
  tolerance of a new tyre ~+-1.5 %. A radius measured by a roll-out is good to ~0.3 %.
- ``cg_x`` 0.03 m, ``cg_y`` 0.01 m: the unladen CG from axle- and corner-load weighing (scales of
  +-1 % of the load: 2.5 cm over a 2.5 m wheelbase), fuel and driver; ``cg_height`` 0.05 m: rarely
  published; from a tilt test +-2 cm, from body geometry +-5-10 cm.
- ``roll_centre_height`` 0.03 m (the suspension's kinematics under roll), ``roll_stiffness_share``
  0.05 (the front share of the roll stiffness, of which spring and bar rates are +-10 %),
  ``inertia`` 0.10 (the body's roll, pitch and yaw inertias, relative), ``wheel_inertia`` 0.10.
- ``drive_torque`` 0.03: a motor or engine torque signal's gain error (an inverter's torque
  estimate is good to 2-5 % of the torque).
- ``model`` 0.02: the share of each wheel load the quasi-static load model leaves out (the
  unsprung masses' vertical motion, the dampers' and the bushings' transients), relative.

An unknown payload moves the CG. Where it may sit is the car's load envelope (the defaults are a
passenger car's): from ``payload_ahead_of_front_axle`` ahead of the front axle (footwells, a front
boot) to ``payload_behind_rear_axle`` behind the rear axle (the boot's far end, a tow-bar load),
up to ``payload_half_width`` off the centre line, ``payload_height_min`` (a boot floor) to
``payload_height_max`` (a roof load) above the ground; equally likely anywhere in it (a uniform
distribution's second moments about the spec CG: `PayloadEnvelope`). A learnt or measured
quantity replaces its tolerance with what was learnt (the brake gain, a measured radius).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

from ..errors import VehcanError


@dataclass(frozen=True, kw_only=True)
class ToleranceConfig:
    """[tolerances]: 1-sigma of what each spec-sheet value may be off by (module docstring)."""

    rolling_radius: float = 0.029          # 1, relative
    cg_x: float = 0.03                     # m
    cg_y: float = 0.01                     # m
    cg_height: float = 0.05                # m
    roll_centre_height: float = 0.03       # m
    roll_stiffness_share: float = 0.05     # 1, front share of the roll stiffness
    inertia: float = 0.10                  # 1, relative (body roll, pitch, yaw)
    wheel_inertia: float = 0.10            # 1, relative
    drive_torque: float = 0.03             # 1, relative gain error of the torque signal
    model: float = 0.02                    # 1, of each wheel load, the load model's own error
    payload_ahead_of_front_axle: float = 0.5   # m
    payload_behind_rear_axle: float = 0.9      # m
    payload_half_width: float = 0.6            # m
    payload_height_min: float = 0.3            # m above the ground
    payload_height_max: float = 1.4            # m above the ground

    def __post_init__(self) -> None:
        limits = {"rolling_radius": 0.2, "cg_x": 1.0, "cg_y": 0.5, "cg_height": 1.0,
                  "roll_centre_height": 0.5, "roll_stiffness_share": 0.5, "inertia": 1.0,
                  "wheel_inertia": 1.0, "drive_torque": 0.5, "model": 0.5,
                  "payload_ahead_of_front_axle": 5.0, "payload_behind_rear_axle": 5.0,
                  "payload_half_width": 2.0, "payload_height_min": 3.0, "payload_height_max": 5.0}
        for f in fields(self):
            value = getattr(self, f.name)
            if (isinstance(value, bool) or not isinstance(value, (int, float))
                    or not math.isfinite(value) or not 0.0 <= value <= limits[f.name]):
                raise VehcanError(f"[tolerances] {f.name} = {value!r} must be a number in "
                                  f"[0, {limits[f.name]:g}]")
        if self.payload_height_max < self.payload_height_min:
            raise VehcanError("[tolerances] payload_height_max must not be below payload_height_min")


class PayloadEnvelope(NamedTuple):
    """Second moments, m^2, of an unknown payload's position about the spec CG (uniform over the
    load envelope): x forward, y left, z up."""

    x2: float
    y2: float
    z2: float

    @classmethod
    def of(cls, tol: ToleranceConfig, *, cg_to_front_axle: float, cg_to_rear_axle: float,
           cg_height: float) -> PayloadEnvelope:
        def uniform(lo: float, hi: float, about: float) -> float:
            mean = 0.5 * (lo + hi)
            return (hi - lo) ** 2 / 12.0 + (mean - about) ** 2
        return cls(uniform(-cg_to_rear_axle - tol.payload_behind_rear_axle,
                           cg_to_front_axle + tol.payload_ahead_of_front_axle, 0.0),
                   tol.payload_half_width ** 2 / 3.0,
                   uniform(tol.payload_height_min, tol.payload_height_max, cg_height))
