"""The slip filter's kernel: the per-wheel scalar UKF of `vehcan.estimators.slip` (eqs. 3-6)
written out in scalars, plain Python or compiled via `vehcan.filters.jit`, bit for bit the same.

`SlipEstimator` packs its constants in the `_K_*` layout (`SlipEstimator._params`) and calls
`_slip_step` once a sample for the four wheels; its methods `_fx`, `_hx`, `_q`, `_r` are the
readable form of what `_wheel` computes, and the steps are numbered as in its module's docstring.
"""
from __future__ import annotations

import math

from ..filters.jit import helper

# Scaled sigma points for n = 1 (van der Merwe): alpha = 1, beta = 2, kappa = 2.
_N_PLUS_LAMBDA = 3.0                              # alpha^2 (n + kappa)
_WM = (2.0 / 3.0, 1.0 / 6.0, 1.0 / 6.0)           # mean weights, centre first
_WC = (2.0 / 3.0 + 2.0, 1.0 / 6.0, 1.0 / 6.0)     # covariance weights: centre + (1 - alpha^2 + beta)
_OMEGA_FLOOR = 0.5        # rad/s: |w| is clamped to this in eq. 3 so 1/w stays bounded
_P_FLOOR = 1e-12          # 1: variance never drops below this (keeps the sigma points distinct)


# Kernel constants (`SlipEstimator._params`).
(_K_RADIUS, _K_LEVER, _K_INERTIA, _K_SLOPE, _K_MU, _K_MU_LOW, _K_TRUST, _K_MIN_SLOPE, _K_TQ_VAR,
 _K_REL_VAR, _K_RW_VAR, _K_WD_VAR, _K_ACC_STD, _K_P0, _K_MAX_VAR, _K_MIN_SPEED, _K_LIMIT,
 _K_MIN_FZ) = range(18)
_N_K = 18
_WM0, _WM1, _WM2 = _WM
_WC0, _WC1, _WC2 = _WC


@helper
def _r_torque(prm: tuple, f_norm: float, fz: float) -> float:
    """`SlipEstimator._r` (R of eq. 6, N^2 m^2) on the kernel constants."""
    (_, lever, _, k, mu, mu_low, _, _, tq_var, rel_var, _, _, _, _, _, _, _, _) = prm
    lam = mu / k * math.atanh(min(f_norm / mu, 0.99))
    cn = mu * math.tanh(k * lam / mu)
    spread = cn - mu_low * math.tanh(k * lam / mu_low)
    arm = fz * lever
    return tq_var + rel_var * (arm * cn) * (arm * cn) + (arm * spread) * (arm * spread)


@helper
def _wheel(prm: tuple, m: float, p: float, flag: bool, gated: bool, nis: float, torque: float,
           omega: float, omega_dot: float, fz: float, ok: bool, ax: float, dt: float, common: bool
           ) -> tuple[float, float, bool, bool, float, int]:
    """One wheel of `SlipEstimator.step` from (slip m, variance p): (slip, var, valid, gated, nis,
    resets). One function for the whole wheel (a call per wheel costs more than its branches)."""
    (radius, lever, inertia, k_slip, mu, _, trust, min_slope, _, _, rw_var, wd_var, acc_std, p0,
     max_var, min_speed, limit, min_fz) = prm                 # the `_K_*` layout
    if not (common and ok and math.isfinite(torque + omega + omega_dot + fz)):  # NaN / inf: sum
        # Missing data: hold lambda, let the variance grow as an unobserved prediction would.
        if dt > 0.0:
            p = min(p + dt * rw_var, p0)
        return m, p, False, True, nis, 0
    if abs(omega) * radius < min_speed:
        # Eq. 2 is 0/0 near standstill and eq. 3 stiff: hold lambda = 0 and re-acquire later
        # (`reset` of this wheel).
        return 0.0, p0, False, True, nis, 0
    sign = 1.0 if omega >= 0.0 else -1.0
    w = sign * max(abs(omega), _OMEGA_FLOOR)   # eq. 3 divides by w

    # 1. Sigma points of the prior, propagated through eq. 4 (`_fx`, written out);
    #    P- = sum Wc (chi - m-)^2 + Q (`_q`).
    s = math.sqrt(_N_PLUS_LAMBDA * p)
    c1, c2 = omega_dot / w, ax / (w * radius)
    s0, s1, s2 = m + 1.0, (m + s) + 1.0, (m - s) + 1.0
    x0 = m + dt * (c1 * s0 - c2 * s0 * s0)
    x1 = (m + s) + dt * (c1 * s1 - c2 * s1 * s1)
    x2 = (m - s) + dt * (c1 * s2 - c2 * s2 * s2)
    m = _WM0 * x0 + _WM1 * x1 + _WM2 * x2
    p = _WC0 * (x0 - m) * (x0 - m) + _WC1 * (x1 - m) * (x1 - m) + _WC2 * (x2 - m) * (x2 - m)
    g = dt * (1.0 + m) / abs(w)
    accel = (1.0 + m) * acc_std / radius
    p += dt * rw_var + g * g * (wd_var + accel * accel)
    if not (math.isfinite(m) and math.isfinite(p)):
        # restart the wheel from lambda = 0 (`reset` of this wheel) and count it
        return 0.0, p0, False, gated, nis, 1
    m = min(max(m, -limit), limit)

    # 2. Trust gate: the modal curve says nothing near the (unknown) peak, nor at lift-off.
    f_norm = abs(torque - inertia * omega_dot) / max(fz * lever, 1e-9)
    t = math.tanh(k_slip * m / mu)
    slope = k_slip * (1.0 - t * t)                # `modal_slope`
    force_gated = fz < min_fz or f_norm > trust * mu
    gated = force_gated or slope < min_slope * k_slip
    if gated and not force_gated and f_norm < 0.5 * mu * abs(t):
        # Only the slope gate holds the update off, and the curve at the state gives more than
        # twice the measured force: the state sits far up a flat part of the curve that the data
        # says the tyre is not on (it got there on impossible inputs; on a clean one the
        # prediction would never bring it back). Restart from the data (step 6).
        return _restart_from_data(prm, sign, torque, omega_dot, fz, gated, nis)
    if not gated:
        # 3. Redraw sigma points from the prediction and push them through eq. 6 (`_hx`).
        s = math.sqrt(_N_PLUS_LAMBDA * p)
        fs, iwd = fz * sign, inertia * omega_dot
        xa, xb = m + s, m - s
        y0 = fs * (mu * math.tanh(k_slip * m / mu)) * lever + iwd
        y1 = fs * (mu * math.tanh(k_slip * xa / mu)) * lever + iwd
        y2 = fs * (mu * math.tanh(k_slip * xb / mu)) * lever + iwd
        y = _WM0 * y0 + _WM1 * y1 + _WM2 * y2
        # 4. Innovation covariance S = sum Wc (Y - y)^2 + R, cross covariance Pxy.
        pyy = (_WC0 * (y0 - y) * (y0 - y) + _WC1 * (y1 - y) * (y1 - y) + _WC2 * (y2 - y) * (y2 - y)
               + _r_torque(prm, f_norm, fz))
        pxy = _WC0 * (m - m) * (y0 - y) + _WC1 * (xa - m) * (y1 - y) + _WC2 * (xb - m) * (y2 - y)
        # 5. Gain and correction: K = Pxy / S, m+ = m- + K (T - y), P+ = P- - K^2 S.
        k = pxy / pyy
        innov = torque - y
        m += k * innov
        p -= k * k * pyy
        nis = innov * innov / pyy
    # 6. Health: a NaN never enters the state (checked before clipping, which would hide it);
    #    an unhealthy wheel restarts from lambda = 0 (`reset` of this wheel), counted. A state at
    #    its clip says only that the model was driven beyond its range: on the clip the curve is
    #    flat, every update is gated and the state would stay there. It restarts from the data
    #    instead (the slip the nominal curve gives the measured force, on its trusted part; else
    #    0), with the initial variance, invalid until it has converged again.
    if not (math.isfinite(m) and math.isfinite(p)):
        return 0.0, p0, False, gated, nis, 1
    if abs(m) >= limit:
        return _restart_from_data(prm, sign, torque, omega_dot, fz, gated, nis)
    p = min(max(p, _P_FLOOR), p0)   # a gated filter's variance grows, but not past P0
    return m, p, p <= max_var, gated, nis, 0


@helper
def _restart_from_data(prm: tuple, sign: float, torque: float, omega_dot: float, fz: float,
                       gated: bool, nis: float) -> tuple[float, float, bool, bool, float, int]:
    """A wheel's restart (`_wheel`, step 6): the slip the nominal curve gives the measured force
    where that is on the curve's trusted part, else 0; the initial variance; invalid; counted."""
    (_, lever, inertia, k_slip, mu, _, trust, _, _, _, _, _, _, p0, _, _, _, _) = prm
    ratio = sign * (torque - inertia * omega_dot) / max(fz * lever, 1e-9)
    m = mu / k_slip * math.atanh(ratio / mu) if abs(ratio) < trust * mu else 0.0
    return m, p0, False, gated, nis, 1


def _slip_step(slip, var, valid, gated, nis, prm, t, w, wd, f, ok, ax, dt, common):
    """The four wheels of `SlipEstimator.step` (a kernel, `vehcan.filters.jit`): per-wheel tuples
    of 4 in; (slip, var, valid, gated, nis) tuples of 4 and the count of resets out."""
    a = _wheel(prm, slip[0], var[0], valid[0], gated[0], nis[0], t[0], w[0], wd[0], f[0], ok[0],
               ax, dt, common)
    b = _wheel(prm, slip[1], var[1], valid[1], gated[1], nis[1], t[1], w[1], wd[1], f[1], ok[1],
               ax, dt, common)
    c = _wheel(prm, slip[2], var[2], valid[2], gated[2], nis[2], t[2], w[2], wd[2], f[2], ok[2],
               ax, dt, common)
    d = _wheel(prm, slip[3], var[3], valid[3], gated[3], nis[3], t[3], w[3], wd[3], f[3], ok[3],
               ax, dt, common)
    return ((a[0], b[0], c[0], d[0]), (a[1], b[1], c[1], d[1]), (a[2], b[2], c[2], d[2]),
            (a[3], b[3], c[3], d[3]), (a[4], b[4], c[4], d[4]), a[5] + b[5] + c[5] + d[5])
