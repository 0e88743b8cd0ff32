"""Fixed-step RK4 at 1 kHz with the driver in the loop; truth sampled at 100 Hz.

Why RK4 at 1 ms: with transient tyre slip the stiffest modes are the wheel-spin / carcass mode
(~160-250 rad/s, from R sqrt(C_x / J) and the slip stiffness over the relaxation length) and the
wheel-hop mode (~77 rad/s). |lambda| h <= 0.25 keeps RK4 accurate, not just stable (its stability
limit is |lambda| h ~ 2.8). An adaptive solver would waste steps on the torque discontinuities.
Inputs are held constant over each 1 ms step (zero-order hold, like a motor controller).
"""
from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from .rhs import evaluate
from .state import N_INPUTS, N_OUT, N_STATES, S

_U = int(S.U)
_R = int(S.R)
_OM = int(S.OM_FL)

STEP_S = 1e-3
SAMPLE_S = 1e-2

#: Driver's speed-error gain (1/s): a 0.5 s time constant around the feed-forward.
SPEED_GAIN = 2.0


#: Half-width (s) of the moving average that rounds the corners of the speed profile: a driver
#: (and a brake system) takes ~0.2 s to build up a deceleration, and a torque step would ring the
#: tyre's lightly damped carcass mode at 25-40 Hz, which no real car does.
SMOOTH_HALF_S = 0.1


@njit
def _profile(t: float, table):
    """Speed (m/s) and integral of speed (m) of a piecewise-linear [t, v] table (held at both ends)."""
    n = table.shape[0]
    if t <= 0.0:
        return table[0, 1], table[0, 1] * t
    dist = 0.0
    for k in range(n - 1):
        t0, t1 = table[k, 0], table[k + 1, 0]
        v0, v1 = table[k, 1], table[k + 1, 1]
        if t < t1:
            tau = t - t0
            slope = (v1 - v0) / (t1 - t0)
            return v0 + slope * tau, dist + v0 * tau + 0.5 * slope * tau * tau
        dist += 0.5 * (v0 + v1) * (t1 - t0)
    return table[n - 1, 1], dist + table[n - 1, 1] * (t - table[n - 1, 0])


@njit
def speed_reference(t: float, table):
    """Target speed (m/s) and acceleration (m/s^2): the table averaged over t +- SMOOTH_HALF_S.

    The average of a piecewise-linear profile is exact and its derivative is the centred
    difference of the profile, so speed and acceleration targets stay consistent.
    """
    h = SMOOTH_HALF_S
    v_hi, d_hi = _profile(t + h, table)
    v_lo, d_lo = _profile(t - h, table)
    return (d_hi - d_lo) / (2.0 * h), (v_hi - v_lo) / (2.0 * h)


@njit
def steering_wheel_angle(t: float, table) -> float:
    """Steering-wheel angle (rad): the sum of the programme's segments (see manoeuvres.toml)."""
    total = 0.0
    for k in range(table.shape[0]):
        kind, t0, t1, amp, freq = table[k, 0], table[k, 1], table[k, 2], table[k, 3], table[k, 4]
        if kind == 0.0:
            if t0 <= t < t1:
                total += amp * math.sin(2.0 * math.pi * freq * (t - t0))
        else:
            if t >= t1:
                total += amp
            elif t > t0:
                total += amp * (t - t0) / (t1 - t0)
    return total


#: Wheel-slip limiter of the motor controllers (the ABS / traction control every car has): torque
#: is cut linearly from full at |slip| = SLIP_LIMIT to zero at SLIP_LIMIT + SLIP_BAND. The tyre's
#: friction peak lies at |kappa| ~ 0.1-0.15, so the limiter only acts past it. Slip is measured
#: against max(|v|, SLIP_SPEED) so that it stays quiet when pulling away from standstill.
SLIP_LIMIT = 0.15
SLIP_BAND = 0.10
SLIP_SPEED = 3.0


@njit
def slip_limited_torque(demand, omega, v_wheel, radius):
    """Motor torque (N m) after the slip limiter; a brake torque never drives a wheel backwards."""
    if demand < 0.0 and omega <= 0.0:
        return 0.0
    slip = (omega * radius - v_wheel) / max(abs(v_wheel), SLIP_SPEED)
    excess = (slip if demand > 0.0 else -slip) - SLIP_LIMIT
    if excess <= 0.0:
        return demand
    if excess >= SLIP_BAND:
        return 0.0
    return demand * (1.0 - excess / SLIP_BAND)


@njit
def driver(t, x, p, speed_table, steer_table, r_nominal, drive_share, brake_share, u_out):
    """The test driver: feed-forward of the target acceleration plus a proportional speed loop.

    It knows the car's mass (plus the wheels' spin inertia, 4 J / r^2), drag and rolling
    resistance: it is part of the scenario, not of the estimator. ``r_nominal`` is the static
    loaded radius, the lever arm of the tyre force on the wheel. Torque is split by axle (drive /
    brake share), equal left and right, limited, and passed through the slip limiter.
    """
    v_ref, a_ref = speed_reference(t, speed_table)
    vx = x[_U]
    resist = p.half_rho_cda * vx * abs(vx) + p.tyre.QSY1 * p.mass * p.g * math.tanh(vx / 0.5)
    inertia = p.mass + 4.0 * p.j_w / (r_nominal * r_nominal)
    force = inertia * (a_ref + SPEED_GAIN * (v_ref - vx)) + resist
    share = drive_share if force >= 0.0 else brake_share
    total = force * r_nominal
    t_front = 0.5 * share * total
    t_rear = 0.5 * (1.0 - share) * total
    lim = p.t_max
    t_front = min(max(t_front, -lim), lim)
    t_rear = min(max(t_rear, -lim), lim)
    yaw_rate = x[_R]
    for i in range(4):
        demand = t_front if i < 2 else t_rear
        half_track = 0.5 * (p.t_f if i < 2 else p.t_r) * (1.0 if i % 2 == 0 else -1.0)
        u_out[i] = slip_limited_torque(demand, x[_OM + i], vx - yaw_rate * half_track, r_nominal)
    u_out[4] = steering_wheel_angle(t, steer_table)


@njit
def run(x0, p, n_samples, steps_per_sample, dt, speed_table, steer_table,
        r_nominal, drive_share, brake_share):
    """Integrate from ``x0``; return (states, inputs, outputs, derivatives, n_valid) at the samples.

    ``n_valid`` < ``n_samples`` means the state became non-finite; rows past it are undefined.
    """
    xs = np.empty((n_samples, N_STATES))
    us = np.empty((n_samples, N_INPUTS))
    outs = np.empty((n_samples, N_OUT))
    xds = np.empty((n_samples, N_STATES))
    x = x0.copy()
    u = np.empty(N_INPUTS)
    k1 = np.empty(N_STATES)
    k2 = np.empty(N_STATES)
    k3 = np.empty(N_STATES)
    k4 = np.empty(N_STATES)
    xt = np.empty(N_STATES)
    scratch = np.empty(N_OUT)
    half = 0.5 * dt
    for s in range(n_samples):
        t = s * steps_per_sample * dt
        driver(t, x, p, speed_table, steer_table, r_nominal, drive_share, brake_share, u)
        evaluate(x, u, p, k1, outs[s])
        xs[s] = x
        us[s] = u
        xds[s] = k1
        for i in range(N_STATES):
            if not math.isfinite(x[i]):
                return xs, us, outs, xds, s
        if s == n_samples - 1:
            break
        for j in range(steps_per_sample):
            if j > 0:
                driver(t + j * dt, x, p, speed_table, steer_table, r_nominal,
                       drive_share, brake_share, u)
                evaluate(x, u, p, k1, scratch)
            for i in range(N_STATES):
                xt[i] = x[i] + half * k1[i]
            evaluate(xt, u, p, k2, scratch)
            for i in range(N_STATES):
                xt[i] = x[i] + half * k2[i]
            evaluate(xt, u, p, k3, scratch)
            for i in range(N_STATES):
                xt[i] = x[i] + dt * k3[i]
            evaluate(xt, u, p, k4, scratch)
            for i in range(N_STATES):
                x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return xs, us, outs, xds, n_samples
