"""The lateral-force UKF of `vehcan.estimators.lateral_force`, written out as a per-sample kernel.

The filter in scalar floats and tuples (5 states, 2 measurements: at these sizes numpy's per-call
overhead costs more than the flops) as a kernel (`vehcan.filters.jit`: plain Python in the daemon,
compiled by numba where throughput matters, the same operations in the same order, so the same
results bit for bit; tests/test_kernels.py). It is the filterpy UnscentedKalmanFilter with
MerweScaledSigmaPoints, step for step, with both unscented transforms in closed form, which is
exact for this model: the measurement model is linear, and the process model is quadratic in the
state (a stiffness state times an affine slip-angle change), for which the sigma-point sums reduce
to J P J' plus the quadratic terms' contribution (see the prediction step in `_predict_update`).
Tests check one steered step against filterpy's sigma points to 1e-7. The numpy `_fx` and `_hx`
below are the models in filterpy's calling convention (the reference), `_merwe_weights` its
sigma-point weights.

The model itself (state, inputs, noise, observability) is described in `lateral_force`.
"""
from __future__ import annotations

import math
from enum import IntEnum

import numpy as np

from ..filters.jit import helper
from .lateral_split import axle_shares


class S(IntEnum):
    """Named state indices (the state x of `lateral_force`'s docstring)."""
    R = 0      # rad/s
    FYF = 1    # N
    FYR = 2    # N
    CF = 3     # N/rad
    CR = 4     # N/rad


_N_X, _N_Z = 5, 2


def _fx(x: np.ndarray, dt: float, *, kf: float, kr: float, m0: float, iz: float, cf: float,
        cr: float, fy0: float, mass: float, vx: float, d_delta: float, a: float, b: float,
        slip_on: bool) -> np.ndarray:
    """Process model: I_z dr/dt = kf F_yf + kr F_yr + m0; each axle force moves by its tangent
    stiffness times its slip-angle change (`lateral_force` docstring); stiffnesses are random walks.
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


# -- the per-sample kernel ----------------------------------------------------------------------
# State as tuples (`vehcan.filters.jit`): x (5,) and P (5 rows of 5, exactly symmetric), the lower
# Cholesky factor of scale * P from the last health check (rows of 5; only valid with chol_ok).
Row5 = tuple[float, float, float, float, float]
Mat5 = tuple[Row5, Row5, Row5, Row5, Row5]
_ZERO5: Row5 = (0.0, 0.0, 0.0, 0.0, 0.0)
_ZERO55: Mat5 = (_ZERO5, _ZERO5, _ZERO5, _ZERO5, _ZERO5)
_OUT_OK, _OUT_RESET = 1, 2     # bits of the kernel's result code


@helper
def _cholesky(a: Mat5, scale: float) -> tuple[bool, Mat5]:
    """Lower Cholesky factor (5 rows, zeros above the diagonal) of ``scale * a`` from its lower
    triangle, as numpy.linalg.cholesky; (False, zeros) where that raises (a pivot not > 0, NaN
    included). Written out for n = 5 (the loops of the textbook algorithm cost more than its
    flops in CPython)."""
    sqrt = math.sqrt
    a0, a1, a2, a3, a4 = a
    v = scale * a0[0]
    if not v > 0.0:
        return False, _ZERO55
    l00 = sqrt(v)
    l10 = scale * a1[0] / l00
    l20 = scale * a2[0] / l00
    l30 = scale * a3[0] / l00
    l40 = scale * a4[0] / l00
    v = scale * a1[1] - l10 * l10
    if not v > 0.0:
        return False, _ZERO55
    l11 = sqrt(v)
    l21 = (scale * a2[1] - l20 * l10) / l11
    l31 = (scale * a3[1] - l30 * l10) / l11
    l41 = (scale * a4[1] - l40 * l10) / l11
    v = scale * a2[2] - l20 * l20 - l21 * l21
    if not v > 0.0:
        return False, _ZERO55
    l22 = sqrt(v)
    l32 = (scale * a3[2] - l30 * l20 - l31 * l21) / l22
    l42 = (scale * a4[2] - l40 * l20 - l41 * l21) / l22
    v = scale * a3[3] - l30 * l30 - l31 * l31 - l32 * l32
    if not v > 0.0:
        return False, _ZERO55
    l33 = sqrt(v)
    l43 = (scale * a4[3] - l40 * l30 - l41 * l31 - l42 * l32) / l33
    v = scale * a4[4] - l40 * l40 - l41 * l41 - l42 * l42 - l43 * l43
    if not v > 0.0:
        return False, _ZERO55
    l44 = sqrt(v)
    return True, ((l00, 0.0, 0.0, 0.0, 0.0), (l10, l11, 0.0, 0.0, 0.0), (l20, l21, l22, 0.0, 0.0),
                  (l30, l31, l32, l33, 0.0), (l40, l41, l42, l43, l44))


@helper
def _finite5(r: Row5) -> bool:
    """All five finite: a NaN or an infinity makes the sum non-finite (inf - inf is NaN); the sum
    of finite values overflows only beyond 1e307, where the filter is unhealthy anyway."""
    return math.isfinite(r[0] + r[1] + r[2] + r[3] + r[4])


@helper
def _healthy(x: Row5, p: Mat5, scale: float, max_var: float) -> tuple[bool, bool, Mat5]:
    """(healthy, chol ok, chol): finite state, symmetric positive-definite covariance (its
    Cholesky factor, of scale * P, is kept as the square root of the next prediction's sigma
    points), force spread below the limit. P is exactly symmetric by construction."""
    # `_finite5` of x and of each row, written out (a call per row costs more than the sum)
    isfinite = math.isfinite
    p0, p1, p2, p3, p4 = p
    if not (isfinite(x[0] + x[1] + x[2] + x[3] + x[4])
            and isfinite(p0[0] + p0[1] + p0[2] + p0[3] + p0[4])
            and isfinite(p1[0] + p1[1] + p1[2] + p1[3] + p1[4])
            and isfinite(p2[0] + p2[1] + p2[2] + p2[3] + p2[4])
            and isfinite(p3[0] + p3[1] + p3[2] + p3[3] + p3[4])
            and isfinite(p4[0] + p4[1] + p4[2] + p4[3] + p4[4])):
        return False, False, _ZERO55
    ok, chol = _cholesky(p, scale)
    if not ok:
        return False, False, _ZERO55
    c0, c1, c2, c3, c4 = chol
    if not (isfinite(c0[0] + c0[1] + c0[2] + c0[3] + c0[4])
            and isfinite(c1[0] + c1[1] + c1[2] + c1[3] + c1[4])
            and isfinite(c2[0] + c2[1] + c2[2] + c2[3] + c2[4])
            and isfinite(c3[0] + c3[1] + c3[2] + c3[3] + c3[4])
            and isfinite(c4[0] + c4[1] + c4[2] + c4[3] + c4[4])):
        return False, False, _ZERO55
    return max(p1[1], p2[2]) < max_var, True, chol


@helper
def _predict_update(x: Row5, p: Mat5, chol: Mat5, prm: tuple, ay: float, yaw_rate: float,
                    vx: float, d: tuple, fx: tuple, s_l: tuple, mass: float, dt: float,
                    d_delta: float, iz: float, q: tuple) -> tuple[bool, Row5, Mat5, float]:
    """Steps 2-5 of `LateralForceEstimator.step` on a started filter with good inputs: (ok, x+,
    P+, NIS); not ok where the prediction or the update broke down (a non-finite prediction, a
    singular innovation covariance), and the caller resets."""
    a, b, xw, yw, r_acc, r_gyro, wm, wc, vx_min = (prm[0], prm[1], prm[2], prm[3], prm[4], prm[5],
                                                   prm[6], prm[7], prm[8])
    q00, q11, q12, q22, q33, q44 = q
    # 2. Linear coefficients of the yaw-plane model for this sample's inputs (`lateral_force` doc).
    sd0, sd1, sd2, sd3 = math.sin(d[0]), math.sin(d[1]), math.sin(d[2]), math.sin(d[3])
    cd0, cd1, cd2, cd3 = math.cos(d[0]), math.cos(d[1]), math.cos(d[2]), math.cos(d[3])
    cf = s_l[0] * cd0 + s_l[1] * cd1                               # d(F_y,veh)/d(F_axle)
    cr = s_l[2] * cd2 + s_l[3] * cd3
    kf = ((xw[0] * s_l[0] * cd0 + yw[0] * s_l[0] * sd0)            # N m / N
          + (xw[1] * s_l[1] * cd1 + yw[1] * s_l[1] * sd1))
    kr = ((xw[2] * s_l[2] * cd2 + yw[2] * s_l[2] * sd2)
          + (xw[3] * s_l[3] * cd3 + yw[3] * s_l[3] * sd3))
    fy0 = fx[0] * sd0 + fx[1] * sd1 + fx[2] * sd2 + fx[3] * sd3    # lateral Fx, N
    m0 = ((xw[0] * fx[0] * sd0 + xw[1] * fx[1] * sd1 + xw[2] * fx[2] * sd2 + xw[3] * fx[3] * sd3)
          - (yw[0] * fx[0] * cd0 + yw[1] * fx[1] * cd1 + yw[2] * fx[2] * cd2
             + yw[3] * fx[3] * cd3))                               # their yaw moment, N m
    # 3. Predict: the unscented transform of the Merwe sigma points x, x +- u_k (u_k the columns of
    #    U = chol(scale P), filterpy's points) through the model, in closed form. The model is
    #    quadratic in the state: r+ and the stiffnesses are linear, and each axle force moves by
    #    F+ = F + C g(x) with g affine in (r, F_yf, F_yr) (`lateral_force` doc), so around the mean
    #    f(x + e) = f(x) + J e + Q(e) with Q(e) = [0, e_Cf (G_f . e), e_Cr (G_r . e), 0, 0]. For
    #    such an f the sigma-point sums reduce exactly to
    #      mean = f(x) + 2 w sum_k Q(u_k) = f(x) + [0, G_f . P_{Cf,0:3}, G_r . P_{Cr,0:3}, 0, 0],
    #      P-   = J P J' + W0c d d' + 2 w sum_k (Q(u_k) + d)(Q(u_k) + d)' + Q_noise,
    #    with w the sigma weight, 2 w scale = 1, d = f(x) - mean: the same numbers as pushing the
    #    11 points through f one by one (to round-off; tested against filterpy), a third of the
    #    arithmetic.
    w = wm[1]
    wc0 = wc[0]
    x0, x1, x2, x3, x4 = x
    p0, p1, p2, p3, p4 = p
    r_dot = (kf * x1 + kr * x2 + m0) / iz
    j01, j02 = dt * kf / iz, dt * kr / iz                         # d(r+)/d(F_yf), d(r+)/d(F_yr)
    if vx >= vx_min:
        mvx = mass * vx
        beta_dot = (cf * x1 + cr * x2 + fy0) / mvx - x0           # (a_y - r v_x)/v_x
        g_f = d_delta - dt * (beta_dot + a * r_dot / vx)
        g_r = -dt * (beta_dot - b * r_dot / vx)
        # gradients of g_f, g_r with respect to (r, F_yf, F_yr)
        gf0, gf1, gf2 = dt, -dt * (cf / mvx + a * kf / (iz * vx)), -dt * (cr / mvx + a * kr / (iz * vx))
        gr0, gr1, gr2 = dt, -dt * (cf / mvx - b * kf / (iz * vx)), -dt * (cr / mvx - b * kr / (iz * vx))
        (l00, _, _, _, _), (l10, l11, _, _, _), (l20, l21, l22, _, _), (l30, l31, l32, _, _), \
            (l40, l41, l42, _, _) = chol
        # Q(u_k) per column k of U; u_k is zero above row k, so Q(u_3) = Q(u_4) = 0
        qf0 = l30 * (gf0 * l00 + gf1 * l10 + gf2 * l20)
        qf1 = l31 * (gf1 * l11 + gf2 * l21)
        qf2 = l32 * (gf2 * l22)
        qr0 = l40 * (gr0 * l00 + gr1 * l10 + gr2 * l20)
        qr1 = l41 * (gr1 * l11 + gr2 * l21)
        qr2 = l42 * (gr2 * l22)
        sq_f = 2.0 * w * (qf0 + qf1 + qf2)
        sq_r = 2.0 * w * (qr0 + qr1 + qr2)
        m_f = x1 + x3 * g_f + sq_f
        m_h = x2 + x4 * g_r + sq_r
        df, dr = -sq_f, -sq_r                                     # f(x) - mean
        ef0, ef1, ef2 = qf0 + df, qf1 + df, qf2 + df
        er0, er1, er2 = qr0 + dr, qr1 + dr, qr2 + dr
        c_ff = wc0 * df * df + 2.0 * w * (ef0 * ef0 + ef1 * ef1 + ef2 * ef2 + 2.0 * df * df)
        c_fr = wc0 * df * dr + 2.0 * w * (ef0 * er0 + ef1 * er1 + ef2 * er2 + 2.0 * df * dr)
        c_rr = wc0 * dr * dr + 2.0 * w * (er0 * er0 + er1 * er1 + er2 * er2 + 2.0 * dr * dr)
        # Jacobian rows of F_yf+ and F_yr+ at the mean
        b10, b11, b12, b13 = x3 * gf0, 1.0 + x3 * gf1, x3 * gf2, g_f
        b20, b21, b22, b24 = x4 * gr0, x4 * gr1, 1.0 + x4 * gr2, g_r
    else:
        m_f, m_h = x1, x2
        c_ff = c_fr = c_rr = 0.0
        b10, b11, b12, b13 = 0.0, 1.0, 0.0, 0.0
        b20, b21, b22, b24 = 0.0, 0.0, 1.0, 0.0
    m_r, m_cf, m_cr = x0 + dt * r_dot, x3, x4
    # J P: rows r+, F_yf+, F_yr+ (the stiffness rows of J are unit rows)
    a00, a01, a02, a03, a04 = (p0[0] + j01 * p1[0] + j02 * p2[0], p0[1] + j01 * p1[1] + j02 * p2[1],
                               p0[2] + j01 * p1[2] + j02 * p2[2], p0[3] + j01 * p1[3] + j02 * p2[3],
                               p0[4] + j01 * p1[4] + j02 * p2[4])
    a10, a11, a12, a13, a14 = (b10 * p0[0] + b11 * p1[0] + b12 * p2[0] + b13 * p3[0],
                               b10 * p0[1] + b11 * p1[1] + b12 * p2[1] + b13 * p3[1],
                               b10 * p0[2] + b11 * p1[2] + b12 * p2[2] + b13 * p3[2],
                               b10 * p0[3] + b11 * p1[3] + b12 * p2[3] + b13 * p3[3],
                               b10 * p0[4] + b11 * p1[4] + b12 * p2[4] + b13 * p3[4])
    a20, a21, a22, a24 = (b20 * p0[0] + b21 * p1[0] + b22 * p2[0] + b24 * p4[0],
                          b20 * p0[1] + b21 * p1[1] + b22 * p2[1] + b24 * p4[1],
                          b20 * p0[2] + b21 * p1[2] + b22 * p2[2] + b24 * p4[2],
                          b20 * p0[4] + b21 * p1[4] + b22 * p2[4] + b24 * p4[4])
    a23 = b20 * p0[3] + b21 * p1[3] + b22 * p2[3] + b24 * p4[3]
    # (J P) J', upper triangle, plus the quadratic terms' block
    p00 = a00 + j01 * a01 + j02 * a02
    p01 = b10 * a00 + b11 * a01 + b12 * a02 + b13 * a03
    p02 = b20 * a00 + b21 * a01 + b22 * a02 + b24 * a04
    p03, p04 = a03, a04
    p11 = b10 * a10 + b11 * a11 + b12 * a12 + b13 * a13 + c_ff
    p12 = b20 * a10 + b21 * a11 + b22 * a12 + b24 * a14 + c_fr
    p13, p14 = a13, a14
    p22 = b20 * a20 + b21 * a21 + b22 * a22 + b24 * a24 + c_rr
    p23, p24 = a23, a24
    p33, p34, p44 = p3[3], p3[4], p4[4]
    p00 += q00
    p11 += q11
    p12 += q12
    p22 += q22
    p33 += q33
    p44 += q44
    isfinite = math.isfinite     # `_finite5` of each group of five, written out
    if not (isfinite(m_r + m_f + m_h + m_cf + m_cr) and isfinite(p00 + p01 + p02 + p03 + p04)
            and isfinite(p11 + p12 + p13 + p14 + p22) and isfinite(p23 + p24 + p33 + p34 + p44)):
        return False, x, p, math.nan
    # 4. Update, z = [a_y, r]. The measurement model is linear in the state
    #    (h = H x + [fy0/m, 0], H = [[0, cf/m, cr/m, 0, 0], [1, 0, 0, 0, 0]]), so the unscented
    #    transform of the redrawn sigma points is exact and equals its closed form:
    #    z^ = H x-, S = H P- H' + R, P_xz = P- H'; then K = P_xz S^-1, x+ = x- + K (z - z^),
    #    P+ = P- - K S K'. (Checked against filterpy's sigma-point update in the tests.)
    hf, hr = cf / mass, cr / mass
    zp0 = hf * m_f + hr * m_h + fy0 / mass
    zp1 = m_r
    s00 = hf * hf * p11 + 2.0 * hf * hr * p12 + hr * hr * p22 + r_acc
    s01 = hf * p01 + hr * p02
    s11 = p00 + r_gyro
    c00, c01 = hf * p01 + hr * p02, p00                 # P_xz, row by row
    c10, c11 = hf * p11 + hr * p12, p01
    c20, c21 = hf * p12 + hr * p22, p02
    c30, c31 = hf * p13 + hr * p23, p03
    c40, c41 = hf * p14 + hr * p24, p04
    det = s00 * s11 - s01 * s01
    if not (math.isfinite(det) and det != 0.0):
        return False, x, p, math.nan
    i00, i01, i11 = s11 / det, -s01 / det, s00 / det       # S^-1 (symmetric)
    y0, y1 = ay - zp0, yaw_rate - zp1
    k00, k01 = c00 * i00 + c01 * i01, c00 * i01 + c01 * i11
    k10, k11 = c10 * i00 + c11 * i01, c10 * i01 + c11 * i11
    k20, k21 = c20 * i00 + c21 * i01, c20 * i01 + c21 * i11
    k30, k31 = c30 * i00 + c31 * i01, c30 * i01 + c31 * i11
    k40, k41 = c40 * i00 + c41 * i01, c40 * i01 + c41 * i11
    xn = (m_r + (k00 * y0 + k01 * y1), m_f + (k10 * y0 + k11 * y1), m_h + (k20 * y0 + k21 * y1),
          m_cf + (k30 * y0 + k31 * y1), m_cr + (k40 * y0 + k41 * y1))
    a0, b0 = s00 * k00 + s01 * k01, s01 * k00 + s11 * k01       # S K', column by column
    a1, b1 = s00 * k10 + s01 * k11, s01 * k10 + s11 * k11
    a2, b2 = s00 * k20 + s01 * k21, s01 * k20 + s11 * k21
    a3, b3 = s00 * k30 + s01 * k31, s01 * k30 + s11 * k31
    a4, b4 = s00 * k40 + s01 * k41, s01 * k40 + s11 * k41
    n00 = p00 - (k00 * a0 + k01 * b0)
    n01 = p01 - (k00 * a1 + k01 * b1)
    n02 = p02 - (k00 * a2 + k01 * b2)
    n03 = p03 - (k00 * a3 + k01 * b3)
    n04 = p04 - (k00 * a4 + k01 * b4)
    n11 = p11 - (k10 * a1 + k11 * b1)
    n12 = p12 - (k10 * a2 + k11 * b2)
    n13 = p13 - (k10 * a3 + k11 * b3)
    n14 = p14 - (k10 * a4 + k11 * b4)
    n22 = p22 - (k20 * a2 + k21 * b2)
    n23 = p23 - (k20 * a3 + k21 * b3)
    n24 = p24 - (k20 * a4 + k21 * b4)
    n33 = p33 - (k30 * a3 + k31 * b3)
    n34 = p34 - (k30 * a4 + k31 * b4)
    n44 = p44 - (k40 * a4 + k41 * b4)
    pn = ((n00, n01, n02, n03, n04), (n01, n11, n12, n13, n14), (n02, n12, n22, n23, n24),
          (n03, n13, n23, n33, n34), (n04, n14, n24, n34, n44))
    # 5. Normalised innovation squared y' S^-1 y, the tuning check (mean = dim z = 2).
    nis = (y0 * i00 + y1 * i01) * y0 + (y0 * i01 + y1 * i11) * y1
    return True, xn, pn, nis


def _lateral_step(x: Row5, p: Mat5, chol: Mat5, chol_ok: bool, started: bool, delta_prev: float,
                  shares: tuple, prm: tuple, ay: float, yaw_rate: float, vx: float, d: tuple,
                  fx: tuple, fz: tuple, mass: float, valid: bool, dt: float, dt_c: float,
                  q: tuple) -> tuple:
    """One sample of `LateralForceEstimator.step` (a kernel, `vehcan.filters.jit`). d, fx, fz: (4,)
    tuples; dt as given, dt_c clamped; q: the dt-only terms of Q (Q_ff, Q_fr, Q_rr, Q_CfCf, Q_CrCr).
    Returns (code bits `_OUT_*`, x, P, chol, chol_ok, started, delta_prev, shares, nis)."""
    isfinite = math.isfinite
    scale, max_var, iz0, m_nom, m_noise, p0 = prm[9], prm[10], prm[11], prm[12], prm[13], prm[14]
    # every input finite (one sum: see `_finite5`)
    ok = (valid and isfinite(ay + yaw_rate + vx + mass + dt + d[0] + d[1] + d[2] + d[3])
          and isfinite(fx[0] + fx[1] + fx[2] + fx[3] + fz[0] + fz[1] + fz[2] + fz[3])
          and mass > 0.0 and dt > 0.0)
    iz = iz0 * (mass / m_nom if ok else 1.0)
    m = m_noise * dt_c / iz
    q00 = m * m
    q11, q12, q22, q33, q44 = q
    nan = math.nan
    if not ok:
        code = 0
        if started:
            # Without data the forces are as uncertain as their random walk makes them.
            r0, r1, r2, r3, r4 = p
            p = ((r0[0] + q00, r0[1], r0[2], r0[3], r0[4]),
                 (r1[0], r1[1] + q11, r1[2] + q12, r1[3], r1[4]),
                 (r2[0], r2[1] + q12, r2[2] + q22, r2[3], r2[4]),
                 (r3[0], r3[1], r3[2], r3[3] + q33, r3[4]),
                 (r4[0], r4[1], r4[2], r4[3], r4[4] + q44))
            healthy, chol_ok, chol = _healthy(x, p, scale, max_var)
            if not healthy:
                x, p, chol_ok, started, code = _ZERO5, p0, False, False, _OUT_RESET
        return code, x, p, chol, chol_ok, started, nan, shares, nan     # no steer rate across a gap
    delta_front = 0.5 * (d[0] + d[1])
    d_delta = delta_front - delta_prev if isfinite(delta_prev) else 0.0
    # 1. left/right shares of each axle force (`lateral_split`), at the last axle forces
    shares = axle_shares(fz, fx, x[1], x[2], prm[15], prm[16]) if started else axle_shares(
        fz, fx, nan, nan, prm[15], prm[16])
    if not started:
        # Initialise from the measurements: r from the gyro, the axle forces from m a_y split by
        # the static moment balance (b/L front, a/L rear: geometry, not a tyre model).
        a, b = prm[0], prm[1]
        total = mass * ay
        x = (yaw_rate, total * b / (a + b), total * a / (a + b), 0.0, 0.0)
        return _OUT_OK, x, p0, chol, False, True, delta_front, shares, nan
    if not chol_ok:
        chol_ok, chol = _cholesky(p, scale)
    nis = nan
    good = chol_ok
    if good:
        good, x, p, nis = _predict_update(x, p, chol, prm, ay, yaw_rate, vx, d, fx, shares, mass,
                                          dt_c, d_delta, iz, (q00, q11, q12, q22, q33, q44))
    if not good:
        x = (nan, nan, nan, nan, nan)                     # let the health check reset
    # 6. Health: finite, symmetric positive definite, bounded; otherwise reset and say so.
    healthy, chol_ok, chol = _healthy(x, p, scale, max_var)
    if not healthy:
        return _OUT_RESET, _ZERO5, p0, chol, False, False, delta_front, shares, nan
    return _OUT_OK, x, p, chol, chol_ok, True, delta_front, shares, nis
