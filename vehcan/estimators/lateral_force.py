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
The filter is written out in numpy (vectorised over the 2n + 1 sigma points) and follows filterpy's
UnscentedKalmanFilter with MerweScaledSigmaPoints step for step (Cholesky square root, sigma points
redrawn from the prediction for the update), so it matches filterpy to round-off at a fraction of
its cost.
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
        # Axle forces from (total force, yaw moment): F_yf = (b F + M)/L, F_yr = (a F - M)/L.
        a, b = g.cg_to_front_axle, g.cg_to_rear_axle
        self._to_axles = np.array([[b, 1.0], [a, -1.0]]) / (a + b)
        self._scale, self._wm, wc = _merwe_weights(_N_X, config.sigma_alpha, 2.0, 3.0 - _N_X)
        self._wc = wc[:, None]           # column, to weight the rows of a sigma-point stack
        self._x = np.zeros(_N_X)
        self._P = self._p0()
        self._chol: np.ndarray | None = None   # cholesky(scale P) of the current P, from _healthy
        self._q_cache: dict[float, np.ndarray] = {}
        self._started = False       # the first valid sample initialises the state
        self._shares = np.full(4, 0.5)
        self._delta_prev = math.nan  # rad, front steer of the last valid sample (NaN: none)
        self.nis = math.nan
        self.resets = 0

    # -- state handling ---------------------------------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        return self._x.copy()

    @property
    def P(self) -> np.ndarray:
        return self._P.copy()

    def _p0(self) -> np.ndarray:
        """Covariance at (re)start: gyro variance, force and stiffness spreads."""
        c = self.config
        return np.diag([self._R[1, 1]] + [c.initial_force_std ** 2] * 2 + [c.stiffness_std ** 2] * 2)

    def reset(self) -> None:
        """Forget the estimate; the next valid sample restarts the filter."""
        self._started = False
        self._x = np.zeros(_N_X)
        self._P = self._p0()
        self._chol = None
        self.resets += 1

    def _start(self, ay: float, yaw_rate: float, mass: float) -> None:
        """Initialise from the measurements: r from the gyro, the axle forces from m a_y split by the
        static moment balance (b/L front, a/L rear: geometry, not a tyre model)."""
        a, b = self.geometry.cg_to_front_axle, self.geometry.cg_to_rear_axle
        total = mass * ay
        self._x = np.array([yaw_rate, total * b / (a + b), total * a / (a + b), 0.0, 0.0])
        self._P = self._p0()
        self._chol = None
        self._started = True

    def _healthy(self) -> bool:
        """Finite state, symmetric positive-definite covariance, force spread below the limit.
        The Cholesky factor of the PD test (of scale * P, as positive definite as P) is kept as the
        square root of the next prediction's sigma points."""
        x, p = self._x, self._P
        self._chol = None
        if not (np.isfinite(x).all() and np.isfinite(p).all()):
            return False
        p = 0.5 * (p + p.T)          # round-off makes P drift from symmetry; keep it exact
        self._P = p
        try:
            chol = np.linalg.cholesky(self._scale * p)
        except np.linalg.LinAlgError:
            return False
        if not np.isfinite(chol).all():
            return False
        self._chol = chol
        return bool(max(p[S.FYF, S.FYF], p[S.FYR, S.FYR]) < self.config.max_force_std ** 2)

    @staticmethod
    def _sigmas(x: np.ndarray, chol: np.ndarray) -> np.ndarray:
        """Merwe sigma points (2n + 1, n) from the mean and the lower Cholesky factor of scale * P,
        ordered x, x + U[k], x - U[k] with U = chol' (filterpy's order)."""
        u = chol.T
        out = np.empty((2 * _N_X + 1, _N_X))
        out[:] = x
        out[1:_N_X + 1] += u
        out[_N_X + 1:] -= u
        return out

    def _q(self, dt: float, iz: float) -> np.ndarray:
        """Process noise per step: each random walk moves by its max rate times dt (1-sigma).
        The force and stiffness blocks depend on dt only and are cached per exact dt."""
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
        q = base.copy()
        q[S.R, S.R] = (c.yaw_moment_noise * dt / iz) ** 2
        return q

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

        Returns (fy (4,) N in each wheel's frame, + left; fy_std (4,) N; fy_valid (4,) bool).
        Bad data never raises: the state is held, its covariance grows by Q, the output is flagged
        invalid (and stays finite); a covariance that outgrows ``max_force_std`` resets the filter.
        """
        delta = np.asarray(delta, float)
        fx = np.asarray(fx, float)
        fz = np.asarray(fz, float)
        ok = (bool(valid) and delta.shape == (4,) and fx.shape == (4,) and fz.shape == (4,)
              and all(math.isfinite(v) for v in (ay, yaw_rate, vx, mass, dt))
              and bool(np.isfinite(delta).all() and np.isfinite(fx).all() and np.isfinite(fz).all())
              and mass > 0.0 and dt > 0.0)
        dt = min(max(dt, _DT_MIN), _DT_MAX) if math.isfinite(dt) else 0.01
        iz = self.geometry.yaw_inertia * (mass / self.geometry.mass_nominal if ok else 1.0)

        if not ok:
            if self._started:
                # Without data the forces are as uncertain as their random walk makes them.
                self._P = self._P + self._q(dt, iz)
                if not self._healthy():
                    self.reset()
            self.nis = math.nan
            self._delta_prev = math.nan        # no steer rate across a gap
            return self._output(False)

        delta_front = 0.5 * float(delta[0] + delta[1])
        d_delta = delta_front - self._delta_prev if math.isfinite(self._delta_prev) else 0.0
        self._delta_prev = delta_front
        if not self._started:
            self._shares = self._split(fz)
            self._start(ay, yaw_rate, mass)
            self.nis = math.nan
            return self._output(True)

        # 1. Left/right shares of each axle force from the vertical loads.
        s = self._split(fz)
        self._shares = s
        # 2. Linear coefficients of the yaw-plane model for this sample's inputs (see module doc).
        #    Four wheels: plain float arithmetic.
        d_l, fx_l, s_l = delta.tolist(), fx.tolist(), s.tolist()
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
        # 3. Predict: sigma points through r+ = r + dt M_z / I_z, F+ = F + C d(alpha) (module doc);
        #    P- = sum W (..)(..)' + Q.
        q = self._q(dt, iz)
        g = self.geometry
        wm, wc = self._wm, self._wc
        try:
            chol = self._chol
            if chol is None:
                chol = np.linalg.cholesky(self._scale * self._P)
            sig_f = _fx(self._sigmas(self._x, chol), dt, kf=kf, kr=kr, m0=m0, iz=iz, cf=cf, cr=cr,
                        fy0=fy0, mass=mass, vx=max(vx, self.config.slip_rate_vx_min),
                        d_delta=d_delta, a=g.cg_to_front_axle, b=g.cg_to_rear_axle,
                        slip_on=vx >= self.config.slip_rate_vx_min)
            x = wm @ sig_f
            dev = sig_f - x
            p = dev.T @ (wc * dev) + q
            if not (np.isfinite(x).all() and np.isfinite(p).all()):
                raise ValueError("non-finite prediction")
            # 4. Update: sigma points redrawn from the prediction; z = [a_y, r];
            #    S = sum W (h - z^)(h - z^)' + R, K = P_xz S^-1, x+ = x- + K (z - z^), P+ = P- - K S K'.
            sig = self._sigmas(x, np.linalg.cholesky(self._scale * p))
            zs = _hx(sig, cf=cf, cr=cr, fy0=fy0, mass=mass)
            zp = wm @ zs
            dz = zs - zp
            s_mat = dz.T @ (wc * dz) + self._R
            det = s_mat[0, 0] * s_mat[1, 1] - s_mat[0, 1] * s_mat[1, 0]
            if not (math.isfinite(det) and det != 0.0):
                raise np.linalg.LinAlgError("singular innovation covariance")
            si = np.array([[s_mat[1, 1], -s_mat[0, 1]], [-s_mat[1, 0], s_mat[0, 0]]]) / det
            pxz = (sig - x).T @ (wc * dz)
            k = pxz @ si
            y = np.array([ay - zp[0], yaw_rate - zp[1]])
            self._x = x + k @ y
            self._P = p - k @ (s_mat @ k.T)
            # 5. Normalised innovation squared y' S^-1 y, the tuning check (mean = dim z = 2).
            self.nis = float(y @ si @ y)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError):
            self._x = np.full(_N_X, np.nan)               # let the health check reset
        self._chol = None
        # 6. Health: finite, symmetric positive definite, bounded; otherwise reset and say so.
        if not self._healthy():
            self.reset()
            self.nis = math.nan
            return self._output(False)
        return self._output(True)

    @staticmethod
    def _split(fz: np.ndarray) -> np.ndarray:
        """Share of its axle force carried by each wheel, proportional to Fz. A lifted wheel carries
        nothing (Fz clipped at 0); an axle with no load at all is split evenly."""
        load = [max(v, 0.0) for v in np.asarray(fz, float).tolist()]
        out = [0.5] * 4
        for i in (0, 2):
            total = load[i] + load[i + 1]
            if total > 1.0:
                out[i], out[i + 1] = load[i] / total, load[i + 1] / total
        return np.array(out)

    def _output(self, ok: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-wheel forces and 1-sigma from the axle states and the shares (held when not ok)."""
        x, p = self._x, self._P
        axle = np.array([x[S.FYF], x[S.FYF], x[S.FYR], x[S.FYR]])
        axle_std = np.sqrt(np.maximum([p[S.FYF, S.FYF], p[S.FYF, S.FYF],
                                       p[S.FYR, S.FYR], p[S.FYR, S.FYR]], 0.0))
        fy = self._shares * axle
        fy_std = self._shares * axle_std
        return fy, fy_std, np.full(4, bool(ok and self._started))
