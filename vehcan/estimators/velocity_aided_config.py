"""Noise bounds and trust tests of the accelerometer-aided V_x (`vehcan.estimators.velocity_aided`,
whose docstring says where each number comes from; its standstill: `velocity_rest`), overridden
from [tuning.velocity_aided] of the configuration (`vehcan.config`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ..errors import VehcanError


@dataclass(frozen=True, kw_only=True)
class AidedVelocityConfig:
    """Noise bounds and trust tests of the aided V_x ([tuning.velocity_aided]); see the module
    docstring for where each number comes from."""

    bias_prior_std: float = 0.5          # m/s^2, b before any wheel has been seen
    bias_rate_std: float = 0.1           # m/s^2, b may change by this ...
    bias_rate_window_s: float = 10.0     # s, ... over this long (q_b = std^2 / window)
    sideslip_std: float = 0.035          # rad, body sideslip in ordinary driving (v_y r_z term)
    correlation_s: float = 0.5           # s, time scale of the v_y r_z and pitch errors
    lateral_leak_s: float = 1.0          # s, leak of the v_y integral (drift of gyro bias, bank)
    lateral_rel_std: float = 0.5         # 1, v_y r_z is uncertain by this fraction of itself
    slip_residual: float = 0.005         # 1, slip of a rolling tyre left after the slip correction
    unknown_slip_std: float = 0.015      # 1, slip 1-sigma of a wheel without a slip estimate
    max_accel_mismatch: float = 1.5      # m/s^2, |w_dot r - (a_x - b)| of a rolling wheel
    max_rolling_slip: float = 0.05       # 1, |slip estimate| of a rolling wheel
    max_slip_correction: float = 0.3     # 1, a slip estimate beyond this is not used to correct
    gate: float = 3.0                    # sigma, innovation gate per wheel
    free_rolling_utilisation: float = 0.1  # 1, |F_x| / F_z of a wheel that rolls on any road
    slide_ratio: float = 0.08            # 1, |v_y| / |u| (4.6 deg) beyond which the car slides
    slip_min_speed: float = 3.0          # m/s, below this a loaded wheel's slip is unbounded
    standstill_speed: float = 0.02       # m/s, every wheel slower than this: the car stands
    standstill_settle_s: float = 0.5     # s at rest after motion before a stop measures b
    standstill_delay_s: float = 0.01     # s, b is measured from the a_x of this long ago
    std_abs: float = 0.3                 # m/s, published valid while sqrt(P_uu) <= max(this,
    std_rel: float = 0.02                # 1,   this * |u|)
    slide_speed_std: float = 0.03        # 1, of |u|: the wheels' speed in a slide (published
                                         # 1-sigma of the wheel-based estimate handed out then)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if (isinstance(value, bool) or not isinstance(value, (int, float))
                    or not math.isfinite(value) or value <= 0.0):
                raise VehcanError(f"AidedVelocityConfig.{f.name} = {value!r} must be a positive number")
        if self.max_slip_correction >= 1.0 or self.max_rolling_slip >= 1.0:
            raise VehcanError("AidedVelocityConfig: slip bounds must be below 1")
