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
The filter is written out as scalar loops over the 5 states, 11 sigma points and 2 measurements
and compiled with numba (`vehcan.filters.jit`): at these sizes numpy's per-call overhead costs more
than the few hundred flops themselves, and plain CPython floats still cost ~50 us a step; compiled,
the step is a few us, most of it the call. It follows filterpy's UnscentedKalmanFilter with
MerweScaledSigmaPoints step for step (Cholesky square root, sigma points redrawn from the
prediction for the update, every sum in the same order as the Python it replaced, so the results
are bit for bit those of that Python) and matches filterpy to round-off. The numpy `_fx` and `_hx`
below are the same models in filterpy's calling convention (the reference the step is tested
against).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from ..errors import VehcanError
from ..filters.jit import njit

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


# -- the compiled step ---------------------------------------------------------------------------
# One sample of the filter as a numba kernel on the state arrays (in place). Layouts:
#   x (5,) state, p (5, 5) covariance (exactly symmetric), chol (5, 5) lower Cholesky factor of
#   scale * p once `_healthy` has passed (valid while st[_CHOL_OK] = 1), shares (4,) 1,
#   st (4,) [started 0/1, front steer of the last valid sample rad (NaN: none), NIS, chol ok 0/1],
#   prm (_N_PRM,) constants, see `LateralForceEstimator._params`.
_ST_STARTED, _ST_DELTA_PREV, _ST_NIS, _ST_CHOL_OK = 0, 1, 2, 3
(_P_A, _P_B, _P_XW, _P_YW, _P_RACC, _P_RGYRO, _P_WM0, _P_WM1, _P_WC0, _P_WC1, _P_SCALE, _P_MAXVAR,
 _P_VXMIN, _P_IZ, _P_MNOM, _P_MNOISE, _P_P0) = (0, 1, 2, 6, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19,
                                                20, 21, 22)
_N_PRM = 27
_OUT_OK, _OUT_RESET = 1, 2     # bits of the kernel's return code


@njit
def _cholesky(a: np.ndarray, scale: float, out: np.ndarray) -> bool:
    """Lower Cholesky factor of ``scale * a`` (5, 5) from its lower triangle into ``out`` (zeros
    above the diagonal), as numpy.linalg.cholesky; False where that raises (a pivot not > 0, NaN
    included). Each sum runs left to right over k as the textbook algorithm writes it."""
    for j in range(_N_X):
        v = scale * a[j, j]
        for k in range(j):
            v = v - out[j, k] * out[j, k]
        if not v > 0.0:
            return False
        d = math.sqrt(v)
        out[j, j] = d
        for i in range(j + 1, _N_X):
            s = scale * a[i, j]
            for k in range(j):
                s = s - out[i, k] * out[j, k]
            out[i, j] = s / d
        for i in range(j):
            out[i, j] = 0.0
    return True


@njit
def _healthy(x: np.ndarray, p: np.ndarray, chol: np.ndarray, st: np.ndarray, prm: np.ndarray) -> bool:
    """Finite state, symmetric positive-definite covariance, force spread below the limit. The
    Cholesky factor of the PD test (of scale * P, as positive definite as P) is kept as the square
    root of the next prediction's sigma points (st[_ST_CHOL_OK] = 1)."""
    st[_ST_CHOL_OK] = 0.0
    for i in range(_N_X):
        if not math.isfinite(x[i]):
            return False
        for j in range(_N_X):
            if not math.isfinite(p[i, j]):
                return False
    if not _cholesky(p, prm[_P_SCALE], chol):
        return False
    for i in range(_N_X):
        for j in range(i + 1):
            if not math.isfinite(chol[i, j]):
                return False
    st[_ST_CHOL_OK] = 1.0
    return max(p[1, 1], p[2, 2]) < prm[_P_MAXVAR]


@njit
def _reset(x: np.ndarray, p: np.ndarray, st: np.ndarray, prm: np.ndarray) -> None:
    """Forget the estimate; the next valid sample restarts the filter."""
    st[_ST_STARTED] = 0.0
    st[_ST_CHOL_OK] = 0.0
    for i in range(_N_X):
        x[i] = 0.0
        for j in range(_N_X):
            p[i, j] = prm[_P_P0 + i] if i == j else 0.0


@njit
def _split(f0: float, f1: float, f2: float, f3: float, shares: np.ndarray) -> None:
    """Share of its axle force carried by each wheel, proportional to Fz. A lifted wheel carries
    nothing (Fz clipped at 0); an axle with no load at all is split evenly."""
    load = (max(f0, 0.0), max(f1, 0.0), max(f2, 0.0), max(f3, 0.0))
    for i in (0, 2):
        total = load[i] + load[i + 1]
        if total > 1.0:
            shares[i], shares[i + 1] = load[i] / total, load[i + 1] / total
        else:
            shares[i], shares[i + 1] = 0.5, 0.5


@njit
def _predict_update(x, p, chol, st, prm, ay, yaw_rate, vx, d, fx, s_l, mass, dt, d_delta, iz,
                    q00, q11, q12, q22, q33, q44) -> bool:
    """Steps 2-5 of the module's filter (see `LateralForceEstimator.step`) on a started filter with
    good inputs; False where the prediction or the update broke down (non-PD covariance, a
    non-finite prediction, a singular innovation covariance): the caller resets."""
    a, b = prm[_P_A], prm[_P_B]
    # 2. Linear coefficients of the yaw-plane model for this sample's inputs (see module doc).
    sd = np.empty(4)
    cd = np.empty(4)
    for i in range(4):
        sd[i] = math.sin(d[i])
        cd[i] = math.cos(d[i])
    fy0 = fx[0] * sd[0] + fx[1] * sd[1] + fx[2] * sd[2] + fx[3] * sd[3]     # lateral Fx, N
    m_s = 0.0
    m_c = 0.0
    ay_c = np.empty(4)
    mz_c = np.empty(4)
    for i in range(4):
        xw, yw = prm[_P_XW + i], prm[_P_YW + i]
        ay_c[i] = s_l[i] * cd[i]                                 # d(F_y,veh,i)/d(F_axle)
        mz_c[i] = xw * s_l[i] * cd[i] + yw * s_l[i] * sd[i]      # N m / N
        m_s += xw * fx[i] * sd[i]
        m_c += yw * fx[i] * cd[i]
    m0 = m_s - m_c                                               # their yaw moment, N m
    cf, cr = ay_c[0] + ay_c[1], ay_c[2] + ay_c[3]
    kf, kr = mz_c[0] + mz_c[1], mz_c[2] + mz_c[3]
    # 3. Predict: sigma points x, x + U[k], x - U[k] (U = chol', filterpy's order) through
    #    r+ = r + dt M_z / I_z, F+ = F + C d(alpha) (`_fx`, written out); P- = sum W (..)(..)' + Q.
    if st[_ST_CHOL_OK] == 0.0 and not _cholesky(p, prm[_P_SCALE], chol):
        return False
    slip_on = vx >= prm[_P_VXMIN]
    mvx = mass * vx
    pts = np.empty((2 * _N_X + 1, _N_X))
    for k in range(2 * _N_X + 1):
        col = k - 1 if k <= _N_X else k - 1 - _N_X
        sign = 0.0 if k == 0 else (1.0 if k <= _N_X else -1.0)
        if k == 0:
            r, fyf, fyr, c_f, c_r = x[0], x[1], x[2], x[3], x[4]
        elif sign > 0.0:
            r, fyf, fyr = x[0] + chol[0, col], x[1] + chol[1, col], x[2] + chol[2, col]
            c_f, c_r = x[3] + chol[3, col], x[4] + chol[4, col]
        else:
            r, fyf, fyr = x[0] - chol[0, col], x[1] - chol[1, col], x[2] - chol[2, col]
            c_f, c_r = x[3] - chol[3, col], x[4] - chol[4, col]
        r_dot = (kf * fyf + kr * fyr + m0) / iz
        pts[k, 0] = r + dt * r_dot
        if slip_on:
            beta_dot = (cf * fyf + cr * fyr + fy0) / mvx - r      # (a_y - r v_x)/v_x
            pts[k, 1] = fyf + c_f * (d_delta - dt * (beta_dot + a * r_dot / vx))
            pts[k, 2] = fyr + c_r * (-dt * (beta_dot - b * r_dot / vx))
        else:
            pts[k, 1] = fyf
            pts[k, 2] = fyr
        pts[k, 3] = c_f
        pts[k, 4] = c_r
    mean = np.zeros(_N_X)
    for k in range(2 * _N_X + 1):
        w = prm[_P_WM0] if k == 0 else prm[_P_WM1]
        for j in range(_N_X):
            mean[j] += w * pts[k, j]
    pp = np.zeros((_N_X, _N_X))
    dev = np.empty(_N_X)
    for k in range(2 * _N_X + 1):
        w = prm[_P_WC0] if k == 0 else prm[_P_WC1]
        for j in range(_N_X):
            dev[j] = pts[k, j] - mean[j]
        for i in range(_N_X):
            for j in range(i, _N_X):
                pp[i, j] += dev[i] * (w * dev[j])
    pp[0, 0] += q00
    pp[1, 1] += q11
    pp[1, 2] += q12
    pp[2, 2] += q22
    pp[3, 3] += q33
    pp[4, 4] += q44
    for i in range(_N_X):
        if not math.isfinite(mean[i]):
            return False
        for j in range(i, _N_X):
            if not math.isfinite(pp[i, j]):
                return False
            pp[j, i] = pp[i, j]
    # 4. Update, z = [a_y, r]. The measurement model is linear in the state
    #    (h = H x + [fy0/m, 0], H = [[0, cf/m, cr/m, 0, 0], [1, 0, 0, 0, 0]]), so the unscented
    #    transform of the redrawn sigma points is exact and equals its closed form:
    #    z^ = H x-, S = H P- H' + R, P_xz = P- H'; then K = P_xz S^-1, x+ = x- + K (z - z^),
    #    P+ = P- - K S K'. (Checked against filterpy's sigma-point update in the tests.)
    hf, hr = cf / mass, cr / mass
    zp0 = hf * mean[1] + hr * mean[2] + fy0 / mass
    zp1 = mean[0]
    s00 = hf * hf * pp[1, 1] + 2.0 * hf * hr * pp[1, 2] + hr * hr * pp[2, 2] + prm[_P_RACC]
    s01 = hf * pp[1, 0] + hr * pp[2, 0]
    s11 = pp[0, 0] + prm[_P_RGYRO]
    det = s00 * s11 - s01 * s01
    if not (math.isfinite(det) and det != 0.0):
        return False
    i00, i01, i11 = s11 / det, -s01 / det, s00 / det       # S^-1 (symmetric)
    y0, y1 = ay - zp0, yaw_rate - zp1
    k0 = np.empty(_N_X)
    k1 = np.empty(_N_X)
    for i in range(_N_X):
        c0, c1 = hf * pp[i, 1] + hr * pp[i, 2], pp[i, 0]     # P_xz row i
        k0[i] = c0 * i00 + c1 * i01
        k1[i] = c0 * i01 + c1 * i11
        x[i] = mean[i] + (k0[i] * y0 + k1[i] * y1)
    for j in range(_N_X):
        sk0, sk1 = s00 * k0[j] + s01 * k1[j], s01 * k0[j] + s11 * k1[j]      # (S K')[:, j]
        for i in range(j + 1):
            v = pp[i, j] - (k0[i] * sk0 + k1[i] * sk1)
            p[i, j] = v
            p[j, i] = v
    # 5. Normalised innovation squared y' S^-1 y, the tuning check (mean = dim z = 2).
    st[_ST_NIS] = (y0 * i00 + y1 * i01) * y0 + (y0 * i01 + y1 * i11) * y1
    return True


@njit
def _step_kernel(x, p, chol, shares, st, prm, ay, yaw_rate, vx, d, fx, fz, mass, valid, dt, dt_c,
                 q11, q12, q22, q33, q44) -> int:
    """One sample (`LateralForceEstimator.step`): d, fx, fz (4,); dt as given, dt_c clamped; q..:
    the dt-only terms of Q. Returns the `_OUT_*` bits."""
    ok = valid and mass > 0.0 and dt > 0.0
    for v in (ay, yaw_rate, vx, mass, dt):
        ok = ok and math.isfinite(v)
    for i in range(4):
        ok = ok and math.isfinite(d[i]) and math.isfinite(fx[i]) and math.isfinite(fz[i])
    iz = prm[_P_IZ] * (mass / prm[_P_MNOM] if ok else 1.0)
    m_noise = prm[_P_MNOISE] * dt_c / iz
    q00 = m_noise * m_noise
    started = st[_ST_STARTED] != 0.0
    if not ok:
        if started:
            # Without data the forces are as uncertain as their random walk makes them.
            p[0, 0] += q00
            p[1, 1] += q11
            p[1, 2] += q12
            p[2, 1] += q12
            p[2, 2] += q22
            p[3, 3] += q33
            p[4, 4] += q44
            if not _healthy(x, p, chol, st, prm):
                _reset(x, p, st, prm)
                st[_ST_NIS] = math.nan
                st[_ST_DELTA_PREV] = math.nan
                return _OUT_RESET
        st[_ST_NIS] = math.nan
        st[_ST_DELTA_PREV] = math.nan        # no steer rate across a gap
        return 0
    delta_front = 0.5 * (d[0] + d[1])
    d_delta = delta_front - st[_ST_DELTA_PREV] if math.isfinite(st[_ST_DELTA_PREV]) else 0.0
    st[_ST_DELTA_PREV] = delta_front
    _split(fz[0], fz[1], fz[2], fz[3], shares)       # 1. left/right shares from the loads
    if not started:
        # Initialise from the measurements: r from the gyro, the axle forces from m a_y split by
        # the static moment balance (b/L front, a/L rear: geometry, not a tyre model).
        a, b = prm[_P_A], prm[_P_B]
        total = mass * ay
        _reset(x, p, st, prm)
        x[0], x[1], x[2] = yaw_rate, total * b / (a + b), total * a / (a + b)
        st[_ST_STARTED] = 1.0
        st[_ST_NIS] = math.nan
        return _OUT_OK
    good = _predict_update(x, p, chol, st, prm, ay, yaw_rate, vx, d, fx, shares, mass, dt_c,
                           d_delta, iz, q00, q11, q12, q22, q33, q44)
    if not good:
        for i in range(_N_X):
            x[i] = math.nan                  # let the health check reset
    st[_ST_CHOL_OK] = 0.0
    # 6. Health: finite, symmetric positive definite, bounded; otherwise reset and say so.
    if not _healthy(x, p, chol, st, prm):
        _reset(x, p, st, prm)
        st[_ST_NIS] = math.nan
        return _OUT_RESET
    return _OUT_OK


@njit
def _outputs(x: np.ndarray, p: np.ndarray, shares: np.ndarray, ok: bool
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-wheel forces and 1-sigma from the axle states and the shares (held when not ok)."""
    ff, fr = x[1], x[2]
    sf, sr = math.sqrt(max(p[1, 1], 0.0)), math.sqrt(max(p[2, 2], 0.0))
    fy = np.array([shares[0] * ff, shares[1] * ff, shares[2] * fr, shares[3] * fr])
    fy_std = np.array([shares[0] * sf, shares[1] * sf, shares[2] * sr, shares[3] * sr])
    return fy, fy_std, np.full(4, ok)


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
        self._r_acc, self._r_gyro = float(accel_var), float(gyro_var)
        # Axle forces from (total force, yaw moment): F_yf = (b F + M)/L, F_yr = (a F - M)/L.
        a, b = g.cg_to_front_axle, g.cg_to_rear_axle
        self._to_axles = np.array([[b, 1.0], [a, -1.0]]) / (a + b)
        self._scale, wm, wc = _merwe_weights(_N_X, config.sigma_alpha, 2.0, 3.0 - _N_X)
        self._prm = self._params(wm, wc)
        # The filter's own state, arrays the kernel updates in place (layouts: `_step_kernel`).
        self._x = np.zeros(_N_X)
        self._P = np.zeros((_N_X, _N_X))
        self._chol = np.zeros((_N_X, _N_X))
        self._shares = np.full(4, 0.5)
        self._st = np.array([0.0, math.nan, math.nan, 0.0])
        _reset(self._x, self._P, self._st, self._prm)
        self._q_cache: dict[float, np.ndarray] = {}
        self._q_float: dict[float, tuple[float, ...]] = {}
        self._d = np.zeros(4)           # input buffers of the kernel
        self._fx_in = np.zeros(4)
        self._fz_in = np.zeros(4)
        self.resets = 0

    def _params(self, wm: np.ndarray, wc: np.ndarray) -> np.ndarray:
        """The kernel's constants (layout `_P_*`)."""
        g, c = self.geometry, self.config
        prm = np.zeros(_N_PRM)
        prm[_P_A], prm[_P_B] = g.cg_to_front_axle, g.cg_to_rear_axle
        prm[_P_XW:_P_XW + 4] = (g.cg_to_front_axle, g.cg_to_front_axle, -g.cg_to_rear_axle,
                                -g.cg_to_rear_axle)                                   # m
        prm[_P_YW:_P_YW + 4] = np.array([g.track_front, -g.track_front, g.track_rear,
                                         -g.track_rear]) / 2.0                        # m
        prm[_P_RACC], prm[_P_RGYRO] = self._r_acc, self._r_gyro
        prm[_P_WM0], prm[_P_WM1], prm[_P_WC0], prm[_P_WC1] = wm[0], wm[1], wc[0], wc[1]
        prm[_P_SCALE] = self._scale
        prm[_P_MAXVAR] = c.max_force_std * c.max_force_std
        prm[_P_VXMIN] = c.slip_rate_vx_min
        prm[_P_IZ], prm[_P_MNOM] = g.yaw_inertia, g.mass_nominal
        prm[_P_MNOISE] = c.yaw_moment_noise
        # covariance at (re)start: gyro variance, force and stiffness spreads
        prm[_P_P0:_P_P0 + _N_X] = ([self._r_gyro] + [c.initial_force_std ** 2] * 2
                                   + [c.stiffness_std ** 2] * 2)
        return prm

    # -- state handling ---------------------------------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        return self._x.copy()

    @property
    def P(self) -> np.ndarray:
        return self._P.copy()

    @property
    def nis(self) -> float:
        """Normalised innovation squared of the last update (NaN when there was none)."""
        return float(self._st[_ST_NIS])

    def reset(self) -> None:
        """Forget the estimate; the next valid sample restarts the filter."""
        _reset(self._x, self._P, self._st, self._prm)
        self.resets += 1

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
        """The non-zero dt-only entries of `_q` as floats: Q_ff, Q_fr (= Q_rf), Q_rr_axle, Q_CfCf,
        Q_CrCr (indices (1,1), (1,2), (2,2), (3,3), (4,4)); Q_rr follows the mass (kernel)."""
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

        Steps (the kernel `_step_kernel`): 1. left/right shares of each axle force from the loads;
        2. the yaw-plane model's coefficients for this sample's inputs; 3. predict with Merwe
        sigma points; 4. update with z = [a_y, r] in closed form; 5. NIS; 6. health check.
        """
        d_in, fx_in, fz_in = self._d, self._fx_in, self._fz_in
        try:
            d_in[:] = delta
            fx_in[:] = fx
            fz_in[:] = fz
            shapes_ok = True
        except (TypeError, ValueError):     # malformed input is bad data, not a crash
            d_in[:] = fx_in[:] = fz_in[:] = 0.0
            shapes_ok = False
        try:
            ay, yaw_rate, vx, mass, dt = float(ay), float(yaw_rate), float(vx), float(mass), float(dt)
        except (TypeError, ValueError):
            ay = yaw_rate = vx = mass = dt = math.nan
        dt_c = min(max(dt, _DT_MIN), _DT_MAX) if math.isfinite(dt) else 0.01
        q11, q12, q22, q33, q44 = self._q_terms(dt_c)
        code = _step_kernel(self._x, self._P, self._chol, self._shares, self._st, self._prm, ay,
                            yaw_rate, vx, d_in, fx_in, fz_in, mass, bool(valid) and shapes_ok, dt,
                            dt_c, q11, q12, q22, q33, q44)
        if code & _OUT_RESET:
            self.resets += 1
        return _outputs(self._x, self._P, self._shares, bool(code & _OUT_OK))
