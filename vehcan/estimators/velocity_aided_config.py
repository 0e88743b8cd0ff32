"""Noise bounds and trust tests of the accelerometer-aided V_x (`vehcan.estimators.velocity_aided`,
whose docstring says where each number comes from; its standstill: `velocity_rest`), overridden
from [tuning.velocity_aided] of the configuration (`vehcan.config`).

Trust tests per wheel (a wheel that fails one is not a measurement this sample):

1. its circumferential acceleration w_dot r (from the force observer) is within
   ``max_accel_mismatch`` of a_x,road - b: a spinning-up or locking wheel accelerates its rotation
   far beyond the car. 1.5 m/s^2 is four times the observer's own w_dot r noise
   (L1 r sigma_w = 2 zeta w_n r sigma_w = 0.38 m/s^2 at 10 Hz, zeta 1).
2. its slip estimate is within ``max_rolling_slip`` (5 %): a rolling tyre at mu = 1 reaches its
   peak near 10 % and is linear to ~0.5 mu / k = 2.5 %.
3. its innovation |z_i - u_pred| is within ``gate`` (3) sigma of sqrt(P_uu + R_i): every wheel
   diverging together from the integrated speed (traction control holding slip, ABS cycling at
   low mu) is not rolling, whatever the slip filter reads. Unless every wheel it may believe
   (two or more: rolling freely, or with a bounded slip at speed, none at its peak) stays outside
   on the same side for ``disagree_s`` (0.3 s): then it is b that is wrong (a car already
   rolling at power-on, released on a 5 % grade, taught b its launch's 0.5 m/s^2 and
   dead-reckoned 14 % low, valid), and the filter restarts from those wheels with b reopened
   to its prior.
4. it has not been seen at its road's peak: a wheel whose w_dot r leaves a_x,road - b by more
   than ``peak_accel_mismatch`` (3 m/s^2) in the direction of its force for ``peak_samples`` (4)
   samples in a row (spinning up under a driving force, locking under a braking one, which last
   0.1-0.3 s; a few samples are an observer's transient, as at a launch from rest or on a car
   bus whose held 50 Hz km/h frames swing w_dot for three, the wrong direction is not a tyre's, and a yawing car's wheel centre leaves the CG's a_x by the yaw acceleration times the
   half-track, which latched single wheels in a dry lane change at 1.5), or sooner once it has
   gained ``peak_speed_gain`` (0.15 m/s) on the car in such a run (a laden traction-control launch
   at mu 0.24 spins all four up within three samples, and they then follow a_x at a slip of 0.25:
   V_x was valid 23-35 % high; a held frame's swing of w_dot gains a few cm/s), has found the
   friction limit, and
   whatever slip it holds next (traction control keeps all four at 0.15-0.3 on ice while their
   forces, mu F_z, look like a rolling tyre's on a dry road) no curve bounds; it stays out until
   it rolls freely again (or the car stands). And a wheel whose published slip has no bound
   (`SlipEstimator.published`: a force past the lowest road's peak) is out as well.

A wheel that passes 1 and 2 and carries |F_x| <= ``free_rolling_utilisation`` F_z (0.05: half
what a tyre past its peak on ice, mu 0.1, still carries; 0.1 was a spinning wheel's force on a
mu 0.15 road, and restarted the filter on wheels 40 % fast) *rolls freely*; it outranks the
integrated speed: if it falls outside the gate, the filter restarts from the freely rolling
wheels and those whose slip the slip filter bounds (valid, at speed, not at their peak; u =
their mean, P_uu = R; b and P_bb carry on), and so it does when its 1-sigma is beyond its
bound: a launch that could not measure b at rest comes back at the first wheels it may believe.

In a slide (|v| > ``slide_ratio`` |u| + ``lateral_bias_std`` ``lateral_leak_s``: 4.6 deg of
sideslip as the leaky v sees it, beyond what an a_y offset of 0.25 m/s^2, a sensor bias or a
laden car's static roll, holds the leaky integral at) u_dot hangs on a v r_z this kinematics
knows only roughly: the output is the wheel-based estimate handed in, as without a_x (valid only
while a wheel rolls freely: the driven wheels of a car sliding under power spin, and read up to
22 % fast at mu 0.55), and the filter restarts from the wheels when the slide has ended.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..errors import VehcanError, require_positive_fields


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
    lateral_bias_std: float = 0.25       # m/s^2, a_y offset the leaky v_y holds (bias, static roll)
    lateral_rel_std: float = 0.5         # 1, v_y r_z is uncertain by this fraction of itself
    slip_residual: float = 0.005         # 1, slip of a rolling tyre left after the slip correction
    unknown_slip_std: float = 0.015      # 1, slip 1-sigma of a wheel without a slip estimate
    max_accel_mismatch: float = 1.5      # m/s^2, |w_dot r - (a_x - b)| of a rolling wheel
    peak_samples: int = 4                # samples in a row of test 1 failing with the force: at peak
    peak_accel_mismatch: float = 3.0     # m/s^2, ... by this much (beyond a yawing wheel's w_dot)
    peak_speed_gain: float = 0.15        # m/s a wheel gained on the car in such a run: at peak too
    max_rolling_slip: float = 0.05       # 1, |slip estimate| of a rolling wheel
    max_slip_correction: float = 0.3     # 1, a slip estimate beyond this is not used to correct
    disagree_s: float = 0.3              # s, every believed wheel outside the gate together
    gate: float = 3.0                    # sigma, innovation gate per wheel
    free_rolling_utilisation: float = 0.05  # 1, |F_x| / F_z of a wheel that rolls on any road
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
        require_positive_fields(self)
        if self.max_slip_correction >= 1.0 or self.max_rolling_slip >= 1.0:
            raise VehcanError("AidedVelocityConfig: slip bounds must be below 1")
