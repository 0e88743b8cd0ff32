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


@njit
def driver(t, x, p, speed_table, steer_table, r_nominal, drive_share, brake_share, u_out):
    """The test driver: feed-forward of the target acceleration plus a proportional speed loop.

    It knows the car's mass, drag and rolling resistance (it is part of the scenario, not of the
    estimator). Torque is split by axle (drive / brake share), equal left and right, and limited.
    """
    v_ref, a_ref = speed_reference(t, speed_table)
    vx = x[_U]
    resist = p.half_rho_cda * vx * abs(vx) + p.tyre.QSY1 * p.mass * p.g * math.tanh(vx / 0.5)
    force = p.mass * (a_ref + SPEED_GAIN * (v_ref - vx)) + resist
    share = drive_share if force >= 0.0 else brake_share
    total = force * r_nominal
    t_front = 0.5 * share * total
    t_rear = 0.5 * (1.0 - share) * total
    lim = p.t_max
    t_front = min(max(t_front, -lim), lim)
    t_rear = min(max(t_rear, -lim), lim)
    u_out[0] = t_front
    u_out[1] = t_front
    u_out[2] = t_rear
    u_out[3] = t_rear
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
