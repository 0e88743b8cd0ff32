"""The IMU's noise level, learnt from its own readings (what the spec sheet does not
say). A box beside those of Figure 1: it feeds the measurement and process noises of the roll and
pitch observers and of the lateral-force UKF, and the mass estimator's published 1-sigma.

The configuration gives each channel's noise variance (``[sensors] accel_var``, ``gyro_var``):
the data sheet's figure, or the paper's. The sensor fitted may be noisier (a cheaper part,
vibration of its mounting, a worn bush) or quieter. A Kalman filter told too small a measurement
noise follows the noise; told too large, it lags. Measured on the plant at 10x the spec variance:
the lateral-force NRMS of a step steer went from 26.7 % to 18.3 % on the worst wheel when the
UKF was given the true variance.

Observability. For a channel sampled at a fixed period h, the second difference
d_k = x_k - 2 x_(k-1) + x_(k-2) of white noise of variance s^2 has variance 6 s^2, while that of
the vehicle's motion is x'' h^2: below ~5 Hz, in a near-limit 0.5 Hz slalom, a_y'' h^2 ~ 0.008
m/s^2, against sqrt(6) s = 0.046 m/s^2 for the paper's accelerometer (3 % of the variance); for the
gyro far less. So the noise level is observable at every sample, driving or parked, from the
channel alone. Steps in the motion (a brake onset, a kerb) give single large d_k: the estimate is
a running mean of |d_k| clipped at ``clip`` times its current scale (E|d| = sqrt(2/pi) sigma_d for
Gaussian noise; the clip at 4 sigma biases it by < 0.1 %), so such spikes move it little.

Convergence. The running mean starts from the configured variance, weighted as ``prior_samples``
samples, and averages with weight 1/n until ``window_s`` of samples, then forgets with that time
constant. The relative 1-sigma of sigma-hat from n samples of |d| is about 0.76 / sqrt(n / 2)
(successive second differences are correlated): ~11 % after 1 s, ~2.4 % at the 20 s window.

Not observable: a stuck or frozen channel has d = 0; a channel whose noise is not white (a
resonance near the sampling rate) reads as noisier than it is for the filters' purposes, which
is what they should assume. The learnt variance is bounded to [``min_ratio``, ``max_ratio``] times
the configured one, so a frozen sensor is not trusted beyond ten times its spec, and a shaking one
is not discarded. A gap in a channel (invalid, non-finite or a step of more than 1.5 periods)
restarts its difference history and keeps what was learnt.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import VehcanError

_SQRT_HALF_PI = math.sqrt(0.5 * math.pi)     # sigma / E|x| for a Gaussian


@dataclass(frozen=True, kw_only=True)
class SensorNoiseConfig:
    """Tuning of the noise-level learning (documented in the module docstring)."""

    window_s: float = 20.0        # s, forgetting time constant of the running mean of |d|
    prior_samples: float = 50.0   # samples, weight of the configured variance at the start
    clip: float = 4.0             # 1, |d| is clipped at this many of its current sigma
    min_ratio: float = 0.1        # 1, learnt variance / configured, lower bound
    max_ratio: float = 100.0      # 1, upper bound
    apply_change: float = 0.05    # 1, relative change of a variance that is passed on to the filters

    def __post_init__(self) -> None:
        for name, lo, hi in (("window_s", 0.5, 3600.0), ("prior_samples", 1.0, 1e6),
                             ("clip", 2.0, 100.0), ("min_ratio", 1e-4, 1.0),
                             ("max_ratio", 1.0, 1e4), ("apply_change", 0.0, 1.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
                raise VehcanError(f"SensorNoiseConfig.{name} = {value!r} is outside {lo}..{hi}")


class ChannelNoise:
    """The noise variance of one channel sampled every ``period`` s (module docstring)."""

    def __init__(self, *, prior_var: float, period: float, config: SensorNoiseConfig) -> None:
        if not (math.isfinite(prior_var) and prior_var > 0.0 and period > 0.0):
            raise VehcanError(f"ChannelNoise needs a positive prior variance and period, got "
                              f"{prior_var!r}, {period!r}")
        self.prior_var = float(prior_var)
        self._period = float(period)
        self._config = config
        self._window = config.window_s / period                # samples
        self._lo, self._hi = config.min_ratio * prior_var, config.max_ratio * prior_var
        # running mean of |d| (d: the second difference), which for white noise is
        # sqrt(6) sigma / sqrt(pi / 2)
        self._mean_abs = math.sqrt(6.0 * prior_var) / _SQRT_HALF_PI
        self._weight = config.prior_samples
        self._x1 = self._x2 = math.nan
        self.samples = 0                                       # differences used so far

    @property
    def var(self) -> float:
        """The learnt noise variance, bounded (module docstring)."""
        sigma_d = self._mean_abs * _SQRT_HALF_PI
        return min(max(sigma_d * sigma_d / 6.0, self._lo), self._hi)

    def step(self, x: float, ok: bool, dt: float) -> None:
        """One reading ``x`` (``ok``: valid), ``dt`` s after the previous one."""
        if not (ok and math.isfinite(x)) or not (0.5 * self._period < dt < 1.5 * self._period):
            # a gap: restart the difference history (this reading starts it if it is usable)
            self._x1 = x if ok and math.isfinite(x) else math.nan
            self._x2 = math.nan
            return
        x1, x2 = self._x1, self._x2
        self._x2, self._x1 = x1, x
        if x2 != x2:                                           # NaN: history not full yet
            return
        d = abs(x - 2.0 * x1 + x2)
        limit = self._config.clip * self._mean_abs * _SQRT_HALF_PI
        if d > limit:
            d = limit
        self._weight = min(self._weight + 1.0, self._window)
        self._mean_abs += (d - self._mean_abs) / self._weight
        self.samples += 1


class SensorNoise:
    """Noise variances of the IMU's six channels: a_x, a_y, a_z, roll, pitch and yaw rate."""

    def __init__(self, *, accel_var: float, gyro_var: float, period: float = 0.01,
                 config: SensorNoiseConfig = SensorNoiseConfig()) -> None:
        self.config = config
        self.accel = tuple(ChannelNoise(prior_var=accel_var, period=period, config=config)
                           for _ in range(3))
        self.gyro = tuple(ChannelNoise(prior_var=gyro_var, period=period, config=config)
                          for _ in range(3))

    def step(self, accel, accel_ok: bool, gyro, gyro_ok: bool, dt: float,
             fresh=(True,) * 6) -> None:
        """One IMU sample: ``accel`` (a_x, a_y, a_z) m/s^2 and ``gyro`` (p, q, r) rad/s;
        ``fresh`` (6,) False for a channel whose value is a held or extrapolated older reading
        (a car's message slower than the tick): that is no sample of the sensor's noise, and a
        channel that is never fresh twice in a row keeps its configured variance."""
        fa, fb, fc, fp, fq, fr = fresh
        ax, ay, az = self.accel
        ax.step(accel[0], accel_ok and fa, dt)
        ay.step(accel[1], accel_ok and fb, dt)
        az.step(accel[2], accel_ok and fc, dt)
        gp, gq, gr = self.gyro
        gp.step(gyro[0], gyro_ok and fp, dt)
        gq.step(gyro[1], gyro_ok and fq, dt)
        gr.step(gyro[2], gyro_ok and fr, dt)

    def variances(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """((a_x, a_y, a_z) (m/s^2)^2, (p, q, r) (rad/s)^2), the learnt variances."""
        a, g = self.accel, self.gyro
        return (a[0].var, a[1].var, a[2].var), (g[0].var, g[1].var, g[2].var)

    def moved(self, used: tuple) -> tuple | None:
        """The variances the filters take, (a_x, a_y, p, q, r), if one of them has moved by more
        than ``apply_change`` from ``used`` (what they were last given); None while none has."""
        (ax, ay, _), (p, q, r) = self.variances()
        new = (ax, ay, p, q, r)
        change = self.config.apply_change
        if all(abs(a - b) <= change * b for a, b in zip(new, used)):
            return None
        return new

    def pass_on(self, used: tuple, body, friction, mass, aided) -> tuple | None:
        """`moved`, and if so the new variances given to the filters that take them: the roll
        observer's input and gyro noise, the pitch observer's gyro noise (``body``, `BodyPlanes`),
        the road friction's yaw-rate noise, the mass 1-sigma's a_x and the aided V_x's a_x. The
        lateral UKF's R (a_y, yaw rate) is the caller's to pass on (the leaf may run elsewhere)."""
        new = self.moved(used)
        if new is not None:
            ax, ay, p, q, r = new
            body.roll.set_noise(accel_var=ay, gyro_var=p)
            body.pitch.set_noise(gyro_var=q)
            friction.gyro_var = r
            mass.set_accel_noise(ax)
            aided.set_noise(accel_var=ax)
        return new
