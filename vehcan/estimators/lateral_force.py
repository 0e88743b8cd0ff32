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
split between its wheels in proportion to their Fz *inside* the model, so the yaw moment of the steer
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
(1720 kg x 7 m/s^2 x 2 pi 0.5 Hz in a near-limit 0.5 Hz slalom), dM/dt_max = 40 kN m/s (I_z r''
in the same slalom, ~36 kN m/s); at 100 Hz that is a 400 N and a 400 N m step. Unmodelled yaw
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
The filter is written out in plain Python floats (5 states, 11 sigma points, 2 measurements: at
these sizes numpy's per-call overhead costs more than the few hundred flops themselves) and follows
filterpy's UnscentedKalmanFilter with MerweScaledSigmaPoints step for step (Cholesky square root,
sigma points redrawn from the prediction for the update), so it matches filterpy to round-off at a
fraction of its cost. The numpy `_fx` and `_hx` below are the same models in filterpy's calling
convention (the reference the step is tested against).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from ..errors import VehcanError

_DT_MIN, _DT_MAX = 1e-4, 0.1     # s: the loop clamps dt; a dt outside this means lost samples


class S(IntEnum):
    """Named state indices."""
    R = 0      # rad/s
    FYF = 1    # N
    FYR = 2    # N
    CF = 3     # N/rad
    CR = 4     # N/rad


_N_X, _N_Z = 5, 2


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
    yaw_moment_rate_max: float = 4.0e4     # N m/s, fastest change of the tyres' yaw moment (I_z * r'')
    yaw_moment_noise: float = 300.0        # N m, 1-sigma unmodelled yaw moment (Fx errors, aligning)
    initial_force_std: float = 3000.0      # N, 1-sigma of each axle force at (re)start
    max_force_std: float = 1.0e4           # N, health limit: an axle-force 1-sigma above ~m g says nothing
    sigma_alpha: float = 0.5               # 1, Merwe sigma-point spread
    stiffness_std: float = 1.0e5           # N/rad, 1-sigma of each axle tangent stiffness at start (0)
    stiffness_rate_max: float = 1.0e5      # N/rad/s, fastest change of an axle's tangent stiffness
    slip_rate_vx_min: float = 3.0          # m/s, below this the slip-angle kinematics are not used

    def __post_init__(self) -> None:
        for name, lo, hi in (("lateral_force_rate_max", 1e2, 1e7), ("yaw_moment_rate_max", 1e2, 1e7),
                             ("yaw_moment_noise", 0.0, 1e5), ("initial_force_std", 1.0, 1e5),
                             ("max_force_std", 1e2, 1e6), ("sigma_alpha", 1e-3, 1.0),
                             ("stiffness_std", 1e2, 1e7), ("stiffness_rate_max", 0.0, 1e8),
                             ("slip_rate_vx_min", 0.5, 50.0)):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and lo <= value <= hi):
                raise VehcanError(f"LateralForceConfig.{name} = {value!r} is outside {lo}..{hi}")
        if self.max_force_std <= self.initial_force_std:
            raise VehcanError("LateralForceConfig.max_force_std must exceed initial_force_std")


def _fx(x: np.ndarray, dt: float, *, kf: float, kr: float, m0: float, iz: float, cf: float,
        cr: float, fy0: float, mass: float, vx: float, d_delta: float, a: float, b: float,
        slip_on: bool) -> np.ndarray:
    """Process model: I_z dr/dt = kf F_yf + kr F_yr + m0; each axle force moves by its tangent
    stiffness times its slip-angle change (module docstring); stiffnesses are random walks.
    d_delta: rad, front steer change over the sample; vx: m/s, > 0 when slip_on.
    ``x`` is one state (5,) or a stack of states (k, 5), e.g. all sigma points at once."""
    out = x.copy()
    r, fyf, fyr = x[..., S.R], x[..., S.FYF], x[..., S.FYR]
    r_dot = (kf * fyf + kr * fyr + m0) / iz
    out[..., S.R] = r + dt * r_dot
    if slip_on:
        beta_dot = (cf * fyf + cr * fyr + fy0) / (mass * vx) - r   # (a_y - r v_x)/v_x
        out[..., S.FYF] = fyf + x[..., S.CF] * (d_delta - dt * (beta_dot + a * r_dot / vx))
        out[..., S.FYR] = fyr + x[..., S.CR] * (-dt * (beta_dot - b * r_dot / vx))
    return out


def _hx(x: np.ndarray, *, cf: float, cr: float, fy0: float, mass: float) -> np.ndarray:
    """Measurement model: [a_y, r] with m a_y = cf F_yf + cr F_yr + fy0. ``x`` (5,) or (k, 5);
    returns (2,) or (k, 2)."""
    out = np.empty(x.shape[:-1] + (_N_Z,))
    out[..., 0] = (cf * x[..., S.FYF] + cr * x[..., S.FYR] + fy0) / mass
    out[..., 1] = x[..., S.R]
    return out


def _merwe_weights(n: int, alpha: float, beta: float, kappa: float
                   ) -> tuple[float, np.ndarray, np.ndarray]:
    """Van der Merwe scaled sigma points (as filterpy's MerweScaledSigmaPoints): returns the
    Cholesky scale lambda + n = alpha^2 (n + kappa), the mean weights Wm and covariance weights Wc."""
    lam = alpha ** 2 * (n + kappa) - n
    wm = np.full(2 * n + 1, 0.5 / (n + lam))
    wc = wm.copy()
    wm[0] = lam / (n + lam)
    wc[0] = lam / (n + lam) + (1.0 - alpha ** 2 + beta)
    return lam + n, wm, wc


def _cholesky(a: list[list[float]], scale: float) -> list[list[float]] | None:
    """Lower Cholesky factor (5 rows, zeros above the diagonal) of ``scale * a`` from its lower
    triangle, as numpy.linalg.cholesky; None where that raises (a pivot not > 0, NaN included).
    Written out for n = 5 (the loops of the textbook algorithm cost more than its flops)."""
    sqrt = math.sqrt
    a0, a1, a2, a3, a4 = a
    v = scale * a0[0]
    if not v > 0.0:
        return None
    l00 = sqrt(v)
    l10 = scale * a1[0] / l00
    l20 = scale * a2[0] / l00
    l30 = scale * a3[0] / l00
    l40 = scale * a4[0] / l00
    v = scale * a1[1] - l10 * l10
    if not v > 0.0:
        return None
    l11 = sqrt(v)
    l21 = (scale * a2[1] - l20 * l10) / l11
    l31 = (scale * a3[1] - l30 * l10) / l11
    l41 = (scale * a4[1] - l40 * l10) / l11
    v = scale * a2[2] - l20 * l20 - l21 * l21
    if not v > 0.0:
        return None
    l22 = sqrt(v)
    l32 = (scale * a3[2] - l30 * l20 - l31 * l21) / l22
    l42 = (scale * a4[2] - l40 * l20 - l41 * l21) / l22
    v = scale * a3[3] - l30 * l30 - l31 * l31 - l32 * l32
    if not v > 0.0:
        return None
    l33 = sqrt(v)
    l43 = (scale * a4[3] - l40 * l30 - l41 * l31 - l42 * l32) / l33
    v = scale * a4[4] - l40 * l40 - l41 * l41 - l42 * l42 - l43 * l43
    if not v > 0.0:
        return None
    l44 = sqrt(v)
    return [[l00, 0.0, 0.0, 0.0, 0.0], [l10, l11, 0.0, 0.0, 0.0], [l20, l21, l22, 0.0, 0.0],
            [l30, l31, l32, l33, 0.0], [l40, l41, l42, l43, l44]]


_PAIRS = [(i, j) for i in range(_N_X) for j in range(i, _N_X)]   # upper triangle, row by row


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

    def __init__(self, *, geometry: YawPlaneGeometry, accel_var: float, gyro_var: float,
                 config: LateralForceConfig = LateralForceConfig()) -> None:
        for name, value in (("accel_var", accel_var), ("gyro_var", gyro_var)):
            if not (isinstance(value, (int, float)) and 1e-12 < value < 1e3):
                raise VehcanError(f"{name} = {value!r} must be a variance in 1e-12..1e3")
        self.geometry = geometry
        self.config = config
        g = geometry
        self._xw = np.array([g.cg_to_front_axle, g.cg_to_front_axle,
                             -g.cg_to_rear_axle, -g.cg_to_rear_axle])            # m
        self._yw = np.array([g.track_front, -g.track_front, g.track_rear, -g.track_rear]) / 2.0
        self._xw_l, self._yw_l = self._xw.tolist(), self._yw.tolist()
        self._R = np.diag([float(accel_var), float(gyro_var)])
        self._r_acc, self._r_gyro = float(accel_var), float(gyro_var)
        # Axle forces from (total force, yaw moment): F_yf = (b F + M)/L, F_yr = (a F - M)/L.
        a, b = g.cg_to_front_axle, g.cg_to_rear_axle
        self._to_axles = np.array([[b, 1.0], [a, -1.0]]) / (a + b)
        self._scale, self._wm, wc = _merwe_weights(_N_X, config.sigma_alpha, 2.0, 3.0 - _N_X)
        self._wc = wc[:, None]           # column, to weight the rows of a sigma-point stack
        self._wm_l, self._wc_l = self._wm.tolist(), wc.tolist()
        self._max_var = config.max_force_std * config.max_force_std
        # The filter's own state: plain lists, x (5,) and P (5 rows of 5); see ``x`` and ``P``.
        self._x = [0.0] * _N_X
        self._P = self._p0()
        self._chol: list[list[float]] | None = None   # cholesky(scale P) of the current P, from _healthy
        self._q_cache: dict[float, np.ndarray] = {}
        self._q_float: dict[float, tuple[float, ...]] = {}
        self._started = False       # the first valid sample initialises the state
        self._shares = [0.5] * 4
        self._delta_prev = math.nan  # rad, front steer of the last valid sample (NaN: none)
        self.nis = math.nan
        self.resets = 0

    # -- state handling ---------------------------------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        return np.array(self._x)

    @property
    def P(self) -> np.ndarray:
        return np.array(self._P)

    def _p0(self) -> list[list[float]]:
        """Covariance at (re)start: gyro variance, force and stiffness spreads (rows of a 5x5)."""
        c = self.config
        diag = [self._r_gyro] + [c.initial_force_std ** 2] * 2 + [c.stiffness_std ** 2] * 2
        return [[diag[i] if i == j else 0.0 for j in range(_N_X)] for i in range(_N_X)]

    def reset(self) -> None:
        """Forget the estimate; the next valid sample restarts the filter."""
        self._started = False
        self._x = [0.0] * _N_X
        self._P = self._p0()
        self._chol = None
        self.resets += 1

    def _start(self, ay: float, yaw_rate: float, mass: float) -> None:
        """Initialise from the measurements: r from the gyro, the axle forces from m a_y split by the
        static moment balance (b/L front, a/L rear: geometry, not a tyre model)."""
        a, b = self.geometry.cg_to_front_axle, self.geometry.cg_to_rear_axle
        total = mass * ay
        self._x = [float(yaw_rate), total * b / (a + b), total * a / (a + b), 0.0, 0.0]
        self._P = self._p0()
        self._chol = None
        self._started = True

    def _healthy(self) -> bool:
        """Finite state, symmetric positive-definite covariance, force spread below the limit.
        P is exactly symmetric by construction (every update writes its upper triangle to both
        halves, and Q is symmetric). The Cholesky factor of the PD test (of scale * P, as positive
        definite as P) is kept as the square root of the next prediction's sigma points."""
        x, p = self._x, self._P
        self._chol = None
        isfinite = math.isfinite
        if not (all(map(isfinite, x)) and all(map(isfinite, p[0])) and all(map(isfinite, p[1]))
                and all(map(isfinite, p[2])) and all(map(isfinite, p[3]))
                and all(map(isfinite, p[4]))):
            return False
        chol = _cholesky(p, self._scale)
        if chol is None or not (all(map(isfinite, chol[1])) and all(map(isfinite, chol[2]))
                                and all(map(isfinite, chol[3])) and all(map(isfinite, chol[4]))
                                and isfinite(chol[0][0])):
            return False
        self._chol = chol
        return max(p[1][1], p[2][2]) < self._max_var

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

    def _q_terms(self, dt: float, iz: float) -> tuple[float, ...]:
        """The non-zero entries of `_q` as floats: Q_rr, Q_ff, Q_fr (= Q_rf), Q_rr_axle, Q_CfCf,
        Q_CrCr (indices (0,0), (1,1), (1,2), (2,2), (3,3), (4,4))."""
        base = self._q_base(dt)
        q = self._q_float.get(dt)
        if q is None:
            q = self._q_float[dt] = (float(base[1, 1]), float(base[1, 2]), float(base[2, 2]),
                                     float(base[3, 3]), float(base[4, 4]))
            if len(self._q_float) > 32:
                self._q_float.clear()
        m = self.config.yaw_moment_noise * dt / iz
        return (m * m,) + q

    # -- the 100 Hz step --------------------------------------------------------------------------
    def step(self, *, ay: float, yaw_rate: float, vx: float, delta: np.ndarray, fx: np.ndarray,
             fz: np.ndarray, mass: float, valid: bool, dt: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance one sample.

        ay: m/s^2 lateral acceleration of the CG in the road frame (g sin(roll) already removed);
        yaw_rate: rad/s measured (variance gyro_var); vx: m/s longitudinal velocity estimate, a
        known input to the slip-angle rates (module docstring); delta: (4,) rad road-wheel steer angles, + left; fx: (4,) N
        longitudinal tyre forces in the wheel frames; fz: (4,) N vertical loads (left/right split);
        mass: kg estimated vehicle mass; valid: all inputs fresh; dt: s since the last sample.

        The (4,) inputs may be arrays or lists. Returns (fy (4,) N in each wheel's frame, + left;
        fy_std (4,) N; fy_valid (4,) bool), arrays.
        Bad data never raises: the state is held, its covariance grows by Q, the output is flagged
        invalid (and stays finite); a covariance that outgrows ``max_force_std`` resets the filter.
        """
        isfinite = math.isfinite
        if (type(delta) is list and len(delta) == 4 and type(fx) is list and len(fx) == 4
                and type(fz) is list and len(fz) == 4):     # lists of four: no arrays needed
            shapes_ok = True
            d_l, fx_l, fz_l = [float(v) for v in delta], [float(v) for v in fx], [float(v) for v in fz]
        else:
            delta = np.asarray(delta, float)
            fx = np.asarray(fx, float)
            fz = np.asarray(fz, float)
            shapes_ok = delta.shape == (4,) and fx.shape == (4,) and fz.shape == (4,)
            if shapes_ok:
                d_l, fx_l, fz_l = delta.tolist(), fx.tolist(), fz.tolist()
        ok = (bool(valid) and shapes_ok
              and all(isfinite(v) for v in (ay, yaw_rate, vx, mass, dt))
              and all(map(isfinite, d_l)) and all(map(isfinite, fx_l)) and all(map(isfinite, fz_l))
              and mass > 0.0 and dt > 0.0)
        dt = min(max(dt, _DT_MIN), _DT_MAX) if isfinite(dt) else 0.01
        iz = self.geometry.yaw_inertia * (mass / self.geometry.mass_nominal if ok else 1.0)

        if not ok:
            if self._started:
                # Without data the forces are as uncertain as their random walk makes them.
                q00, q11, q12, q22, q33, q44 = self._q_terms(dt, iz)
                p = [row[:] for row in self._P]
                p[0][0] += q00
                p[1][1] += q11
                p[1][2] += q12
                p[2][1] += q12
                p[2][2] += q22
                p[3][3] += q33
                p[4][4] += q44
                self._P = p
                if not self._healthy():
                    self.reset()
            self.nis = math.nan
            self._delta_prev = math.nan        # no steer rate across a gap
            return self._output(False)

        delta_front = 0.5 * (d_l[0] + d_l[1])
        d_delta = delta_front - self._delta_prev if isfinite(self._delta_prev) else 0.0
        self._delta_prev = delta_front
        if not self._started:
            self._shares = self._split(fz_l)
            self._start(ay, yaw_rate, mass)
            self.nis = math.nan
            return self._output(True)

        # 1. Left/right shares of each axle force from the vertical loads.
        s_l = self._split(fz_l)
        self._shares = s_l
        # 2. Linear coefficients of the yaw-plane model for this sample's inputs (see module doc).
        #    Four wheels: plain float arithmetic.
        sd = [math.sin(v) for v in d_l]
        cd = [math.cos(v) for v in d_l]
        xw, yw = self._xw_l, self._yw_l
        ay_coef = [s_l[i] * cd[i] for i in range(4)]                         # d(F_y,veh,i)/d(F_axle)
        mz_coef = [xw[i] * s_l[i] * cd[i] + yw[i] * s_l[i] * sd[i] for i in range(4)]   # N m / N
        fy0 = fx_l[0] * sd[0] + fx_l[1] * sd[1] + fx_l[2] * sd[2] + fx_l[3] * sd[3]   # lateral Fx, N
        m0 = (sum(xw[i] * fx_l[i] * sd[i] for i in range(4))
              - sum(yw[i] * fx_l[i] * cd[i] for i in range(4)))               # their yaw moment, N m
        cf, cr = ay_coef[0] + ay_coef[1], ay_coef[2] + ay_coef[3]
        kf, kr = mz_coef[0] + mz_coef[1], mz_coef[2] + mz_coef[3]
        # 3. Predict: sigma points through r+ = r + dt M_z / I_z, F+ = F + C d(alpha) (module doc,
        #    `_fx` written out per point); P- = sum W (..)(..)' + Q.
        q00, q11, q12, q22, q33, q44 = self._q_terms(dt, iz)
        g = self.geometry
        a, b = g.cg_to_front_axle, g.cg_to_rear_axle
        wm, wc = self._wm_l, self._wc_l
        scale = self._scale
        try:
            chol = self._chol
            if chol is None:
                chol = _cholesky(self._P, scale)
                if chol is None:
                    raise ValueError("covariance not positive definite")
            pts = []
            if vx >= self.config.slip_rate_vx_min:
                mvx = mass * vx
                for r, fyf, fyr, c_f, c_r in self._sigmas(self._x, chol):
                    r_dot = (kf * fyf + kr * fyr + m0) / iz
                    beta_dot = (cf * fyf + cr * fyr + fy0) / mvx - r   # (a_y - r v_x)/v_x
                    pts.append((r + dt * r_dot,
                                fyf + c_f * (d_delta - dt * (beta_dot + a * r_dot / vx)),
                                fyr + c_r * (-dt * (beta_dot - b * r_dot / vx)), c_f, c_r))
            else:
                for r, fyf, fyr, c_f, c_r in self._sigmas(self._x, chol):
                    pts.append((r + dt * ((kf * fyf + kr * fyr + m0) / iz), fyf, fyr, c_f, c_r))
            m_r = m_f = m_h = m_cf = m_cr = 0.0
            for w, (r, fyf, fyr, c_f, c_r) in zip(wm, pts):
                m_r += w * r
                m_f += w * fyf
                m_h += w * fyr
                m_cf += w * c_f
                m_cr += w * c_r
            p00 = p01 = p02 = p03 = p04 = p11 = p12 = p13 = p14 = 0.0
            p22 = p23 = p24 = p33 = p34 = p44 = 0.0
            for w, (r, fyf, fyr, c_f, c_r) in zip(wc, pts):
                d0, d1, d2, d3, d4 = r - m_r, fyf - m_f, fyr - m_h, c_f - m_cf, c_r - m_cr
                e0, e1, e2, e3, e4 = w * d0, w * d1, w * d2, w * d3, w * d4
                p00 += d0 * e0
                p01 += d0 * e1
                p02 += d0 * e2
                p03 += d0 * e3
                p04 += d0 * e4
                p11 += d1 * e1
                p12 += d1 * e2
                p13 += d1 * e3
                p14 += d1 * e4
                p22 += d2 * e2
                p23 += d2 * e3
                p24 += d2 * e4
                p33 += d3 * e3
                p34 += d3 * e4
                p44 += d4 * e4
            p00 += q00
            p11 += q11
            p12 += q12
            p22 += q22
            p33 += q33
            p44 += q44
            x = [m_r, m_f, m_h, m_cf, m_cr]
            p = [[p00, p01, p02, p03, p04], [p01, p11, p12, p13, p14], [p02, p12, p22, p23, p24],
                 [p03, p13, p23, p33, p34], [p04, p14, p24, p34, p44]]
            if not (all(map(isfinite, x)) and all(isfinite(v) for row in p for v in row)):
                raise ValueError("non-finite prediction")
            # 4. Update, z = [a_y, r]. The measurement model is linear in the state
            #    (h = H x + [fy0/m, 0], H = [[0, cf/m, cr/m, 0, 0], [1, 0, 0, 0, 0]]), so the unscented
            #    transform of the redrawn sigma points is exact and equals its closed form:
            #    z^ = H x-, S = H P- H' + R, P_xz = P- H'; then K = P_xz S^-1, x+ = x- + K (z - z^),
            #    P+ = P- - K S K'. (Checked against filterpy's sigma-point update in the tests.)
            hf, hr = cf / mass, cr / mass
            zp0 = hf * x[1] + hr * x[2] + fy0 / mass
            zp1 = x[0]
            p0, p1, p2, p3, p4 = p
            s00 = hf * hf * p1[1] + 2.0 * hf * hr * p1[2] + hr * hr * p2[2]
            s01 = hf * p1[0] + hr * p2[0]
            s11 = p0[0]
            c00, c01 = hf * p0[1] + hr * p0[2], p0[0]
            c10, c11 = hf * p1[1] + hr * p1[2], p1[0]
            c20, c21 = hf * p2[1] + hr * p2[2], p2[0]
            c30, c31 = hf * p3[1] + hr * p3[2], p3[0]
            c40, c41 = hf * p4[1] + hr * p4[2], p4[0]
            s00 += self._r_acc
            s11 += self._r_gyro
            det = s00 * s11 - s01 * s01
            if not (isfinite(det) and det != 0.0):
                raise ValueError("singular innovation covariance")
            i00, i01, i11 = s11 / det, -s01 / det, s00 / det       # S^-1 (symmetric)
            y0, y1 = ay - zp0, yaw_rate - zp1
            kg = [(c00 * i00 + c01 * i01, c00 * i01 + c01 * i11),
                  (c10 * i00 + c11 * i01, c10 * i01 + c11 * i11),
                  (c20 * i00 + c21 * i01, c20 * i01 + c21 * i11),
                  (c30 * i00 + c31 * i01, c30 * i01 + c31 * i11),
                  (c40 * i00 + c41 * i01, c40 * i01 + c41 * i11)]
            self._x = [xi + (k0 * y0 + k1 * y1) for xi, (k0, k1) in zip(x, kg)]
            sk = [(s00 * k0 + s01 * k1, s01 * k0 + s11 * k1) for k0, k1 in kg]   # S K'
            new_p = [row[:] for row in p]
            for i, j in _PAIRS:
                ki, skj = kg[i], sk[j]
                new_p[i][j] = new_p[j][i] = p[i][j] - (ki[0] * skj[0] + ki[1] * skj[1])
            self._P = new_p
            # 5. Normalised innovation squared y' S^-1 y, the tuning check (mean = dim z = 2).
            self.nis = (y0 * i00 + y1 * i01) * y0 + (y0 * i01 + y1 * i11) * y1
        except (ValueError, ZeroDivisionError, OverflowError):
            self._x = [math.nan] * _N_X               # let the health check reset
        self._chol = None
        # 6. Health: finite, symmetric positive definite, bounded; otherwise reset and say so.
        if not self._healthy():
            self.reset()
            self.nis = math.nan
            return self._output(False)
        return self._output(True)

    @staticmethod
    def _sigmas(x: list[float], chol: list[list[float]]) -> list[tuple[float, ...]]:
        """Merwe sigma points (2n + 1 tuples of n) from the mean and the lower Cholesky factor of
        scale * P, ordered x, x + U[k], x - U[k] with U = chol' (filterpy's order)."""
        x0, x1, x2, x3, x4 = x
        (l00, _, _, _, _), (l10, l11, _, _, _), (l20, l21, l22, _, _), (l30, l31, l32, l33, _), \
            (l40, l41, l42, l43, l44) = chol
        return [(x0, x1, x2, x3, x4),
                (x0 + l00, x1 + l10, x2 + l20, x3 + l30, x4 + l40),
                (x0, x1 + l11, x2 + l21, x3 + l31, x4 + l41),
                (x0, x1, x2 + l22, x3 + l32, x4 + l42),
                (x0, x1, x2, x3 + l33, x4 + l43),
                (x0, x1, x2, x3, x4 + l44),
                (x0 - l00, x1 - l10, x2 - l20, x3 - l30, x4 - l40),
                (x0, x1 - l11, x2 - l21, x3 - l31, x4 - l41),
                (x0, x1, x2 - l22, x3 - l32, x4 - l42),
                (x0, x1, x2, x3 - l33, x4 - l43),
                (x0, x1, x2, x3, x4 - l44)]

    @staticmethod
    def _split(fz) -> list[float]:
        """Share of its axle force carried by each wheel, proportional to Fz. A lifted wheel carries
        nothing (Fz clipped at 0); an axle with no load at all is split evenly."""
        load = [max(v, 0.0) for v in (fz.tolist() if isinstance(fz, np.ndarray) else fz)]
        out = [0.5] * 4
        for i in (0, 2):
            total = load[i] + load[i + 1]
            if total > 1.0:
                out[i], out[i + 1] = load[i] / total, load[i + 1] / total
        return out

    def _output(self, ok: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-wheel forces and 1-sigma from the axle states and the shares (held when not ok)."""
        x, p, s = self._x, self._P, self._shares
        ff, fr = x[S.FYF], x[S.FYR]
        sf, sr = math.sqrt(max(p[S.FYF][S.FYF], 0.0)), math.sqrt(max(p[S.FYR][S.FYR], 0.0))
        fy = np.array([s[0] * ff, s[1] * ff, s[2] * fr, s[3] * fr])
        fy_std = np.array([s[0] * sf, s[1] * sf, s[2] * sr, s[3] * sr])
        return fy, fy_std, np.full(4, bool(ok and self._started))
