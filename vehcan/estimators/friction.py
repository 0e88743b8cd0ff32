"""Road friction mu per axle and for the vehicle: a box beside those of Figure 1.

What is estimated: the peak of the normalised force-slip curve, mu = max |F| / F_z of a tyre on
this road (the road's friction as the tyre feels it; a Magic Formula plant's D / F_z).

Observability. A tyre's force follows its slip through a curve whose initial slope, the slip
stiffness k = C_kappa / F_z (15-25 for passenger tyres), hardly depends on the road; only its
bend and its peak do. So a wheel tells the road only once it works in the curve's nonlinear range:
where the slip is clearly larger than the force it carries would need on the linear slope. The
module measures the slip kinematically, against the published V_x (kappa = (w r - v_wheel) /
v_wheel, v_wheel from V_x, the yaw rate and the steering angle), and the force from the
longitudinal-force observer (rho = F_x / F_z; the lateral share of the friction, |a_y| / g, taken
off by the friction ellipse). It inverts a *modal* curve with no tyre-specific coefficient::

    rho_x = mu_x sin(C atan(k kappa / (C mu_x))),    mu^2 = mu_x^2 + (a_y / g)^2

(C = 1.65, the typical shape factor of longitudinal passenger-tyre curves, k the slip filter's
20). A sample counts when its slip is at least ``nonlinear_ratio`` times k^-1 rho (the tyre is past
the linear range) and larger than 3 of its own 1-sigma (the radius tolerance, V_x's 1-sigma and
the yaw rate's noise through the wheel's lateral position: ``gyro_var``, the learnt variance).
Its 1-sigma comes from the sensitivity of the inversion to every input: kappa (radius tolerance,
V_x), rho (the force observer and F_z), k (+-15 %) and the shape (C 1.5 .. 1.8). Deep in the
linear range that sensitivity is infinite: the sample carries no information and is skipped;
near and past the peak it is a few per cent. So mu is observable in braking or driving that uses
most of the grip (ABS, traction control, a launch or a stop on a low-friction road) and not at all
in gentle driving: on a dry road cruised at 0.3 g nothing tells 0.9 from 1.2.

Filter: per wheel a scalar Kalman filter on the road under it; the road changes along the way,
a random walk of ``road_rate_std`` (the 1-sigma grows from 0.03 to the validity bound 0.05 in
~4 s without new information). An innovation beyond 3 sigma (a new road) restarts the wheel at
the sample. The errors of a sample (the radius, the load where the payload sits, the tyre's
stiffness and shape) are common to every sample of an episode, so averaging does not shrink them:
the posterior variance is never taken below the sample's own. The load's 1-sigma is the vertical
force module's own (``load_rel_std``) and what an unknown payload's position does to it: the
payload (estimated mass - nominal + 2 sigma) anywhere within ``payload_x_std`` / ``payload_y_std``
(the CG is not estimated, item 3); so a heavy payload keeps a single wheel's value invalid. When
both wheels of an axle inform in the same sample, their summed force over their summed load feeds
an axle filter: the payload's left/right shift cancels, its shift along the car remains. When all
four inform (ABS or traction control on every wheel) the loads sum to m g wherever the payload
sits: the whole car's utilisation sum |F_x| / sum F_z feeds a vehicle filter with only the mass's
error (``total_load_rel_std``). Any wheel carrying more than its estimate plus 3 sigma
(sqrt(rho_x^2 + (a_y / g)^2)) proves the estimate low: it is raised to that lower bound with the
prior's 1-sigma (the road may be anything above), and so are its axle's and the whole car's.

Where no sample is taken: in a hard turn (|a_y| > ``max_lateral`` g: a wheel's own lateral force
and slip angle are unknown, the ellipse's share is guesswork), and until ``settle_s`` after a
slide (a_y - V_x r, low-passed over ``slide_filter_s``, past ``max_sideslip_accel``: the body's
sideslip changing, when neither the wheels nor V_x measure the speed along each wheel) or after
V_x or the yaw rate was lost. On these the campaign's spun runs had published wrong values.

Published (`published`): the vehicle's mu (the whole-car filter while it is the better, else the
axles' precision-weighted mean with the smaller variance and their spread) and each axle's (its
pair filter while it is the better, else the mean of its two wheels with the larger variance and
half their difference; one wheel learnt alone — a split road — leaves the axle unknown), each
with its 1-sigma and a flag: valid only while the 1-sigma is at most ``max_valid_std`` (so that 2
sigma is the required 0.1) and something was learnt since the last restart; otherwise the value is
held (or the prior) with a wide 1-sigma.
A lost input takes no sample (held, invalid as its 1-sigma grows). While valid the vehicle's mu
sets the slip filter's curve and gate (`road`) and the lateral split's limit (`known`).
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from ..errors import VehcanError

G = 9.81
_N_TABLE = 400


def _check(name: str, value: float, lo: float, hi: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (lo <= value <= hi):
        raise VehcanError(f"FrictionConfig.{name} = {value!r} is outside {lo}..{hi}")


@dataclass(frozen=True, kw_only=True)
class FrictionConfig:
    """Tuning of the friction estimator; one configuration for every road, car and manoeuvre."""

    slip_stiffness: float = 20.0     # 1/unit slip, k of the modal curve (the slip filter's)
    stiffness_rel_std: float = 0.15  # 1, spread of real tyres' k around it
    shape: float = 1.65              # 1, C of the modal curve (longitudinal passenger tyres)
    shape_low: float = 1.5           # 1, the range of C the 1-sigma allows for
    shape_high: float = 1.8          # 1
    radius_rel_std: float = 0.017    # 1, rolling radius against the spec (as the mass's, 3 %/sqrt 3)
    speed_std: float = 0.3           # m/s, V_x's 1-sigma is taken as at least the larger
    speed_rel_std: float = 0.02      # 1, of these two (V_x's valid-but-wrong bound)
    force_std: float = 150.0         # N, the longitudinal-force observer's 1-sigma
    load_rel_std: float = 0.04       # 1, a wheel's estimated load on the unladen car's CG
    payload_x_std: float = 0.9       # m, where a payload sits along the car (uniform over ~3 m)
    payload_y_std: float = 0.35      # m, and across it (uniform over ~1.2 m)
    total_load_rel_std: float = 0.03  # 1, the four loads' sum: m g (the mass's 1-sigma, the grade)
    max_lateral: float = 0.3         # 1, |a_y| / g above which a wheel's lateral share is unknown
    max_sideslip_accel: float = 1.0  # m/s^2, |a_y - V_x r| (low-passed) above this: a slide
    slide_filter_s: float = 0.5      # s, time constant of that low-pass (the yaw-rate noise x V_x)
    settle_s: float = 2.0            # s, no sample until this long after a slide or a lost V_x
    nonlinear_ratio: float = 1.5     # 1, a sample counts at |kappa| >= this * |rho| / k
    min_speed: float = 5.0           # m/s, below this kappa's denominator is too small
    min_load: float = 500.0          # N, below this (lift-off) rho says nothing
    min_force_ratio: float = 0.05    # 1, |rho| below this: no force, no curve
    prior: float = 0.8               # 1, mu before any information (mid-way dry to wet)
    prior_std: float = 0.4           # 1, its 1-sigma (0.1 ice .. 1.2 dry all within 1 sigma)
    road_rate_std: float = 0.02      # 1/sqrt(s), random walk of the road's friction along the way
    max_valid_std: float = 0.05      # 1, published valid only at or below this 1-sigma
    innovation_sigma: float = 3.0    # 1, a sample this many sigma off restarts the wheel
    max_dt: float = 0.1              # s

    def __post_init__(self) -> None:
        for name, lo, hi in (("slip_stiffness", 1.0, 100.0), ("stiffness_rel_std", 0.0, 0.9),
                             ("shape", 1.05, 1.95), ("shape_low", 1.05, 1.95),
                             ("shape_high", 1.05, 1.95), ("radius_rel_std", 0.0, 0.2),
                             ("speed_std", 0.0, 10.0), ("max_lateral", 0.0, 2.0),
                             ("max_sideslip_accel", 0.0, 50.0), ("slide_filter_s", 0.0, 10.0),
                             ("settle_s", 0.0, 60.0), ("speed_rel_std", 0.0, 0.5),
                             ("force_std", 0.0, 1e4), ("load_rel_std", 0.0, 1.0),
                             ("payload_x_std", 0.0, 5.0), ("payload_y_std", 0.0, 5.0),
                             ("total_load_rel_std", 0.0, 1.0), ("nonlinear_ratio", 1.0, 10.0),
                             ("min_speed", 0.5, 50.0), ("min_load", 0.0, 1e5),
                             ("min_force_ratio", 0.0, 1.0), ("prior", 0.05, 2.0),
                             ("prior_std", 0.01, 2.0), ("road_rate_std", 0.0, 1.0),
                             ("max_valid_std", 1e-3, 1.0), ("innovation_sigma", 1.0, 100.0),
                             ("max_dt", 1e-3, 1.0)):
            _check(name, getattr(self, name), lo, hi)
        if not self.shape_low <= self.shape <= self.shape_high:
            raise VehcanError(f"FrictionConfig: shape {self.shape} must lie in shape_low.."
                              f"shape_high ({self.shape_low}..{self.shape_high})")
        if self.max_valid_std >= self.prior_std:
            raise VehcanError("FrictionConfig.max_valid_std must be below prior_std (the prior "
                              "would be published valid)")


class _Curve:
    """The inversion of the modal curve for one shape factor C: with s = k |kappa| and
    y = |rho_x| / s in (0, 1), mu_x = s / (C tan t) where sin(C t) / (C tan t) = y, t in (0, pi/2)
    (the left side falls monotonically from 1 to 0 for C < 2). A table in t, read by bisection."""

    def __init__(self, shape: float) -> None:
        self.shape = shape
        self._t = [(i + 0.5) * (0.5 * math.pi) / _N_TABLE for i in range(_N_TABLE)]
        # the ratio rises along the list (t falls) so that bisect can read it
        self._t.reverse()
        self._y = [math.sin(shape * t) / (shape * math.tan(t)) for t in self._t]

    def mu_x(self, s: float, y: float) -> float:
        """mu_x of slip s = k |kappa| > 0 and ratio y = |rho_x| / s; NaN outside the table."""
        ys, ts = self._y, self._t
        i = bisect.bisect_left(ys, y)
        if i <= 0 or i >= len(ys):
            return math.nan
        f = (y - ys[i - 1]) / (ys[i] - ys[i - 1])
        t = ts[i - 1] + f * (ts[i] - ts[i - 1])
        return s / (self.shape * math.tan(t))


class _Wheel:
    """The scalar Kalman filter of the road under one wheel."""

    __slots__ = ("mu", "var", "learnt")

    def __init__(self, prior: float, prior_var: float) -> None:
        self.mu, self.var, self.learnt = prior, prior_var, False


class FrictionEstimator:
    """Road friction per wheel, axle (front, rear) and for the vehicle; see the module docstring."""

    @classmethod
    def for_vehicle(cls, vehicle, config: FrictionConfig | None = None, *,
                    gyro_var: float = 0.0) -> FrictionEstimator:
        return cls(wheel_radius=vehicle.wheel_radius_dynamic, track_front=vehicle.track_front,
                   track_rear=vehicle.track_rear, cg_to_front_axle=vehicle.cg_to_front_axle,
                   wheelbase=vehicle.cg_to_front_axle + vehicle.cg_to_rear_axle,
                   mass_nominal=vehicle.mass_nominal, config=config, gyro_var=gyro_var)

    def __init__(self, *, wheel_radius: float, track_front: float, track_rear: float,
                 cg_to_front_axle: float, wheelbase: float, mass_nominal: float,
                 config: FrictionConfig | None = None, gyro_var: float = 0.0) -> None:
        if not (isinstance(mass_nominal, (int, float)) and 100.0 <= mass_nominal <= 1e5):
            raise VehcanError(f"FrictionEstimator: mass_nominal = {mass_nominal!r} kg is outside "
                              "100..1e5")
        for name, value in (("wheel_radius", wheel_radius), ("track_front", track_front),
                            ("track_rear", track_rear), ("cg_to_front_axle", cg_to_front_axle),
                            ("wheelbase", wheelbase)):
            if not (isinstance(value, (int, float)) and 0.05 <= value <= 10.0):
                raise VehcanError(f"FrictionEstimator: {name} = {value!r} m is outside 0.05..10")
        c = self.config = config or FrictionConfig()
        self._r, self._a = float(wheel_radius), float(cg_to_front_axle)
        self._m0 = float(mass_nominal)
        # a wheel's load moves by this per kg of payload and per metre of its position's doubt
        self._load_shift = G * math.hypot(c.payload_x_std / wheelbase,
                                          c.payload_y_std / (0.5 * (track_front + track_rear))) / 2.0
        self._axle_shift = G * c.payload_x_std / wheelbase        # an axle's: along the car only
        self._y = (track_front / 2.0, -track_front / 2.0, track_rear / 2.0, -track_rear / 2.0)
        self._curves = {s: _Curve(s) for s in (c.shape, c.shape_low, c.shape_high)}
        self._prior_var, self._q = c.prior_std ** 2, c.road_rate_std ** 2
        self._max_var = c.max_valid_std ** 2
        #: (rad/s)^2, the yaw rate's noise (the strategy passes the learnt one on)
        self.gyro_var = float(gyro_var) if math.isfinite(gyro_var) and gyro_var >= 0.0 else 0.0
        self.reset()
        #: samples that informed a wheel or a group of them, and lower-bound raises, since construction
        self.samples = self.raised = 0

    def reset(self) -> None:
        c = self.config
        self.wheels = tuple(_Wheel(c.prior, self._prior_var) for _ in range(4))
        self.whole = _Wheel(c.prior, self._prior_var)     # all four wheels past the linear range
        self.pairs = (_Wheel(c.prior, self._prior_var), _Wheel(c.prior, self._prior_var))   # axles
        self._slide, self._calm = 0.0, 0.0   # low-passed a_y - V_x r (m/s^2); s since a slide

    # -- one sample ------------------------------------------------------------------------------
    def step(self, omega, fx, fx_valid, fz, vx: float, vx_std: float, vx_ok: bool,
             yaw_rate: float, delta: tuple, ay: float, mass: tuple, dt: float) -> None:
        """``omega`` (4,) rad/s, ``fx`` (4,) N with ``fx_valid``, ``fz`` (4,) N, ``vx`` m/s and its
        1-sigma (NaN: none; taken as at least max(``speed_std``, ``speed_rel_std`` V_x)),
        ``vx_ok``, ``yaw_rate`` rad/s (not finite: unknown, no sample), ``delta`` (d_FL, d_FR)
        rad (not finite: unknown, no front-wheel sample), ``ay`` m/s^2 road frame, ``mass``
        (estimate, 1-sigma) kg, ``dt`` s."""
        c = self.config
        dt = min(max(float(dt), 0.0), c.max_dt)
        for wheel in (*self.wheels, *self.pairs, self.whole):
            wheel.var = min(wheel.var + self._q * dt, self._prior_var)
        if not (vx_ok and math.isfinite(vx) and math.isfinite(ay) and math.isfinite(yaw_rate)):
            self._calm = 0.0              # a lost speed or yaw rate: a slide cannot be ruled out
            return
        # a slide: the body's sideslip changes (a_y - V_x r = V_x dbeta/dt); once sliding, the
        # wheels' speeds and V_x no longer measure the speed along each wheel for a while
        self._slide += (ay - vx * yaw_rate - self._slide) * min(dt / max(c.slide_filter_s, 1e-3), 1.0)
        self._calm = 0.0 if abs(self._slide) > c.max_sideslip_accel else self._calm + dt
        if vx < c.min_speed:
            return
        r_z = yaw_rate
        rho_y = abs(ay) / G
        # in a hard turn or a slide a wheel's own lateral force and slip angle are unknown: the
        # vehicle's a_y says too little of either to take the lateral share off the ellipse
        samples_ok = rho_y <= c.max_lateral and self._calm >= c.settle_s
        v_std = max(vx_std if math.isfinite(vx_std) else 0.0, c.speed_std, c.speed_rel_std * abs(vx))
        y_std = tuple(math.sqrt(self.gyro_var) * y for y in self._y)   # yaw-rate noise at each wheel
        # the load's error: the estimator's own, and the payload's position (not estimated, item 3)
        payload = abs(mass[0] - self._m0) + 2.0 * mass[1] if all(map(math.isfinite, mass)) else self._m0
        shift = self._load_shift * payload
        past = []          # (|kappa|, its 1-sigma, |F_x|, F_z, driving, wheel) of informing wheels
        for i in range(4):
            load = fz[i]
            if not (fx_valid[i] and math.isfinite(load) and load >= c.min_load
                    and math.isfinite(fx[i]) and math.isfinite(omega[i])):
                continue
            wheel = self.wheels[i]
            rho = fx[i] / load
            rho_std = math.hypot(c.force_std / load, rho * math.hypot(c.load_rel_std, shift / load))
            combined = math.hypot(rho, rho_y)
            if combined - 3.0 * rho_std > wheel.mu + 3.0 * math.sqrt(wheel.var):
                # this wheel carries more than the road was thought to give: at least this much
                wheel.mu, wheel.var, wheel.learnt = combined, self._prior_var, False
                for group in (self.pairs[i // 2], self.whole):
                    if group.mu < combined:
                        group.mu, group.var, group.learnt = combined, self._prior_var, False
                self.raised += 1
                continue
            if not samples_ok:
                continue
            v_w = vx - r_z * self._y[i]
            if i < 2:
                if not math.isfinite(delta[i]):
                    continue              # the steering angle lost: a front wheel's heading
                v_w = v_w * math.cos(delta[i]) + r_z * self._a * math.sin(delta[i])
            if abs(v_w) < c.min_speed:
                continue
            kappa = (omega[i] * self._r - v_w) / abs(v_w)
            k_std = math.hypot(c.radius_rel_std * (1.0 + kappa), math.hypot(v_std, y_std[i]) / abs(v_w))
            if (abs(rho) < c.min_force_ratio or kappa * rho <= 0.0
                    or abs(kappa) < c.nonlinear_ratio * abs(rho) / c.slip_stiffness
                    or abs(kappa) < 3.0 * k_std):
                continue
            sample = self._invert(abs(kappa), abs(rho), rho_y, k_std, rho_std)
            if sample is not None:
                self._update(wheel, *sample)
                past.append((abs(kappa), k_std, abs(fx[i]), load, kappa > 0.0, i))
        for a, target in enumerate(self.pairs):
            pair = [p for p in past if p[5] // 2 == a]
            if len(pair) == 2 and pair[0][4] == pair[1][4]:
                # both wheels of the axle the same way: their loads' left/right shift cancels,
                # what the payload's position along the car does to the axle's load remains
                self._pooled(pair, target, rho_y, lambda load: math.hypot(
                    c.load_rel_std, self._axle_shift * payload / load))
        if len(past) == 4 and len({p[4] for p in past}) == 1:
            # every wheel past its linear range the same way: their loads sum to m g whatever
            # the payload's position, so the whole car's utilisation knows no CG error
            self._pooled(past, self.whole, rho_y, lambda load: c.total_load_rel_std)

    def _pooled(self, past: list, target: _Wheel, rho_y: float, load_rel) -> None:
        """One sample of the wheels in ``past`` together: their forces over their loads summed,
        the load's relative 1-sigma ``load_rel(summed load)``."""
        n = len(past)
        kappa, k_std = sum(p[0] for p in past) / n, sum(p[1] for p in past) / n
        load = sum(p[3] for p in past)
        rho = sum(p[2] for p in past) / load
        rho_std = math.hypot(math.sqrt(n) * self.config.force_std / load, rho * load_rel(load))
        sample = self._invert(kappa, rho, rho_y, k_std, rho_std)
        if sample is not None:
            self._update(target, *sample)

    def _mu(self, kappa: float, rho: float, rho_y: float, stiffness: float, shape: float) -> float:
        """mu of one (kappa, rho_x) pair on the modal curve (NaN: no solution: linear range)."""
        s = stiffness * kappa
        if s <= 0.0 or rho <= 0.0:
            return math.nan
        mu_x = self._curves[shape].mu_x(s, rho / s)
        return math.hypot(mu_x, rho_y)

    def _invert(self, kappa: float, rho: float, rho_y: float, k_std: float,
                rho_std: float) -> tuple[float, float] | None:
        """(mu, variance) of one sample, or None when it carries no information (the curve cannot
        be inverted at the sample or at its 1-sigma points). Every part of the variance is common
        to the samples of an episode (the radius, the load where the payload sits, the tyre's
        stiffness and shape), so `_update` does not average it away."""
        c = self.config
        k, shape = c.slip_stiffness, c.shape
        mu = self._mu(kappa, rho, rho_y, k, shape)
        if not math.isfinite(mu):
            return None
        # (kappa, rho, k, C) at each input's 1-sigma points, in pairs; then the shape's two ends
        points = ((kappa + k_std, rho, k, shape), (max(kappa - k_std, 1e-6), rho, k, shape),
                  (kappa, rho + rho_std, k, shape), (kappa, max(rho - rho_std, 1e-6), k, shape),
                  (kappa, rho, k * (1.0 + c.stiffness_rel_std), shape),
                  (kappa, rho, k * (1.0 - c.stiffness_rel_std), shape),
                  (kappa, rho, k, c.shape_low), (kappa, rho, k, c.shape_high))
        half = []
        for kappa_i, rho_i, k_i, shape_i in points:
            m = self._mu(kappa_i, rho_i, rho_y, k_i, shape_i)
            if not math.isfinite(m):
                return None          # a 1-sigma point in the linear range: no information
            half.append(m - mu)
        d_kappa = 0.5 * (abs(half[0]) + abs(half[1]))
        d_rho = 0.5 * (abs(half[2]) + abs(half[3]))
        d_k = 0.5 * (abs(half[4]) + abs(half[5]))
        d_c = max(abs(half[6]), abs(half[7])) / math.sqrt(3.0)    # uniform over the C range
        return mu, d_kappa * d_kappa + d_rho * d_rho + d_k * d_k + d_c * d_c

    def _update(self, wheel: _Wheel, mu: float, var: float) -> None:
        self.samples += 1
        nu = mu - wheel.mu
        if wheel.learnt and nu * nu > self.config.innovation_sigma ** 2 * (wheel.var + var):
            wheel.mu, wheel.var = mu, var          # another road: start over from this sample
            return
        gain = wheel.var / (wheel.var + var)
        prior_var = wheel.var
        wheel.mu += gain * nu
        # the errors are common to the episode's samples: never below the sample's own variance
        wheel.var = max((1.0 - gain) * prior_var, min(prior_var, var))
        wheel.learnt = True

    # -- outputs ---------------------------------------------------------------------------------
    def axle(self, i: int) -> tuple[float, float, float]:
        """(mu, variance, learnt) of axle ``i`` (0 front, 1 rear): from the samples with both its
        wheels past the linear range while they are the better, else the mean of its two wheels'
        roads, with the larger variance and half their difference; with one wheel learnt, the
        other's road is unknown (a split road): that wheel's value with the prior's variance."""
        left, right, pair = self.wheels[2 * i], self.wheels[2 * i + 1], self.pairs[i]
        if pair.learnt and (not (left.learnt and right.learnt)
                            or pair.var <= max(left.var, right.var)):
            return pair.mu, pair.var, True
        if left.learnt and right.learnt:
            half = 0.5 * (left.mu - right.mu)
            return 0.5 * (left.mu + right.mu), max(left.var, right.var) + half * half, True
        w = left if left.learnt or (not right.learnt and left.var <= right.var) else right
        return w.mu, self._prior_var, False

    def vehicle(self) -> tuple[float, float, bool]:
        """(mu, variance, learnt) of the vehicle: from the samples with every wheel past its
        linear range while they are the better; else the learnt axles' precision-weighted mean
        with the smaller of their variances (their errors are common) and their spread."""
        axles = [self.axle(0), self.axle(1)]
        if self.whole.learnt and all(self.whole.var <= a[1] for a in axles):
            return self.whole.mu, self.whole.var, True
        learnt = [a for a in axles if a[2]]
        if not learnt:
            return min(axles, key=lambda a: a[1])
        w = [1.0 / a[1] for a in learnt]
        mu = sum(wi * a[0] for wi, a in zip(w, learnt)) / sum(w)
        var = min(a[1] for a in learnt) + sum(wi * (a[0] - mu) ** 2 for wi, a in zip(w, learnt)) / sum(w)
        return mu, var, True

    def road(self) -> tuple[float, float] | None:
        """The vehicle's (mu, mu - 2 sigma: the lowest road it allows) while valid, else None."""
        mu, var, learnt = self.vehicle()
        return (mu, max(mu - 2.0 * math.sqrt(var), 0.0)) if learnt and var <= self._max_var else None

    def known(self) -> float:
        """The vehicle's mu while valid, else NaN (the road is not known)."""
        mu, var, learnt = self.vehicle()
        return mu if learnt and var <= self._max_var else math.nan

    def published(self) -> tuple:
        """The values of `vehcan.estimators.values.FRICTION_FIELDS`: (mu, mu_front, mu_rear,
        their flags, their 1-sigmas), the vehicle's first; values held where not valid."""
        out = (self.vehicle(), self.axle(0), self.axle(1))
        ok = tuple(bool(learnt) and var <= self._max_var for _, var, learnt in out)
        return (*(mu for mu, _, _ in out), *ok, *(math.sqrt(var) for _, var, _ in out))
