"""Vehicle mass (Figure 1, fifth module): Fathy, Kang & Stein (ACC 2008), as adopted by the paper.

At increasing frequency the car's longitudinal motion is dominated by inertia (paper eq. 1):
    m * delta_a_x = delta_F_x
so the measured acceleration and the sum of the estimated tyre forces are passed through the *same*
band-pass (the high-pass removes drag, rolling resistance, grade and accelerometer bias; the
low-pass removes noise) and a scalar RLS fits m to the filtered pair.

The regression uses the wheels' summed tyre moment (what the force observers measure directly,
sum F_x,i R_l,i) instead of the force: with the loaded radius R_l = R0 - F_z / C_z the force needs
the loads and so the mass being estimated, a loop that biases the estimate while it is far off.
Summed over the wheels the load transfer cancels, so  sum M = m a R_bar(m),  R_bar(m) = R0 - m g /
(4 C_z): the RLS estimates k = m R_bar(m) with no mass in its inputs, and m follows from a
quadratic. Rolling resistance adds a constant moment, removed by the high-pass; aerodynamic drag,
whose rise with speed the high-pass does not remove at the acceleration steps (~0.3 % per step),
is taken out of the moment by the strategy from the spec-sheet Cd*A.

Signal details that decide the last per cent:
* the accelerometer reads a_x - g sin(theta): body pitch (nose up by ~1 deg at 4 m/s^2) would bias
  m by ~5 %, so a_x is corrected with the pitch observer's angle;
* the force observer lags the true force (2nd order at its natural frequency); the acceleration
  gets the same 2nd-order low-pass so that the two filtered signals stay in phase;
* a supervisor updates the RLS only when the motion is predominantly longitudinal: speed above a
  few m/s, small lateral acceleration, steering and yaw rate, no wheel slipping hard, all inputs
  valid, and enough excitation in the band. Otherwise the estimate is frozen.
The estimate is saturated at nominal + 700 kg as in the paper (and nominal - 300 kg below).

As the paper proposes (after Rezaeian et al.), estimation runs only until the estimate has settled:
once its 1-sigma is below ``converged_std`` and it moved less than ``settle_fraction`` over the last
``settle_s``, it is frozen for the rest of the journey; braking and cornering data (less clean:
brake balance, slip limiting, load transfer) then cannot pull it. A standstill longer than
``restart_standstill_s`` (people and luggage may have changed) starts a new estimation from the
frozen value with a fresh prior.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import VehcanError
from ..filters.iir import FohSecondOrder, SosFilter
from ..filters.rls import ScalarRLS


@dataclass(frozen=True, kw_only=True)
class MassConfig:
    highpass_hz: float = 0.3        # Hz: above the drag / grade / bias content (< 0.05 Hz)
    lowpass_hz: float = 1.5         # Hz: below the pitch resonance (~1.5-2 Hz) and the noise
    min_speed: float = 2.0          # m/s
    max_lateral_accel: float = 0.5  # m/s^2
    max_yaw_rate: float = 0.05      # rad/s
    max_steer: float = 0.01         # rad, road-wheel
    max_slip: float = 0.15          # 1: beyond the friction peak the wheel is no longer in the linear range
    min_excitation: float = 0.05    # m/s^2, |band-passed a_x| below this carries no information
    gate_filter_hz: float = 1.0     # Hz: low-pass on yaw rate and a_y before the gates; the gyro's
                                    # 0.1 rad/s noise would otherwise trip a 0.05 rad/s gate at random
    prior_std: float = 400.0        # kg, 1-sigma of the nominal mass as a prior
    # s, RLS forgetting time constant (lambda = 1 - 1/(fs memory)). The regression's inputs depend
    # on the estimate itself (loaded radius from the vertical loads, roll gain), so data taken while
    # the estimate was far off is biased; forgetting over ~the high-pass time constant (1/(2 pi
    # 0.3 Hz) = 0.5 s, x2) lets each acceleration event count whole while early data fades.
    memory_s: float = 1.0
    max_extra: float = 700.0        # kg above nominal (the paper's saturation)
    max_less: float = 300.0         # kg below nominal
    converged_std: float = 10.0     # kg, estimate's 1-sigma below which it counts as converged
    settle_s: float = 1.0           # s: converged and moved < settle_fraction over this long -> freeze
    settle_fraction: float = 0.002  # 1
    min_updates_s: float = 2.0      # s of updates before a freeze is allowed
    release_updates_s: float = 0.25  # s of updates before the estimate replaces the prior: the
                                     # first few samples of an event swing the RLS, and the swing
                                     # would feed back through the vertical loads and radii
    restart_standstill_s: float = 30.0  # s below min_speed: a new journey, the payload may differ
    residual_inflation: float = 3.0  # the band-passed residuals are coloured: inflate the RLS sigma

    def __post_init__(self) -> None:
        if not (0.01 <= self.highpass_hz < self.lowpass_hz <= 10.0):
            raise VehcanError("mass filter needs 0.01 <= highpass_hz < lowpass_hz <= 10 Hz")
        for name in ("min_speed", "max_lateral_accel", "max_yaw_rate", "max_steer", "max_slip",
                     "min_excitation", "prior_std", "max_extra", "max_less", "converged_std",
                     "residual_inflation", "settle_s", "settle_fraction", "restart_standstill_s",
                     "gate_filter_hz", "memory_s", "min_updates_s", "release_updates_s"):
            if not getattr(self, name) > 0:
                raise VehcanError(f"mass config {name} must be positive")


class MassEstimator:
    """Parameters: ``unloaded_radius`` m and ``tyre_vertical_stiffness`` N/m give the mean loaded
    radius R_bar(m); ``force_bandwidth_hz`` / ``force_damping`` are the force observer's, whose lag
    the acceleration is given too; ``accel_var`` (m/s^2)^2 sets the RLS's residual variance."""

    def __init__(self, *, mass_nominal: float, fs: float, force_bandwidth_hz: float,
                 force_damping: float, accel_var: float, unloaded_radius: float,
                 tyre_vertical_stiffness: float, gravity: float = 9.81,
                 config: MassConfig = MassConfig()) -> None:
        if not (mass_nominal > 0 and fs > 0 and unloaded_radius > 0 and tyre_vertical_stiffness > 0):
            raise VehcanError("mass estimator needs positive mass_nominal, fs, unloaded_radius and "
                              "tyre_vertical_stiffness")
        self.config = config
        self.nominal = float(mass_nominal)
        self._r0 = float(unloaded_radius)
        self._c = gravity / (4.0 * tyre_vertical_stiffness)    # m of radius lost per kg
        band = dict(fs=fs, highpass_hz=config.highpass_hz, lowpass_hz=config.lowpass_hz)
        self._f_acc = SosFilter.design(**band)
        self._f_force = SosFilter.design(**band)
        self._lag = FohSecondOrder(fs=fs, natural_hz=force_bandwidth_hz, damping=force_damping)
        # Residual variance of one update, in N^2: accelerometer noise through the band-pass
        # (noise bandwidth ~ lowpass / (fs / 2) of the white variance) times m^2.
        r_bar = self._radius(self.nominal)
        noise_var = accel_var * (config.lowpass_hz / (0.5 * fs)) * (self.nominal * r_bar) ** 2
        self._forgetting = 1.0 - 1.0 / (fs * config.memory_s)
        self._rls = ScalarRLS(theta0=self._k_of(self.nominal), p0=(config.prior_std * r_bar) ** 2,
                              r=noise_var, forgetting=self._forgetting)
        self._noise_var = noise_var
        self.enabled = False
        self.updates = 0
        self.frozen = False
        self._filtering = False
        self._history: list[float] = []
        self._standstill_s = 0.0
        self._fs = float(fs)
        self._prior = self.nominal
        self._mass_key = math.nan
        self._mass_value = self.nominal
        self._gate_alpha = 1.0 - math.exp(-2.0 * math.pi * config.gate_filter_hz / fs)
        self._yaw_lp = 0.0
        self._ay_lp = 0.0

    def _radius(self, mass: float) -> float:
        return self._r0 - self._c * mass

    def _k_of(self, mass: float) -> float:
        return mass * self._radius(mass)

    def _mass_of(self, k: float) -> float:
        """Invert k = m (R0 - c m) on the physical branch (dk/dm > 0)."""
        disc = self._r0**2 - 4.0 * self._c * k
        if disc <= 0.0:
            return self._r0 / (2.0 * self._c)
        return (self._r0 - math.sqrt(disc)) / (2.0 * self._c)

    @property
    def mass(self) -> float:
        c = self.config
        if self.updates < c.release_updates_s * self._fs:
            return self._prior
        theta = self._rls.theta
        if theta != self._mass_key:            # read several times per step: invert once
            m = self._mass_of(theta)
            self._mass_value = min(max(m, self.nominal - c.max_less), self.nominal + c.max_extra)
            self._mass_key = theta
        return self._mass_value

    @property
    def std(self) -> float:
        return math.sqrt(self._rls.P) / self._radius(self.mass) * self.config.residual_inflation

    @property
    def converged(self) -> bool:
        return self.std < self.config.converged_std

    def _restart(self) -> None:
        """A new journey: keep the estimate as the prior, forget the filters and the freeze."""
        self._prior = self.mass
        r_bar = self._radius(self._prior)
        self._rls = ScalarRLS(theta0=self._k_of(self._prior), p0=(self.config.prior_std * r_bar) ** 2,
                              r=self._noise_var, forgetting=self._forgetting)
        self.updates = 0
        self.frozen = False
        self._filtering = False
        self._history.clear()

    def step(self, *, ax: float, moment_total: float, speed: float, ay: float, yaw_rate: float,
             steer: float, max_abs_slip: float, valid: bool) -> float:
        """ax: road-frame longitudinal acceleration (pitch-corrected), m/s^2; moment_total: sum of
        the wheels' tyre moments about their centres, projected on the car's x axis, N m; the rest
        feed the supervisor. Returns the mass, kg."""
        c = self.config
        if math.isfinite(speed) and abs(speed) < c.min_speed:
            self._standstill_s += 1.0 / self._fs
            if self.frozen and self._standstill_s > c.restart_standstill_s:
                self._restart()
        else:
            self._standstill_s = 0.0
        if math.isfinite(yaw_rate) and math.isfinite(ay):
            self._yaw_lp += self._gate_alpha * (yaw_rate - self._yaw_lp)
            self._ay_lp += self._gate_alpha * (ay - self._ay_lp)
        else:
            self._yaw_lp = self._ay_lp = math.inf     # unknown lateral state: no update
        if self.frozen:
            self.enabled = False
            return self.mass
        if not (valid and math.isfinite(ax) and math.isfinite(moment_total)):
            self.enabled = False
            return self.mass
        if not self._filtering:
            # Start the band-pass only once the car rolls properly, on the steady state of the first
            # values: the launch (wheel spin-up, carcass build-up, rolling resistance setting in)
            # and constant offsets then leave no transient in the filtered pair.
            if speed <= c.min_speed:
                self.enabled = False
                return self.mass
            self._lag.reset(ax)
            self._f_acc.reset(ax)
            self._f_force.reset(moment_total)
            self._filtering = True
        da = self._f_acc.step(self._lag.step(ax))
        df = self._f_force.step(moment_total)
        self.enabled = (speed > c.min_speed and abs(self._ay_lp) < c.max_lateral_accel
                        and abs(self._yaw_lp) < c.max_yaw_rate and abs(steer) < c.max_steer
                        and max_abs_slip < c.max_slip and abs(da) > c.min_excitation)
        if self.enabled:
            self._rls.update(df, da)
            self.updates += 1
        # Settled = the estimate moved little over the last settle_s, after at least min_updates_s
        # worth of updates in all (one acceleration event alone is not enough evidence).
        self._history.append(self.mass)
        window = int(round(c.settle_s * self._fs))
        if len(self._history) > window:
            del self._history[0]
            if (self.converged and self.updates >= c.min_updates_s * self._fs
                    and max(self._history) - min(self._history) < c.settle_fraction * self.mass):
                self.frozen = True
        return self.mass

    # -- persistence (the daemon saves this across restarts) -------------------------------------
    def state(self) -> dict:
        """The learned estimate: {'mass': kg, 'std': kg, 'frozen': bool}."""
        return {"mass": self.mass, "std": self.std, "frozen": self.frozen}

    def restore(self, state: dict, *, new_journey: bool) -> None:
        """Continue from a saved ``state()``. Within a journey (a restart after a crash or an
        update) the estimate and its confidence carry on, frozen if they were; after a longer gap
        (``new_journey``: people and luggage may have changed) the saved mass becomes the prior of
        a fresh estimation, as after a long standstill."""
        c = self.config
        m = min(max(float(state["mass"]), self.nominal - c.max_less), self.nominal + c.max_extra)
        r_bar = self._radius(m)
        std = c.prior_std if new_journey else max(float(state["std"]), 1e-3)
        raw_std = std if new_journey else std / c.residual_inflation
        self._prior = m
        self._rls = ScalarRLS(theta0=self._k_of(m), p0=(raw_std * r_bar) ** 2, r=self._noise_var,
                              forgetting=self._forgetting)
        self._history.clear()
        self._filtering = False
        self._mass_key = math.nan
        self.frozen = bool(state["frozen"]) and not new_journey
        # a carried-on estimate is already released from the prior; a fresh one starts over
        self.updates = 0 if new_journey else int(math.ceil(c.release_updates_s * self._fs))
