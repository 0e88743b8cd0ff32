"""Lateral tyre force per wheel from a UKF on the yaw-plane model (Figure 1, fourth module).

Approach of Rezaeian et al. (2015) as used by Rawash et al. (2018): a bicycle-type yaw-plane model
whose axle lateral forces are random walks, so no tyre model and no road friction enter.

State (``S``):  x = [r, F_yf, F_yr, C_f, C_r]
    r     rad/s  yaw rate (+ left, ISO 8855)
    F_yf  N      sum of the two front wheels' lateral forces, each in its own wheel frame
    F_yr  N      the same for the rear axle
    C_f   N/rad  front axle tangent stiffness dF_yf/d(alpha_f), learnt online, starts at 0
    C_r   N/rad  the same for the rear axle

Force model: slip-angle *rates* from kinematics, gains learnt. v_y itself is unobservable without a
tyre model, but the rates of the axle slip angles are not: with alpha_f = delta - (v_y + a r)/v_x,
alpha_r = -(v_y - b r)/v_x and dv_y/dt = a_y - r v_x (the lateral balance),

    d(alpha_f)/dt = d(delta)/dt - (a_y - r v_x)/v_x - a (dr/dt)/v_x
    d(alpha_r)/dt =             - (a_y - r v_x)/v_x + b (dr/dt)/v_x

(v_x held over the sample), every term of which the filter has: delta measured, a_y = sum(F_y)/m and
dr/dt = M_z/I_z from the states, v_x an input. Each axle force then moves as
dF_y/dt = C dalpha/dt + w, with the tangent stiffness C a random-walk state of its own. No tyre
coefficient and no friction enter: C starts at 0 with a wide spread and is identified from a_y and r
while the car steers; near the limit it falls towards 0 (or below, past the peak) and the filter
follows it. v_y stays out of the state (it would be an unobservable integrator whose variance grows
without bound and trips the health check). Below ``slip_rate_vx_min`` the slip kinematics are
singular and the drive is switched off: the forces revert to plain random walks.

Inputs per step: road-wheel angles delta (4,), longitudinal forces fx (4,) in the wheel frames
(module 1), vertical loads fz (4,) (module 3) and the mass estimate (module 5). Each axle force is
split between its wheels (`vehcan.estimators.lateral_split`: by cornering stiffness at low
utilisation, by load at the limit) *inside* the model, so the yaw moment of the steer
(front wheels at different angles) and of a left/right Fx difference is right. Per wheel i at
(x_i, y_i) = (a, +t_f/2), (a, -t_f/2), (-b, +t_r/2), (-b, -t_r/2) with share s_i of its axle force:

    F_y,veh,i = F_x,i sin d_i + s_i F_axle cos d_i
    F_x,veh,i = F_x,i cos d_i - s_i F_axle sin d_i
    m a_y     = sum_i F_y,veh,i                                   (lateral balance, = m(dv_y/dt + r v_x))
    I_z dr/dt = sum_i x_i F_y,veh,i - y_i F_x,veh,i               (a right wheel's forward force, y < 0,
                                                                   turns the car left)
with I_z = yaw_inertia * mass / mass_nominal. Forward Euler over the sample; the stiffness terms are
bilinear in the state, which the unscented transform carries without linearising.

Measurements z = [a_y, r] with R = diag(accel_var, gyro_var), the sensor noise variances.

Process noise of the forces: the part of their rate the slip model misses (tangent stiffness change
within a sample, relaxation, load transfer), bounded by the force bandwidth and set on the two
combinations the sensors see: the total
lateral force F = F_yf + F_yr (observed by a_y) and the tyre yaw moment M = a F_yf - b F_yr (observed
through the integral of r). Each is a random walk whose per-sample step is its largest rate of change
times dt, taken as 1-sigma: Q_F = (dF/dt_max dt)^2, Q_M = (dM/dt_max dt)^2, mapped to the axles by
F_yf = (b F + M)/L, F_yr = (a F - M)/L (so Q_axles = T Q_FM T'). Defaults: dF/dt_max = 40 kN/s
(1720 kg x 7 m/s^2 x 2 pi 0.5 Hz in a near-limit 0.5 Hz slalom), dM/dt_max = 60 kN m/s (the
tyres' yaw moment a F_yf - b F_yr changes at up to 55 kN m/s in the paper's wet slalom and 68 in
its dry one, measured on the plant: twice what a sinusoidal I_z r'' of ~36 kN m/s suggests, as
the moment reverses faster than the steering does; with the old 40 the moment lagged the truth by
~0.1 s at the dry slalom's reversals and the axle split was up to 1.8 kN off, 3-4 of its sigmas:
F_y beyond 3 sigma in 1.1 % of the valid samples of such drives. 60 is the wet slalom's rate:
80, the dry one's with margin, cost accuracy, the robustness campaign's median F_y NRMS 17.1 ->
21.2 %, where 60 costs 18.5, for little more honesty); at 100 Hz that is a 400 N and a 600 N m step. Unmodelled yaw
moment (Fx estimate errors, aligning moments) enters r as Q_r = (M_u dt / I_z)^2, M_u = 300 N m.
The F -> r cross terms of continuous noise (~dt^3) are below 1e-7 (rad/s)^2 and left out.
Stiffness states: 1-sigma at start 1e5 N/rad, the order of a car axle's small-slip cornering
stiffness (cornering coefficient ~10-20 /rad times an axle load of ~8 kN; a magnitude, not a tyre's
coefficient), so the uninformed start at 0 covers anything from a slick to a snow tyre; random-walk
rate 1e5 N/rad/s, i.e. the stiffness may fall from its small-slip value to 0 within ~1 s when the axle
saturates. The results change little over 2e3..4e5 N/rad/s.
Observability: without the slip model the axle split rests on dr/dt alone, which a gyro of variance
0.01 (rad/s)^2 gives only coarsely and late; the steer angle and a_y are far more precise and carry
the split once C_f and C_r are learnt.

Sigma points: Merwe scaled, alpha = 0.5, beta = 2 (Gaussian prior), kappa = 3 - n = 0. For a model
linear in the state the unscented transform is exact for any spread; alpha = 0.5 keeps the central
weight moderate (W0_m = -3) instead of the -1e6 of alpha = 1e-3, which costs precision for nothing.
The filter itself, written out in scalars as a kernel (compiled where throughput matters) with both
unscented transforms in closed form, is `vehcan.estimators.lateral_ukf`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import VehcanError
from ..filters.jit import kernel
from .lateral_ukf import (_N_X, _OUT_OK, _OUT_RESET, _ZERO5, _ZERO55, Mat5, Row5, S, _lateral_step,
                          _merwe_weights)

_DT_MIN, _DT_MAX = 1e-4, 0.1     # s: the loop clamps dt; a dt outside this means lost samples
_FYF, _FYR = int(S.FYF), int(S.FYR)     # plain ints for the per-sample path (IntEnum indexing is slow)


@dataclass(frozen=True, kw_only=True)
class YawPlaneGeometry:
    """Vehicle parameters of the yaw-plane model (from the vehicle config file)."""

    cg_to_front_axle: float  # m (a)
    cg_to_rear_axle: float   # m (b)
    track_front: float       # m
    track_rear: float        # m
    yaw_inertia: float       # kg m^2 at the nominal mass
    mass_nominal: float      # kg (I_z is scaled by mass / mass_nominal when a mass estimate is given)

    def __post_init__(self) -> None:
        for name, lo, hi in (("cg_to_front_axle", 0.2, 5.0), ("cg_to_rear_axle", 0.2, 5.0),
                             ("track_front", 0.5, 3.0), ("track_rear", 0.5, 3.0),
                             ("yaw_inertia", 50.0, 1e6), ("mass_nominal", 50.0, 1e5)):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and lo <= value <= hi):
                raise VehcanError(f"YawPlaneGeometry.{name} = {value!r} is outside {lo}..{hi}")


@dataclass(frozen=True, kw_only=True)
class LateralForceConfig:
    """Tuning of the lateral-force UKF: force rates and model-error levels, no manoeuvre fitting."""

    lateral_force_rate_max: float = 4.0e4  # N/s, fastest change of the total lateral force (m * jerk)
    yaw_moment_rate_max: float = 6.0e4     # N m/s, fastest change of the tyres' yaw moment (I_z * r'')
    yaw_moment_noise: float = 300.0        # N m, 1-sigma unmodelled yaw moment (Fx errors, aligning)
    initial_force_std: float = 3000.0      # N, 1-sigma of each axle force at (re)start
    max_force_std: float = 1.0e4           # N, health limit: an axle-force 1-sigma above ~m g says nothing
    sigma_alpha: float = 0.5               # 1, Merwe sigma-point spread
    stiffness_std: float = 1.0e5           # N/rad, 1-sigma of each axle tangent stiffness at start (0)
    stiffness_rate_max: float = 1.0e5      # N/rad/s, fastest change of an axle's tangent stiffness
    slip_rate_vx_min: float = 3.0          # m/s, below this the slip-angle kinematics are not used
    # s without valid inputs after which the forces restart from the data (m a_y split by the static
    # moment balance, the learnt stiffnesses kept) instead of carrying on from a stale state: the
    # forces move by up to lateral_force_rate_max * this in the meantime (4 kN in 0.1 s)
    restart_after_s: float = 0.1
    # the left/right split of each axle force (`vehcan.estimators.lateral_split`): where a tyre's
    # cornering stiffness peaks, in mean corner loads of the spec car (published range 1.5-2.5),
    # and the road friction the split assumes until a friction estimate exists (a dry road)
    split_peak_load_ratio: float = 2.0
    split_friction: float = 1.0

    def __post_init__(self) -> None:
        for name, lo, hi in (("lateral_force_rate_max", 1e2, 1e7), ("yaw_moment_rate_max", 1e2, 1e7),
                             ("yaw_moment_noise", 0.0, 1e5), ("initial_force_std", 1.0, 1e5),
                             ("max_force_std", 1e2, 1e6), ("sigma_alpha", 1e-3, 1.0),
                             ("stiffness_std", 1e2, 1e7), ("stiffness_rate_max", 0.0, 1e8),
                             ("slip_rate_vx_min", 0.5, 50.0), ("restart_after_s", 0.01, 10.0),
                             ("split_peak_load_ratio", 0.5, 10.0), ("split_friction", 0.05, 2.0)):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and lo <= value <= hi):
                raise VehcanError(f"LateralForceConfig.{name} = {value!r} is outside {lo}..{hi}")
        if self.max_force_std <= self.initial_force_std:
            raise VehcanError("LateralForceConfig.max_force_std must exceed initial_force_std")


class LateralForceEstimator:
    """Per-wheel lateral tyre forces from a, r and the upstream estimates. Arrays (4,), FL FR RL RR.

    Parameters
    ----------
    geometry : yaw-plane vehicle parameters
    accel_var : (m/s^2)^2, variance of the lateral accelerometer noise
    gyro_var : (rad/s)^2, variance of the yaw-rate gyro noise
    config : tuning; see the module docstring for how Q follows from it

    Attributes worth reading: ``nis`` (normalised innovation squared of the last update, NaN when
    there was none), ``resets`` (count of filter resets), ``x`` and ``P`` (copies of the state).
    """

    @classmethod
    def for_vehicle(cls, vehicle, sensors, config: LateralForceConfig) -> LateralForceEstimator:
        """The estimator of a `VehicleConfig` (its yaw-plane geometry) with its IMU's noise."""
        v = vehicle
        return cls(geometry=YawPlaneGeometry(cg_to_front_axle=v.cg_to_front_axle,
                                             cg_to_rear_axle=v.cg_to_rear_axle,
                                             track_front=v.track_front, track_rear=v.track_rear,
                                             yaw_inertia=v.yaw_inertia, mass_nominal=v.mass_nominal),
                   accel_var=sensors.accel_var, gyro_var=sensors.gyro_var, config=config)

    def __init__(self, *, geometry: YawPlaneGeometry, accel_var: float, gyro_var: float,
                 config: LateralForceConfig = LateralForceConfig()) -> None:
        for name, value in (("accel_var", accel_var), ("gyro_var", gyro_var)):
            if not (isinstance(value, (int, float)) and 1e-12 < value < 1e3):
                raise VehcanError(f"{name} = {value!r} must be a variance in 1e-12..1e3")
        self.geometry = geometry
        self.config = config
        g, c = geometry, config
        a, b = g.cg_to_front_axle, g.cg_to_rear_axle
        r_acc, r_gyro = float(accel_var), float(gyro_var)
        self._R = np.diag([r_acc, r_gyro])
        # Axle forces from (total force, yaw moment): F_yf = (b F + M)/L, F_yr = (a F - M)/L.
        self._to_axles = np.array([[b, 1.0], [a, -1.0]]) / (a + b)
        self._scale, wm, wc = _merwe_weights(_N_X, config.sigma_alpha, 2.0, 3.0 - _N_X)
        diag = [r_gyro] + [c.initial_force_std ** 2] * 2 + [c.stiffness_std ** 2] * 2
        self._p0: Mat5 = tuple(tuple(diag[i] if i == j else 0.0 for j in range(_N_X))
                               for i in range(_N_X))
        # the kernel's constants: geometry, R, sigma-point weights, limits, P0 (see `_lateral_step`)
        self._prm = (float(a), float(b), (float(a), float(a), -float(b), -float(b)),
                     tuple((np.array([g.track_front, -g.track_front, g.track_rear,
                                      -g.track_rear]) / 2.0).tolist()),
                     r_acc, r_gyro, tuple(wm.tolist()), tuple(wc.tolist()),
                     float(c.slip_rate_vx_min), float(self._scale),
                     float(c.max_force_std * c.max_force_std), float(g.yaw_inertia),
                     float(g.mass_nominal), float(c.yaw_moment_noise), self._p0,
                     float(c.split_peak_load_ratio * g.mass_nominal * 9.81 / 4.0),
                     float(c.split_friction))
        self._split_friction = float(c.split_friction)
        self._kernel = kernel(_lateral_step)
        self._q_cache: dict[float, np.ndarray] = {}
        self._q_float: dict[float, tuple[float, ...]] = {}
        # the filter's own state (tuples, see `_lateral_step`)
        self._x: Row5 = _ZERO5
        self._P: Mat5 = self._p0
        self._chol: Mat5 = _ZERO55
        self._chol_ok = False
        self._started = False       # the first valid sample initialises the state
        self._delta_prev = math.nan  # rad, front steer of the last valid sample (NaN: none)
        self._shares = (0.5, 0.5, 0.5, 0.5)
        self.nis = math.nan
        self.resets = 0
        self._invalid_s = 0.0        # s since the last valid sample
        self._keep_stiffness = None  # (C_f, C_r), their variances: kept across `_restart_forces`

    def set_noise(self, *, accel_var: float, gyro_var: float) -> None:
        """New measurement noise variances R = diag(accel_var, gyro_var) (learnt,
        `vehcan.estimators.sensor_noise`)."""
        r_acc, r_gyro = float(accel_var), float(gyro_var)
        if not (r_acc > 0.0 and r_gyro > 0.0 and math.isfinite(r_acc + r_gyro)):
            raise VehcanError(f"noise variances must be positive, got {accel_var!r}, {gyro_var!r}")
        self._R = np.diag([r_acc, r_gyro])
        prm = self._prm
        self._prm = prm[:4] + (r_acc, r_gyro) + prm[6:]

    # -- state handling ---------------------------------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        return np.array(self._x)

    @property
    def P(self) -> np.ndarray:
        return np.array(self._P)

    def reset(self) -> None:
        """Forget the estimate; the next valid sample restarts the filter."""
        self._started = False
        self._x, self._P, self._chol_ok = _ZERO5, self._p0, False
        self.resets += 1

    def _restart_forces(self) -> None:
        """After a long gap: the next valid sample initialises the forces from the data (the
        kernel's start), the learnt axle stiffnesses and their variances are kept."""
        stiff, var = (self._x[S.CF], self._x[S.CR]), (self._P[S.CF][S.CF], self._P[S.CR][S.CR])
        self._started, self._chol_ok = False, False
        self._keep_stiffness = stiff, var

    def _q_base(self, dt: float) -> np.ndarray:
        """The force and stiffness blocks of Q: they depend on dt only and are cached per exact dt."""
        c = self.config
        base = self._q_cache.get(dt)
        if base is None:
            base = np.zeros((_N_X, _N_X))
            q_fm = np.diag([(c.lateral_force_rate_max * dt) ** 2, (c.yaw_moment_rate_max * dt) ** 2])
            base[S.FYF:S.CF, S.FYF:S.CF] = self._to_axles @ q_fm @ self._to_axles.T
            base[S.CF, S.CF] = base[S.CR, S.CR] = (c.stiffness_rate_max * dt) ** 2
            if len(self._q_cache) >= 32:
                self._q_cache.clear()
            self._q_cache[dt] = base
        return base

    def _q(self, dt: float, iz: float) -> np.ndarray:
        """Process noise per step: each random walk moves by its max rate times dt (1-sigma).
        The force and stiffness blocks depend on dt only and are cached per exact dt."""
        q = self._q_base(dt).copy()
        q[S.R, S.R] = (self.config.yaw_moment_noise * dt / iz) ** 2
        return q

    def _q_terms(self, dt: float) -> tuple[float, ...]:
        """The dt-only entries of `_q` as floats: Q_ff, Q_fr (= Q_rf), Q_rr_axle, Q_CfCf, Q_CrCr
        (indices (1,1), (1,2), (2,2), (3,3), (4,4)); Q_rr follows the mass (in the kernel)."""
        q = self._q_float.get(dt)
        if q is None:
            base = self._q_base(dt)
            if len(self._q_float) >= 32:
                self._q_float.clear()
            q = self._q_float[dt] = (float(base[1, 1]), float(base[1, 2]), float(base[2, 2]),
                                     float(base[3, 3]), float(base[4, 4]))
        return q

    # -- the 100 Hz step --------------------------------------------------------------------------
    def step(self, *, ay: float, yaw_rate: float, vx: float, delta: np.ndarray, fx: np.ndarray,
             fz: np.ndarray, mass: float, valid: bool, dt: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance one sample.

        ay: m/s^2 lateral acceleration of the CG in the road frame (g sin(roll) already removed);
        yaw_rate: rad/s measured (variance gyro_var); vx: m/s longitudinal velocity estimate, a
        known input to the slip-angle rates (module docstring); delta: (4,) rad road-wheel steer
        angles, + left; fx: (4,) N longitudinal tyre forces in the wheel frames; fz: (4,) N
        vertical loads (left/right split); mass: kg estimated vehicle mass; valid: all inputs
        fresh; dt: s since the last sample.

        The (4,) inputs may be arrays or lists. Returns (fy (4,) N in each wheel's frame, + left;
        fy_std (4,) N; fy_valid (4,) bool), arrays.
        Bad data never raises: the state is held, its covariance grows by Q, the output is flagged
        invalid (and stays finite); a covariance that outgrows ``max_force_std`` resets the filter.

        Steps (the kernel `_lateral_step`, `vehcan.estimators.lateral_ukf`): 1. left/right shares
        of each axle force from the loads; 2. the yaw-plane model's coefficients for this sample's
        inputs; 3. predict with Merwe sigma points; 4. update with z = [a_y, r] in closed form;
        5. NIS; 6. health check.
        """
        try:
            d_t, fx_t, fz_t = _four(delta), _four(fx), _four(fz)
            shapes_ok = True
        except (TypeError, ValueError):     # malformed input is bad data, not a crash
            d_t = fx_t = fz_t = (0.0, 0.0, 0.0, 0.0)
            shapes_ok = False
        try:
            ay, yaw_rate, vx, mass, dt = float(ay), float(yaw_rate), float(vx), float(mass), float(dt)
        except (TypeError, ValueError):
            ay = yaw_rate = vx = mass = dt = math.nan
        fy, fy_std, ok = self.step_values(ay, yaw_rate, vx, d_t, fx_t, fz_t, mass,
                                          bool(valid) and shapes_ok, dt)
        return np.array(fy), np.array(fy_std), np.array((ok, ok, ok, ok))

    def step_values(self, ay: float, yaw_rate: float, vx: float, delta: tuple[float, ...],
                    fx: tuple[float, ...], fz: tuple[float, ...], mass: float, valid: bool,
                    dt: float, road: float = math.nan
                    ) -> tuple[tuple[float, ...], tuple[float, ...], bool]:
        """`step` on Python floats and tuples of four floats, already checked by the caller (the
        strategy's path: no arrays). ``road``: the road friction while a friction estimate is
        valid, else NaN; the left/right split's friction limit (`lateral_split`) takes it, the
        configured dry road ``split_friction`` otherwise. Returns (fy (4,) N, fy_std (4,) N,
        valid) as tuples / a bool."""
        mu_ref = road if road > 0.0 else self._split_friction        # NaN compares False
        if mu_ref != self._prm[-1]:
            self._prm = self._prm[:-1] + (float(mu_ref),)
        # clamped, and to the nanosecond: sample-time differences carry ~1e-11 s of float round-off
        dt_c = round(min(max(dt, _DT_MIN), _DT_MAX), 9) if math.isfinite(dt) else 0.01
        if not valid:
            self._invalid_s += dt_c
        elif self._invalid_s:
            if self._invalid_s > self.config.restart_after_s and self._started:
                self._restart_forces()
            self._invalid_s = 0.0
        (code, self._x, self._P, self._chol, self._chol_ok, self._started, self._delta_prev,
         self._shares, self.nis) = self._kernel(
            self._x, self._P, self._chol, self._chol_ok, self._started, self._delta_prev,
            self._shares, self._prm, ay, yaw_rate, vx, delta, fx, fz, mass,
            valid, dt, dt_c, self._q_terms(dt_c))
        if code & _OUT_RESET:
            self.resets += 1
        if self._keep_stiffness is not None and self._started:
            (cf, cr), (vf, vr) = self._keep_stiffness
            x, p = self._x, self._P
            self._x = (x[0], x[1], x[2], cf, cr)
            self._P = tuple(tuple((vf if j == S.CF else vr) if i == j and i >= S.CF else p[i][j]
                                  for j in range(_N_X)) for i in range(_N_X))
            self._keep_stiffness = None
        # per-wheel forces and 1-sigma from the axle states and the shares (held when not ok)
        x, p, s = self._x, self._P, self._shares
        ff, fr = x[_FYF], x[_FYR]
        sf, sr = math.sqrt(max(p[_FYF][_FYF], 0.0)), math.sqrt(max(p[_FYR][_FYR], 0.0))
        return ((s[0] * ff, s[1] * ff, s[2] * fr, s[3] * fr),
                (s[0] * sf, s[1] * sf, s[2] * sr, s[3] * sr), bool(code & _OUT_OK))


def _four(values) -> tuple[float, float, float, float]:
    """A (4,) input as a tuple of four floats (ValueError / TypeError when it is not one)."""
    if type(values) is list and len(values) == 4:
        return tuple(map(float, values))
    arr = np.asarray(values, float)
    if arr.shape != (4,):
        raise ValueError("expected 4 values")
    a, b, c, d = arr.tolist()
    return a, b, c, d
