"""The aided V_x's standstill (`vehcan.estimators.velocity_aided`): the state's part that measures
the a_x bias b while the car stands.

At a standstill (every wheel slower than ``standstill_speed``, 0.02 m/s) u = 0 and a_x,road is b
itself (no u_dot, no v r_z): one sample measures b with the accelerometer's noise and the pitch
observer's 1-sigma (g sigma_theta), so a launch from rest dead-reckons on a known b, and four
wheels spinning together at the launch (traction control on ice) fall outside the innovation gate
instead of teaching b. Two things look like a standstill and are not, and are guarded against:
four wheels locked at speed (the filter's predicted u must be within 3 of its sigma of rest, and
that sigma within its bound: a filter that has lost track restarts from a freely rolling wheel
as ever), and the body still rocking on its springs after a stop (g theta on a_x: after motion the
wheels must have been at rest for ``standstill_settle_s``, 0.5 s, two pitch periods, before b is
measured; until then a standstill holds u at 0 and teaches nothing). At power-on there is no
such wait: a car first seen with its wheels at 0 stands (a known limit: one that is already
rolling at power-on, a plant released at t = 0 on a 5 % grade without brakes, teaches b that
sample's 0.5 m/s^2 of acceleration; waiting instead costs the paper's manoeuvres, which launch at
t = 0, their dead-reckoned V_x: 2.30 % NRMS against the paper's 2.12). And a wheel-speed sensor
reads 0 below its minimum speed, or holds its last frame (a car bus at 50 Hz, km/h): a launch
looks like rest for its first ticks while a_x is already the launch's. So b is measured from the
a_x of ``standstill_delay_s`` before (0.01 s, one wheel-speed period of vehcan's bus; a car bus
at 50 Hz km/h is covered by it, measured: a launch at t = 0 through `config/example_oem_bus.toml`
dead-reckons 26 % low without it), and only once the wheels have stood that long on both sides
of it: a launch clears the samples it may have spoiled instead of teaching them. Wheel-speed
sensors with a minimum speed (ABS sensors reading 0 below ~0.3 m/s) want it at their latency.

Observability of b (the learnt quantity, `style.md` rule 13): b is seen through the difference of
the integrated a_x,road and the wheel speeds, whenever a wheel is used. A wheel speed of 1-sigma
sigma_z at 100 Hz pins a constant b to sqrt(12 sigma_z^2 dt / T^3) after T seconds of rolling
(sigma_z = 0.1 m/s: 0.04 m/s^2 after 1 s, 0.01 after 2 s; correlated slip errors make it slower),
from the prior ``bias_prior_std`` (0.5 m/s^2: 5 % of grade, 2 deg of static pitch, the sensor's
0.1 m/s^2), then it follows its random walk. A loaded wheel at steady slip lambda biases b by at
most lambda a_x, but at walking pace (|z| < ``slip_min_speed``, 3 m/s, where the slip filter holds
lambda = 0) a loaded wheel's slip speed is unbounded: there only freely rolling wheels correct a
running filter (a launch from rest dead-reckons on the b its standstill measured; a loaded wheel
still starts a filter that has nothing else, then updating u alone: a Schmidt update, K_b = 0). A wrong rolling radius makes
the wheels read (1 + e) u, which b absorbs as -e a_x while the car accelerates: b is only as good
as the radius. Published: ``bias``, ``bias_std`` (the prior until a wheel has taught it);
without the accelerometer b is held and its P_bb grows back towards the prior.
"""
from __future__ import annotations

import math
from collections import deque

_G = 9.80665  # m/s^2


class Standstill:
    """The standstill steps of `AidedVelocityEstimator` (a base class: they work on its state,
    ``_u, _b`` and their covariances, and its config)."""

    _rest_ax: deque

    def _standstill(self, omega, wheel_ok, dt: float) -> bool:
        """Every wheel known and slower than ``standstill_speed`` (and the time it has been so)."""
        c, r = self.config, self._r
        rest = True
        for i in range(4):
            w = omega[i]
            if not (wheel_ok[i] and math.isfinite(w)):
                rest = False
            elif abs(w) * r >= c.standstill_speed:
                rest, self._moved = False, True
        if rest:
            self._rest_s += dt
        else:
            self._rest_s = 0.0
            self._rest_ax.clear()
        return rest

    def _at_rest(self, ax_road: float, pitch_std: float, dt: float) -> tuple[float, bool] | None:
        """A standstill (module docstring): u = 0 and, once the body has settled, b measured as
        a_x,road. None when the wheels stand but the filter says the car moves (locked wheels)."""
        c = self.config
        if self._running:
            puu = self._puu - 2.0 * dt * self._pub + dt * dt * self._pbb
            u = self._u + (ax_road - self._b) * dt
            lim = max(c.std_abs, c.std_rel * abs(u))
            if not (puu <= lim * lim and abs(u) <= 3.0 * math.sqrt(max(puu, 0.0)) + c.standstill_speed):
                return None
        settle = c.standstill_settle_s if self._moved else 0.0
        buf = self._rest_ax
        buf.append(ax_road)
        if self._rest_s >= settle + c.standstill_delay_s - 1e-9:
            # never moved: the body is at its static rest, the only error the sensor's noise;
            # after a stop, what the pitch observer has not taken out of the settling body. The
            # sample is the one of standstill_delay_s ago (module docstring), rest on both sides
            while dt * (len(buf) - 1) > c.standstill_delay_s + 1e-9:
                buf.popleft()
            ax_then = buf[0]
            ps = pitch_std if self._moved and math.isfinite(pitch_std) else 0.0
            pbb = self._pbb
            k = pbb / (pbb + self._accel_var + (_G * ps) ** 2)
            b_max = 2.0 * c.bias_prior_std
            self._b = min(max(self._b + k * (ax_then - self._b), -b_max), b_max)
            self._pbb = pbb * (1.0 - k)
        else:
            while dt * (len(buf) - 1) > c.standstill_delay_s + 1e-9:
                buf.popleft()
            self._pbb = min(self._pbb + self._q_b * dt, c.bias_prior_std ** 2)
        self._u, self._puu, self._pub, self._v = 0.0, self._w_var, 0.0, 0.0
        self.wheel_speed = 0.0
        self._running = True
        # published: the wheels say only that the car is slower than standstill_speed (a held car
        # creeps on its tyres' compliance on a grade: 1 cm/s in the plant, 3 sigma of the noise)
        self.std, self.used = max(math.sqrt(self._w_var), c.standstill_speed), (True,) * 4
        return 0.0, True
