"""How an axle's lateral force divides between its two wheels: a box beside the
lateral-force module, which estimates one force per axle and asks this one for the shares.

Both wheels of an axle run at nearly the same slip angle (they share the axle's lateral velocity;
Ackermann and toe differ by tenths of a degree). What each carries then depends on where its
tyre works:

* **Linear range** (small slip angle, low utilisation): F_y,i = K(F_z,i) alpha, where K is the
  cornering stiffness. It grows with the load but *degressively*: a passenger-car tyre's
  cornering stiffness peaks at a load of about twice its rated load (Pacejka's K_ya = p_Ky1 F_z0
  sin(2 atan(F_z / (p_Ky2 F_z0))) with p_Ky2 between 1.5 and 2.5 for such tyres) and is nearly
  flat around it. So the lightly loaded inner wheel carries more than its share of the load: at
  the rated load the local exponent d ln K / d ln F_z is about 0.5, not 1.
* **Saturated** (at the friction limit): F_y,i = mu F_z,i, the share is the load share.

The share is the blend of the two:

    s_i = (1 - w) K(F_z,i) / (K(F_z,i) + K(F_z,j)) + w F_z,i / (F_z,i + F_z,j)
    K(F_z) = sin(2 atan(F_z / F_peak)),   F_peak = ``peak_load_ratio`` x the spec's mean corner load
    w = min(1, u / mu_ref)^2,  u = |(F_y, F_x)| / F_z of the axle (its utilisation, from the
        lateral-force state and the longitudinal-force observers)

The shape of K is generic (no tyre's coefficients: the same for every passenger tyre; only where
its stiffness peaks is taken as a round figure from the published range); the scale of K cancels
in the ratio. The quadratic weight follows the tangent stiffness of a saturating tyre, which
falls off with the square of the utilisation in a brush model.

What is not known here: the road friction mu. ``mu_ref`` is the friction the blend assumes (a dry
road, 1.0) until a friction estimate takes its place. On a low-mu road driven near its limit the
blend then leans towards the linear-range split when the load share would be right: measured
offline on the plant, splitting the true axle force by these shares cost up to +2.8 points of
NRMS per wheel at mu 0.4-0.5 and gained 1-12 points on dry roads (steady circle 16.8 -> 7.3, step
steer 14.7 -> 10.1, braking in a turn 13.0 -> 9.0, the paper's dry slalom 3.7 -> 2.6).

Observability: nothing is learnt; the shares follow the estimated loads (module 3), the estimated
axle forces and the measured torques at every sample. A lifted wheel (F_z <= 0) carries nothing;
an axle with no load is split evenly.
"""
from __future__ import annotations

import math

from ..filters.jit import helper


@helper
def axle_shares(fz: tuple[float, float, float, float], fx: tuple[float, float, float, float],
                fy_front: float, fy_rear: float, peak_load: float, mu_ref: float
                ) -> tuple[float, float, float, float]:
    """Share of its axle's lateral force carried by each wheel (FL FR RL RR; each axle's pair sums
    to 1). fz, fx: N per wheel; fy_front, fy_rear: N, the axle forces; peak_load: N, F_peak;
    mu_ref: the road friction the blend assumes. A non-finite axle force counts as saturated
    (the load share, the lateral-force module's own fallback)."""
    l0, l1, l2, l3 = max(fz[0], 0.0), max(fz[1], 0.0), max(fz[2], 0.0), max(fz[3], 0.0)
    s0, s1 = _pair(l0, l1, fx[0] + fx[1], fy_front, peak_load, mu_ref)
    s2, s3 = _pair(l2, l3, fx[2] + fx[3], fy_rear, peak_load, mu_ref)
    return s0, s1, s2, s3


@helper
def _pair(left: float, right: float, fx_axle: float, fy_axle: float, peak_load: float,
          mu_ref: float) -> tuple[float, float]:
    total = left + right
    if not total > 1.0:
        return 0.5, 0.5
    load_share = left / total
    use = math.sqrt(fx_axle * fx_axle + fy_axle * fy_axle) / (mu_ref * total)
    if not use < 1.0:                       # saturated, or a non-finite force
        return load_share, 1.0 - load_share
    k_left = math.sin(2.0 * math.atan(left / peak_load))
    k_right = math.sin(2.0 * math.atan(right / peak_load))
    w = use * use
    share = (1.0 - w) * k_left / (k_left + k_right) + w * load_share
    return share, 1.0 - share
