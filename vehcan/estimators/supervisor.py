"""The physics supervisor: the tyre forces against the body they push.

A box beside the modules of Figure 1. The longitudinal-force observers read each wheel's force
from its torque and its own dynamics, the accelerometer reads the car's specific force: two
independent sensor paths, bound by Newton along the car::

    sum_i F_x,i cos(delta_i) = m a_x,road + F_drag (+ the front lateral forces' share, below)

(a_x,road the road-frame specific force: the grade and the accelerometer's bias are in it, as
they are in what the tyres must carry). The residual e = sum F - m a_x,road - F_drag is compared
with what the two paths may honestly disagree by, each bound a 1-sigma of ``SupervisorConfig``:

- the forces: ``force_rel`` (10 %) of each |F_x,i| (the torque gain 3 %, the rolling radius
  2.9 %, the observer's lag behind a torque step) plus ``force_abs`` (150 N, its noise), summed
  over the wheels (common-mode errors do not average out);
- the mass: its published 1-sigma times |a_x,road|; the specific force: ``accel_std``
  (0.3 m/s^2: a bias the road-frame rotation and the IMU-bias learning leave, the pitch
  observer's error, the noise) times the mass;
- the drag: ``drag_rel`` (30 %) of 1/2 rho CdA u^2 (a spec's Cd A, wind);
- the front lateral forces: F_y sin(delta) is not in the sum; bounded by m |a_y| |sin delta|.

Beyond ``k_sigma`` (3) of that the two paths contradict each other: a frame that passes its
E2E check and carries nonsense (one brake-pressure frame giving -8.6 kN while a_x = +0.7 m/s^2
on a real drive; 1000 N m on four wheels standing still), or a sensor gone wrong. Then the
forces go out invalid (which wheel lies is not known), the disagreement is counted
(``disagreements``), and the sample is kept out of what learns from the forces (the mass, the
brake gain). One sample is enough: the forces' 1-sigma already holds their lag.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import require_positive_fields


@dataclass(frozen=True, kw_only=True)
class SupervisorConfig:
    """The 1-sigma bounds of the force balance ([tuning.supervisor]; module docstring)."""

    force_rel: float = 0.1      # 1, of each |F_x,i|
    force_abs: float = 150.0    # N, per wheel
    accel_std: float = 0.3      # m/s^2, of a_x,road
    drag_rel: float = 0.3       # 1, of the drag
    k_sigma: float = 3.0        # sigma, the disagreement threshold

    def __post_init__(self) -> None:
        require_positive_fields(self)


class PhysicsSupervisor:
    """The force balance of one car: ``half_rho_cda`` (1/2 rho Cd A, kg/m) for its drag."""

    def __init__(self, half_rho_cda: float, config: SupervisorConfig = SupervisorConfig()) -> None:
        self.config = config
        self._drag = float(half_rho_cda)
        self.disagreements = 0      # samples whose forces contradicted the body (counted)
        self.residual = 0.0         # N, the last sample's e
        self.sigma = math.inf       # N, its 1-sigma

    def forces_agree(self, fx: tuple, valid: tuple, cos_front: tuple, mass: float,
                     mass_std: float, ax_road: float, ay_road: float, speed: float,
                     ok: bool) -> bool:
        """Whether the forces ``fx`` (4,) N (``valid`` (4,): all must be, else nothing is
        checked) agree with the body: ``mass`` kg (``mass_std``), ``ax_road`` / ``ay_road``
        m/s^2, ``speed`` m/s, ``cos_front`` (2,) of the front road-wheel angles; ``ok``: the
        accelerometer and the angles are usable. True where nothing can be checked."""
        if not (ok and all(valid) and math.isfinite(mass) and math.isfinite(ax_road)
                and math.isfinite(cos_front[0]) and math.isfinite(cos_front[1])):
            return True
        c = self.config
        cf = (cos_front[0], cos_front[1], 1.0, 1.0)
        total, spread = 0.0, 0.0
        for f, k in zip(fx, cf):
            if not math.isfinite(f):
                return True
            total += f * k
            spread += c.force_rel * abs(f) + c.force_abs
        u = speed if math.isfinite(speed) else 0.0
        drag = self._drag * u * abs(u)
        sin_front = max(math.sqrt(max(1.0 - k * k, 0.0)) for k in cos_front)
        ay = abs(ay_road) if math.isfinite(ay_road) else 0.0
        std_m = mass_std if math.isfinite(mass_std) else 0.0
        self.residual = e = total - mass * ax_road - drag
        self.sigma = s = math.sqrt(spread * spread + (std_m * ax_road) ** 2
                                   + (mass * c.accel_std) ** 2 + (c.drag_rel * drag) ** 2
                                   + (mass * ay * sin_front) ** 2)
        if abs(e) <= c.k_sigma * s:
            return True
        self.disagreements += 1
        return False
