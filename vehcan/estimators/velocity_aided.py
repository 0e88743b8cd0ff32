"""Accelerometer-aided longitudinal velocity of the CG: V_x through all-wheel slip.

The wheel-based estimates of `velocity` need at least one wheel that rolls: when every wheel
spins (all-wheel drive on ice, traction control holding slip) or locks (ABS at low mu, split-mu),
each w r / (1 + lambda_hat) is off by the slip the slip filter cannot see (its modal curve is the
mu = 1 one, so at mu 0.3 a wheel at slip 0.28 reads ~0.012). The car's acceleration is measured
independently of the tyres, so here a two-state Kalman filter integrates it and takes the wheels
as measurements only while they are believable.

State x = [u, b]: u m/s, the CG's longitudinal velocity; b m/s^2, the slowly varying part of the
error of the road-frame specific force a_x,road (`Strategy`'s ``ax_road``): accelerometer bias
and its drift, the road grade (an accelerometer reads specific force, so g sin(grade) is in it),
static body pitch from payload sag and the slow error of the pitch observer.

Process (body axes: a_x = u_dot - v r_z, so u_dot = a_x + v r_z)::

    u_k = u_k-1 + (a_x,road - b + v r_z) dt           b_k = b_k-1 + w_b
    Q_uu = sigma_a^2 dt^2 + 2 tau_c (((beta u)^2 + (rho v)^2) r_z^2 + (g sigma_theta)^2) dt
    Q_bb = q_b dt

- v: the lateral velocity from the same kinematics, v_dot = a_y,road - u r_z, integrated with a
  leak of ``lateral_leak_s`` (1 s) against the drift of a gyro bias (0.005 rad/s x 15 m/s) and of
  a road bank (5 deg puts 0.85 m/s^2 on a_y): it keeps the bulk of v r_z in a lane change and
  loses part of a long slide, hence rho = ``lateral_rel_std`` (50 %) of it in the noise, and
  beta = ``sideslip_std`` (2 deg, ordinary driving) for what the leak has taken.
- sigma_a^2 = ``sensors.accel_var`` (config): the white noise of one a_x sample over one step.
  g sigma_theta: the pitch observer's own 1-sigma (it corrects a_x for pitch). The v r_z and pitch
  errors are slow (manoeuvre and body-pitch time scales, ``correlation_s`` = 0.5 s), so they
  enter as a random walk of density 2 tau_c sigma^2, which integrates like the coloured error over
  times longer than tau_c.
- q_b = ``bias_rate_std``^2 / ``bias_rate_window_s``: b may change by ``bias_rate_std``
  (0.1 m/s^2: 1 % of grade, or the campaign's worst sensor drift of 0.003 m/s^3 for 30 s) in
  10 s of driving. Faster grade changes (a sharp crest) break this bound: it is an assumption,
  and the dead-reckoned speed's 1-sigma is only as honest as it. b is bounded by 2 prior sigma
  (1 m/s^2: a grade steeper than 10 % is not a bias), and an update that would take it beyond
  is refused (``implausible`` counts them): wheels that need such a b slip together, as the four
  of an all-wheel-drive car do when traction control holds them at 30-50 % slip on a low-mu
  launch from rest (b not yet learnt: each wheel accelerates 1.3-1.8 m/s^2 faster than the car,
  close to the 1.5 m/s^2 of test 1 below). The filter then integrates on and goes out invalid
  when its 1-sigma passes its bound. A smaller common slip (10 % at 2.7 m/s^2 asks for b
  = -0.27 m/s^2) is indistinguishable from a bias with this sensor set, and is learnt as one.

Measurement: each wheel's speed moved to the CG, z_i = w_i r c_i / (1 + lambda_i) + r_z y_i (c_i the
cosine of the road-wheel angle, y_i the wheel's lateral position; lambda_i the slip filter's value
where it is valid and small, else 0), z = mean of the wheels used, H = [1, 0]::

    R = r^2 sigma_w^2 / n + sigma_r^2 ybar^2 + u^2 (lambda_res^2 + mean sigma_lambda_i^2)

- r^2 sigma_w^2 / n: wheel-speed noise (``sensors.wheel_speed_var``), independent per wheel.
- sigma_r ybar: gyro noise (``sensors.gyro_var``) through the yaw transfer; it cancels in a
  left/right pair (ybar = mean lateral position of the wheels used).
- lambda_res (``slip_residual`` 0.5 %): slip a rolling tyre keeps after the slip correction: the
  modal curve's slip stiffness (k = 20) is within +-25 % of a passenger tyre's (15-25), times the
  ~2 % slip of a tyre at 0.4 g. sigma_lambda_i: the slip filter's 1-sigma (``unknown_slip_std``,
  1.5 %, without a slip estimate). Slip errors are common to the wheels (same tyres, same
  manoeuvre): not divided by n.

Trust tests per wheel (acceleration, slip, innovation gate, not seen at its road's peak), the
freely rolling wheel that outranks the integrated speed, and a slide: `velocity_aided_config`'s
docstring, beside their thresholds.

With no wheel left the filter integrates a_x,road - b + v r_z: from the last update,
P_uu(t) = P_uu - 2 P_ub t + P_bb t^2 + q_b t^3 / 3 + (the white terms) t. The estimate is
published as valid while sqrt(P_uu) <= max(``std_abs``, ``std_rel`` |u|) (0.3 m/s or 2 % of
speed, the paper's V_x accuracy); beyond that it goes out invalid, and comes back with the first
freely rolling wheel. With b learnt to 0.05 m/s^2 that is ~5 s of dead reckoning at 15 m/s.

Observability of b (`style.md` rule 13), and b measured at a standstill (u = 0: a standing car's
a_x,road is b itself; guarded against what only looks like one): `velocity_rest`'s docstring.

Without the accelerometer (lost, implausible) or before the first wheel estimate the output is
the wheel-based estimate handed in (`VelocityEstimator`'s slip-aware one; valid only while a wheel
has a slip bound and is not at its peak) and ``std`` is NaN; the filter restarts from the wheels
when a_x returns. A non-finite state restarts it from the data.
Plain Python floats per step (numpy's per-call cost would dominate a 2-state filter).
"""
from __future__ import annotations

import math
from collections import deque

from ..errors import VehcanError
from .velocity_aided_config import AidedVelocityConfig
from .velocity_rest import Standstill

__all__ = ["AidedVelocityConfig", "AidedVelocityEstimator"]

_G = 9.80665  # m/s^2


class AidedVelocityEstimator(Standstill):
    """V_x from a_x,road integrated and corrected by the wheels that roll; arrays of four are
    tuples of Python floats / bools, order FL FR RL RR.

    Parameters: ``wheel_radius`` m (dynamic), ``track_front`` / ``track_rear`` m, ``accel_var``
    (m/s^2)^2, ``wheel_speed_var`` (rad/s)^2, ``gyro_var`` (rad/s)^2 (of ``[sensors]``),
    ``radius_tolerance`` (1, the radius's relative 1-sigma), ``config``. After each step: ``std``
    m/s (the filter's; NaN while not running), ``fallback_rel`` (of |u|, the handed-out wheel
    speed's 1-sigma; `publication` adds the radius), ``bias``, ``bias_std`` m/s^2, ``used`` (4,).
    """

    @classmethod
    def for_vehicle(cls, vehicle, sensors, config: AidedVelocityConfig, *,
                    radius_tolerance: float = 0.0) -> AidedVelocityEstimator:
        """The estimator of a `VehicleConfig` with the noise of its `SensorConfig`."""
        return cls(wheel_radius=vehicle.wheel_radius_dynamic, track_front=vehicle.track_front,
                   track_rear=vehicle.track_rear, accel_var=sensors.accel_var,
                   wheel_speed_var=sensors.wheel_speed_var, gyro_var=sensors.gyro_var,
                   radius_tolerance=radius_tolerance, config=config)

    def __init__(self, *, wheel_radius: float, track_front: float, track_rear: float,
                 accel_var: float, wheel_speed_var: float, gyro_var: float,
                 radius_tolerance: float = 0.0,
                 config: AidedVelocityConfig = AidedVelocityConfig()) -> None:
        for name, value in (("wheel_radius", wheel_radius), ("track_front", track_front),
                            ("track_rear", track_rear), ("accel_var", accel_var),
                            ("wheel_speed_var", wheel_speed_var), ("gyro_var", gyro_var)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise VehcanError(f"AidedVelocityEstimator: {name} = {value!r} must be positive")
        if not (math.isfinite(radius_tolerance) and radius_tolerance >= 0.0):
            raise VehcanError(f"AidedVelocityEstimator: radius_tolerance = {radius_tolerance!r} "
                              "must be a 1-sigma >= 0")
        c = config
        self.config = c
        self.radius_tolerance = float(radius_tolerance)
        #: of |u|, the wheel-based fallback's 1-sigma (besides the radius): set per step
        self.fallback_rel = c.unknown_slip_std
        self._r = float(wheel_radius)
        self._y = (track_front / 2.0, -track_front / 2.0, track_rear / 2.0, -track_rear / 2.0)
        self._accel_var = float(accel_var)
        self._w_var = float(wheel_speed_var) * self._r ** 2
        self._gyro_var = float(gyro_var)
        self._q_b = c.bias_rate_std ** 2 / c.bias_rate_window_s
        self._v_offset = c.lateral_bias_std * c.lateral_leak_s   # m/s, v_y an a_y offset holds
        # the trust tests' constants, read every sample
        self._k = (c.max_accel_mismatch, c.unknown_slip_std, c.max_rolling_slip,
                   c.max_slip_correction, c.free_rolling_utilisation, c.slip_residual ** 2,
                   c.gate ** 2, c.slip_min_speed)
        self._b, self._pbb, self._running = 0.0, c.bias_prior_std ** 2, False
        self._u = self._v = self._puu = self._pub = 0.0
        self.std, self.used, self.resets = math.nan, (False,) * 4, 0
        self.implausible = 0      # updates refused: the wheels would need b beyond its bound
        self._peak = 0            # bit i: wheel i seen at its road's peak (trust test 4)
        self._runs = [0, 0, 0, 0]  # samples in a row each wheel has spun up / locked
        self._gain = [0.0] * 4     # m/s it has gained on the car (in its force's sense) in them
        self._disagree_s = 0.0     # s every believed wheel has been outside the gate together
        self.wheel_speed = 0.0     # m/s, |speed| of the wheels last updated from
        self._moved = False       # a wheel has turned since start: a stop must settle first
        self._rest_s = 0.0        # s every wheel has been at rest
        self._rest_ax: deque = deque()   # a_x,road of the rest so far, the newest last

    @property
    def at_peak(self) -> tuple:
        """(4,) the wheels seen spinning up or locking and not rolling freely since (trust test 4):
        their slip is past what any curve bounds."""
        return _MASKS[self._peak]

    @property
    def peak(self) -> bool:
        """Every wheel `at_peak` (all four spun up together, as under traction control on a
        low-mu launch, and none has rolled freely since): the tyre forces of such a launch are
        no data for the mass, which waits. (One wheel alone is not enough: in a dry slalom a
        wheel's w_dot leaves the body's a_x by the yaw acceleration times its half-track.)"""
        return self._peak == 15

    @property
    def bias(self) -> float:
        return self._b

    @property
    def bias_std(self) -> float:
        return math.sqrt(self._pbb)

    def step(self, omega: tuple, omega_dot: tuple, omega_dot_ok: tuple, wheel_ok: tuple,
             slip: tuple, slip_std: tuple, slip_valid: tuple, fx: tuple, fx_valid: tuple,
             fz: tuple, yaw_rate: float, ay_road: float,
             cos_front: tuple[float, float], ax_road: float, ax_ok: bool, pitch_std: float,
             vx_wheels: float, vx_wheels_ok: bool, dt: float) -> tuple[float, bool]:
        """One sample. omega (4,) rad/s; omega_dot (4,) rad/s^2 from the force observer, usable
        where omega_dot_ok; wheel_ok (4,) the wheels whose speed may be used at all; slip, slip_std
        (4,) 1 (published) and slip_valid (4,) from `SlipEstimator`; fx, fx_valid, fz (4,) N, the
        wheel forces (their ratio tells a freely rolling wheel); yaw_rate rad/s (0 if unknown);
        ay_road m/s^2 (for v_y); cos_front (2,) of the front road-wheel angles; ax_road m/s^2,
        ax_ok; pitch_std rad; vx_wheels, vx_wheels_ok the wheel-based estimate (the fallback);
        dt s. Returns (vx m/s, valid). Never raises on data, never returns NaN as valid."""
        c, isfinite = self.config, math.isfinite
        if not (isfinite(dt) and dt > 0.0):
            dt = 0.01
        if not (ax_ok and isfinite(ax_road)):
            # no accelerometer: the wheels alone; b held, its uncertainty grows
            self._running = False
            self._pbb = min(self._pbb + self._q_b * dt, c.bias_prior_std ** 2)
            self.std, self.used = math.nan, (False,) * 4
            self.fallback_rel = c.unknown_slip_std     # (no load known: no slip bound needed)
            return vx_wheels, bool(vx_wheels_ok) and isfinite(vx_wheels) and self._peak != 15
        r, y = self._r, self._y
        if self._standstill(omega, wheel_ok, dt):
            self._peak = 0                       # a standing wheel is at no peak
            at_rest = self._at_rest(ax_road, pitch_std, dt)
            if at_rest is not None:
                return at_rest
        rz = yaw_rate if isfinite(yaw_rate) else 0.0
        cf = (cos_front[0], cos_front[1], 1.0, 1.0)
        running = self._running
        u, b, v = self._u, self._b, self._v
        # v_y from v_dot = a_y - u r_z, leaky (gyro bias, bank); also while not running (a slide)
        u_ref = u if running else (vx_wheels if isfinite(vx_wheels) else 0.0)
        ay = ay_road if isfinite(ay_road) else 0.0
        v_new = v + (ay - u_ref * rz - v / c.lateral_leak_s) * dt
        self._v = v_new if isfinite(v_new) else 0.0
        if abs(self._v) > c.slide_ratio * max(abs(u_ref), 1.0) + self._v_offset:
            # a slide: v_y r_z known to ~50 %: the wheels alone until it ends, then a restart
            self._running = False
            self.std, self.used = math.nan, (False,) * 4
            self.fallback_rel = c.slide_speed_std
            # (valid only with a wheel that rolls freely: a driven wheel of a sliding car spins)
            free = any(ok and f > 0.0 and abs(x) <= c.free_rolling_utilisation * f
                       for ok, x, f in zip(fx_valid, fx, fz))
            return vx_wheels, free and _handed_out(vx_wheels, vx_wheels_ok, slip_std, self._peak)
        lim = max(c.std_abs, c.std_rel * abs(u))
        # a filter beyond its bound restarts from the wheels it may believe (config docstring)
        lost = running and self._puu > lim * lim
        puu, pub, pbb = self._puu, self._pub, self._pbb
        if running:
            # 1. predict: u += (a - b + v r) dt, b random walk; P = F P F' + Q, F = [[1, -dt], [0, 1]]
            ps = pitch_std if isfinite(pitch_std) else 0.0
            slow = ((c.sideslip_std * u) ** 2 + (c.lateral_rel_std * v) ** 2) * rz * rz \
                + (_G * ps) ** 2
            u = u + (ax_road - b + v * rz) * dt
            puu = puu - 2.0 * dt * pub + dt * dt * pbb + self._accel_var * dt * dt \
                + 2.0 * c.correlation_s * slow * dt
            pub = pub - dt * pbb
            pbb = pbb + self._q_b * dt
        b_max = 2.0 * c.bias_prior_std     # b physically bounded (grade, static pitch, bias)
        b = min(max(b, -b_max), b_max)
        a_car = ax_road - b
        # 2. the wheels' CG speeds, the trust tests; sums of those in the gate (g*), believed (f*)
        (max_mis, unknown_s, max_roll, max_corr, free_util, base, gate2, min_speed) = self._k
        w_var, g_var = self._w_var, self._gyro_var
        gn, gz, gy, gs, gteach, gmask = 0, 0.0, 0.0, 0.0, False, 0
        fn, fz_, fy, fs, fmask = 0, 0.0, 0.0, 0.0, 0
        outside = False                          # a freely rolling wheel outside the gate
        peak, peak_n, peak_mis = self._peak, c.peak_samples, c.peak_accel_mismatch
        side, agree = 0, False      # believed wheels outside the gate (+1 above, -1 below), inside
        axle = [0.5 * r * (omega_dot[j] + omega_dot[j + 1]) - a_car   # a yaw cancels in the mean
                if omega_dot_ok[j] and omega_dot_ok[j + 1] else 0.0 for j in (0, 2)]
        for i in range(4):
            w = omega[i]
            if not (wheel_ok[i] and isfinite(w) and isfinite(cf[i])):
                continue
            # |F_x| / F_z <= free_util: rolls freely (not known to with an unknown force, or an
            # unknown acceleration: at a launch the tyre force lags while it spins up)
            fi, fzi = fx[i], fz[i]
            rolls = (fx_valid[i] and omega_dot_ok[i] and isfinite(fi) and isfinite(fzi)
                     and fzi > 0.0 and abs(fi) <= free_util * fzi)
            if omega_dot_ok[i]:
                wd = omega_dot[i]
                if not (isfinite(wd) and abs(wd * r - a_car) <= max_mis):
                    # spinning up under a driving force, or locking under a braking one, for
                    # peak_samples in a row: at its road's peak (not an observer's transient)
                    runs = self._runs
                    over = (wd * r - a_car) * fi        # > 0: with the force (test 4)
                    if not rolls and isfinite(wd) and over > max_mis * abs(fi) and (
                            over > peak_mis * abs(fi) or axle[i >> 1] * fi > max_mis * abs(fi)):
                        runs[i] += 1
                        self._gain[i] += abs(wd * r - a_car) * dt
                        if runs[i] >= peak_n or self._gain[i] >= c.peak_speed_gain:
                            peak |= 1 << i
                    else:
                        runs[i], self._gain[i] = 0, 0.0
                    continue
                self._runs[i], self._gain[i] = 0, 0.0
            if rolls:
                peak &= ~(1 << i)
            elif peak >> i & 1 or not isfinite(slip_std[i]):
                continue      # seen at its peak and not rolling freely since; or no slip bound
            lam, s_lam = 0.0, unknown_s
            if slip_valid[i]:
                li = slip[i]
                if isfinite(li):
                    if abs(li) > max_roll:
                        continue
                    if abs(li) <= max_corr:
                        lam, s_lam = li, slip_std[i]
            yi = y[i]
            z = w * r * cf[i] / (1.0 + lam) + rz * yi
            s2 = base + s_lam * s_lam
            # a restart takes the wheels that roll freely, or whose slip the slip filter bounds
            # (valid, at speed, never seen at its peak since it last rolled freely: test 4)
            believed = rolls or (slip_valid[i] and abs(z) >= min_speed)
            if believed:
                fn, fz_, fy, fs, fmask = fn + 1, fz_ + z, fy + yi, fs + s2, fmask | (1 << i)
            # a loaded wheel's slip speed at walking pace is unbounded (the slip filter holds
            # lambda = 0 there): it is no measurement of a running filter's u
            if running and not rolls and abs(z) < min_speed:
                continue
            if running:
                nu = z - u
                if nu * nu > gate2 * (puu + w_var + g_var * yi * yi + u * u * s2):
                    outside = outside or rolls
                    if believed:
                        side += 1 if nu > 0.0 else -1
                    continue
                agree = agree or believed
            # a loaded wheel teaches b only where its slip ratio means something (steady slip
            # biases b by lambda a_x at most)
            gn, gz, gy, gs, gmask = gn + 1, gz + z, gy + yi, gs + s2, gmask | (1 << i)
            gteach = gteach or rolls or abs(z) >= min_speed
        # a freely rolling wheel outside the gate, or a lost filter: restart from the believed
        # wheels (none: no update, it integrates on)
        self._peak = peak
        # every believed wheel (two or more) outside the gate on the same side for
        # disagree_s: it is b that is wrong (config docstring, test 3): restart, b reopened
        together = running and fn >= 2 and not agree and abs(side) == fn
        self._disagree_s = self._disagree_s + dt if together else 0.0
        if self._disagree_s >= c.disagree_s:
            outside, self._disagree_s = True, 0.0
            pbb, pub = max(pbb, c.bias_prior_std ** 2), 0.0
        restart = (outside or lost) and fn > 0
        if restart:
            pick, mask = (fn, fz_, fy, fs, True), fmask
        elif lost:
            pick, mask = (0, 0.0, 0.0, 0.0, False), 0
        else:
            pick, mask = (gn, gz, gy, gs, gteach), gmask
        self.used = _MASKS[mask]
        n = pick[0]
        if n:
            z = pick[1] / n
            self.wheel_speed = abs(z)    # the radius's error the state now carries: e |z|
            ybar = pick[2] / n
            ref = abs(u) if running and not restart else abs(z)
            white = w_var / n + g_var * ybar * ybar
            slip_var = ref * ref * pick[3] / n
            if not running or restart:
                # 0. (re)start from the wheels; b and P_bb carry on (the same sensor)
                u, puu, pub, running = z, white + slip_var, 0.0, True
            else:
                # 3. update with H = [1, 0]: S = P_uu + R, K = P H' / S, P = (I - K H) P.
                # Without a wheel that teaches b, b is only considered (Schmidt, K_b = 0: then
                # P_ub = (1 - K_u) P_ub and P_bb unchanged, as below)
                s = puu + white + slip_var
                k_u, k_b = puu / s, (pub / s if pick[4] else 0.0)
                nu = z - u
                b_new = b + k_b * nu
                if abs(b_new) > b_max:
                    # the wheels would need a b no grade, pitch or sensor gives: they all slip
                    # together (traction control, ABS at low mu); no update, u integrates on
                    self.implausible += 1
                    self.used = _MASKS[0]
                else:
                    u, b = u + k_u * nu, b_new
                    puu, pub, pbb = puu - k_u * puu, pub - k_u * pub, pbb - k_b * pub
        if not running:
            self.std = math.nan
            self.fallback_rel = c.unknown_slip_std
            return vx_wheels, _handed_out(vx_wheels, vx_wheels_ok, slip_std, peak)
        # 4. health: a non-finite or non-positive-definite state restarts from the data
        if not (isfinite(u) and isfinite(b) and isfinite(puu) and isfinite(pub) and isfinite(pbb)
                and puu > 0.0 and pbb > 0.0 and pub * pub <= puu * pbb * (1.0 + 1e-9)):
            self.reset()
            return math.nan, False
        self._u, self._b, self._puu, self._pub, self._pbb = u, b, puu, pub, pbb
        self._running = True
        std = math.sqrt(puu)
        self.std = std
        return u, std <= max(c.std_abs, c.std_rel * abs(u))

    def set_noise(self, *, accel_var: float) -> None:
        """The accelerometer's white-noise variance (m/s^2)^2, learnt (`sensor_noise`)."""
        if math.isfinite(accel_var) and accel_var > 0.0:
            self._accel_var = float(accel_var)

    def reset(self) -> None:
        """Forget the state (and the bias): the next sample with a wheel restarts the filter."""
        c = self.config
        self._running = False
        self._u = self._v = self._puu = self._pub = 0.0
        self._b, self._pbb = 0.0, c.bias_prior_std ** 2
        self._rest_ax.clear()
        self._peak = 0
        self.std = math.nan
        self.used = (False,) * 4
        self.resets += 1


def _handed_out(vx: float, ok: bool, slip_std: tuple, peak: int) -> bool:
    """The validity of the wheel-based speed ``vx`` handed out without the filter: its own, and a
    wheel whose slip has a bound (its force below the lowest road's peak) and that has not been
    seen at its peak (bit i of ``peak``)."""
    return bool(ok) and math.isfinite(vx) and any(
        math.isfinite(s) and not peak >> i & 1 for i, s in enumerate(slip_std))


#: the (4,) flags of the wheels used, by bit mask (bit i: wheel i)
_MASKS = tuple(tuple(bool(m >> i & 1) for i in range(4)) for m in range(16))
