"""Vehicle mass (Figure 1, fifth module): Fathy, Kang & Stein (ACC 2008), as adopted by the paper.

At increasing frequency the car's longitudinal motion is dominated by inertia (paper eq. 1):
    m * delta_a_x = delta_F_x
so the measured acceleration and the tyre forces are passed through the *same* band-pass (the
high-pass removes rolling resistance, grade and accelerometer bias; the low-pass removes noise and
the pitch and suspension dynamics that the rigid-body balance leaves out) and a scalar RLS fits m
to the filtered pair while a supervisor says the motion is predominantly longitudinal.

What is regressed (each choice removes a bias measured on the plant, see the tests):
* The wheels' tyre moments (what the force observers measure directly, F_x,i R_l,i) rather than
  forces: the force needs the loaded radius R_l,i = R0 - F_z,i / C_z, i.e. the loads and so the
  mass being estimated. With R_bar(m) = R0 - m g / (4 C_z) the RLS estimates k = m R_bar(m), mass
  free, and m follows from a quadratic.
* The moment sum equals k a only if every wheel carries the same share of the force. It does not
  under braking (brake balance towards the loaded front) or with one driven axle: with
  x_i = (F_z,i - m g / 4) / (C_z R_bar), sum M_i = k a - sum_i M_i x_i / (1 - x_i). The loads
  come from the vertical-force module (quasi-static transfer plus the pitch-inertia term); as they
  scale with the mass estimate, the correction's first order is free of it. It goes on the
  acceleration side. Without it the plant's braking phases gave -0.4 % (4 m/s^2) to -1 % (6 m/s^2);
  with quasi-static loads alone, -0.1 %.
* Aerodynamic drag, whose rise with speed the high-pass does not remove at acceleration steps, is
  taken out of the moment from the spec-sheet Cd*A.
* The accelerometer reads a_x - g sin(theta): the strategy corrects it with the pitch observer
  (nose up by ~1.5 deg at 4 m/s^2, i.e. 6 % of a_x; the observer's arm follows the mass estimate);
  the force observer lags the true force (second order at its bandwidth), so the acceleration gets
  the same lag, run continuously so that both signals share their whole history.

Supervisor. The band-pass is (re)started whenever the longitudinal force balance holds again:
wheels straight (no F_y sin(delta) term) for ``start_delay_s``, all inputs valid, speed above
``start_speed``; it starts from the mean of the next ``baseline_s``. A sample updates the RLS
only when, in addition, the lateral motion has decayed (small a_y and yaw rate), no wheel slips
hard and the band-passed acceleration carries information. Restarting at every straight-line
phase lets the filter see the steps that start a phase (the brake onset after a corner) without
carrying the cornering phase's data into the regression.

Memory. The mass does not change while driving, so the RLS does not forget: every longitudinal
event of the journey adds its information (the end of the acceleration and the braking carry
several times the information of the first seconds, and the per-event biases average). A
standstill longer than ``restart_standstill_s`` (people and luggage may have changed) starts a new
estimation from the last value with a fresh prior. Saturated at nominal + 700 kg (the paper's), - 300.

Confidence. The band-passed accelerometer noise is coloured (correlated over ~1 / bandwidth), so
the RLS covariance (white residuals) understates the error several times. The 1-sigma is the
noise-induced variance of the fit for the actual regressors, the band-pass's noise autocorrelation
and each restart's noisy start (recursive, from the filter's state-space form; 9-17 % below the
spread over 20 noise seeds on the paper's runs), with a model-error floor (the rms zero-noise
error at the end of ten plant runs, payload 0-600 kg, mu 0.4-1: 0.08 %).

What the data cannot reduce: the moment becomes a force through the spec radius, so a radius e
off its spec gives (1 + s e) m however long the drive, s = d ln m / d ln R0 = R0 / (R0 - 2 c m)
~ 1.14 (the loaded radius follows R0, and the quadratic's slope). The radius is not learnt (a_x
against wheel speeds: 0.5-0.9 % rms on 24 plant cases), so ``radius_tolerance`` ([tolerances]
rolling_radius) times s is in the published 1-sigma, and ``converged`` (2 sigma within 2
``converged_rel``, 2 %) waits for a measured radius (a roll-out, ~0.3 %); `learnt` is the data's.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

from ..errors import VehcanError
from ..filters.iir import FohSecondOrder, SosFilter
from ..filters.rls import ColouredNoiseSum, ScalarRLS
from . import mass_state
from .mass_check import MassCheck, MassCheckConfig, snapshot_of
from .mass_config import MassConfig


class MassEstimator(mass_state.MassPersistence):
    """Mass from the longitudinal force balance; usable as soon as constructed.

    Parameters: ``unloaded_radius`` m and ``tyre_vertical_stiffness`` N/m give the loaded radii;
    ``drag_area`` m^2 (Cd*A, 0 if unknown) and ``air_density`` kg/m^3 the drag; ``force_bandwidth_hz``
    / ``force_damping`` the force observer's, whose lag the acceleration is given too; ``accel_var``
    (m/s^2)^2 the accelerometer's white-noise variance; ``radius_tolerance`` the spec radius's."""

    @classmethod
    def for_vehicle(cls, vehicle, sensors, *, fs: float, force_observer, air_density: float,
                    gravity: float, config: MassConfig, radius_tolerance: float,
                    check: MassCheckConfig = MassCheckConfig()) -> MassEstimator:
        """The estimator of a `VehicleConfig` whose forces come from an observer configured by
        ``force_observer`` (`ForceObserverConfig`), at ``fs`` Hz; ``radius_tolerance`` 1, 1-sigma."""
        return cls(mass_nominal=vehicle.mass_nominal, fs=fs, radius_tolerance=radius_tolerance,
                   force_bandwidth_hz=force_observer.natural_frequency_hz,
                   force_damping=force_observer.damping_ratio, accel_var=sensors.accel_var,
                   unloaded_radius=vehicle.tyre_unloaded_radius,
                   tyre_vertical_stiffness=vehicle.tyre_vertical_stiffness,
                   drag_area=vehicle.drag_area, air_density=air_density, gravity=gravity,
                   config=config, check=check)

    def __init__(self, *, mass_nominal: float, fs: float, force_bandwidth_hz: float,
                 force_damping: float, accel_var: float, unloaded_radius: float,
                 tyre_vertical_stiffness: float, drag_area: float = 0.0, air_density: float = 1.2,
                 gravity: float = 9.81, radius_tolerance: float = 0.029,
                 config: MassConfig = MassConfig(), check: MassCheckConfig = MassCheckConfig()) -> None:
        if not (mass_nominal > 0 and fs > 0 and unloaded_radius > 0 and tyre_vertical_stiffness > 0
                and accel_var > 0 and drag_area >= 0 and air_density > 0 and radius_tolerance >= 0):
            raise VehcanError("mass estimator needs positive mass_nominal, fs, accel_var, radius, "
                              "tyre stiffness and air density, drag_area and radius_tolerance >= 0")
        self.config = c = config
        self.nominal = float(mass_nominal)
        self.radius_tolerance = float(radius_tolerance)
        self._fs = float(fs)
        self._r0 = float(unloaded_radius)
        self._c = gravity / (4.0 * tyre_vertical_stiffness)    # m of mean radius lost per kg
        self._cz = float(tyre_vertical_stiffness)
        r_bar = self._radius(self.nominal)
        self._r_bar0 = r_bar                                   # drag's lever arm (mass-free)
        self._quarter_g = 0.25 * gravity
        self._half_rho_cda = 0.5 * air_density * drag_area
        band = {"fs": fs, "highpass_hz": c.highpass_hz, "lowpass_hz": c.lowpass_hz}
        self._f_acc = SosFilter.design(**band)
        self._f_force = SosFilter.design(**band)
        self._lag = FohSecondOrder(fs=fs, natural_hz=force_bandwidth_hz, damping=force_damping)
        self._lag_started = False
        # RLS residual variance of one update, N^2 m^2: the accelerometer noise through the
        # band-pass (its noise-power fraction) times k^2. Only the ratio to the prior matters.
        self._noise_var = accel_var * (c.lowpass_hz / (0.5 * fs)) * (self.nominal * r_bar) ** 2
        self._accel_var = float(accel_var)
        self._forgetting = 1.0 if math.isinf(c.memory_s) else 1.0 - 1.0 / (fs * c.memory_s)
        self._noise = ColouredNoiseSum(self._f_acc)
        self.check = MassCheck(fs, accel_var, check)   # the journey against its recent data
        self._gate_alpha = 1.0 - math.exp(-2.0 * math.pi * c.gate_filter_hz / fs)
        # The gate filters' time constant, s: a gap in the lateral inputs up to this long is held
        # over (the filtered value has barely moved); after a longer one the filters restart from
        # the data and the gate stays shut for three time constants (5 % of the restart error left).
        self._gate_tau_s = 1.0 / (2.0 * math.pi * c.gate_filter_hz)
        self._gate_settle_s = 3.0 * self._gate_tau_s
        self._yaw_lp = 0.0
        self._ay_lp = 0.0
        self._gate_missing_s = math.inf      # s the lateral inputs have been missing (inf: never seen)
        self._gate_settled_s = 0.0           # s the gate filters have run since their restart
        self._new_journey(self.nominal)
        self._standstill_s = 0.0
        self.enabled = False
        self.resets = 0                      # restarts forced by a non-finite state (`healthy`)
        self._gap_s = 0.0                    # s of the current gap in the inputs (incl. settling)
        self._back_s = 0.0                   # s the inputs have been valid again since the gap

    def set_accel_noise(self, accel_var: float) -> None:
        """The accelerometer's white-noise variance (m/s^2)^2 the published 1-sigma assumes
        (learnt, `vehcan.estimators.sensor_noise`). The regression's own weighting keeps the
        configured value: the estimate does not move with it, only its stated confidence."""
        if not (math.isfinite(accel_var) and accel_var > 0.0):
            raise VehcanError(f"accel_var = {accel_var!r} must be a positive variance")
        self._accel_var = self.check.accel_var = float(accel_var)
        self._std_key = None

    # ---- the mass <-> k = m R_bar(m) map ------------------------------------------------------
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

    def _gate_step(self, yaw_rate: float, ay: float) -> None:
        """Low-pass the lateral inputs the supervisor gates on. A missing (non-finite) input
        holds the filters; it never enters them (a non-finite value would latch them at NaN)."""
        dt = 1.0 / self._fs
        if not (math.isfinite(yaw_rate) and math.isfinite(ay)):
            self._gate_missing_s += dt
            return
        if self._gate_missing_s > self._gate_tau_s:
            self._yaw_lp, self._ay_lp = yaw_rate, ay       # restart from the data
            self._gate_settled_s = 0.0
        else:
            self._yaw_lp += self._gate_alpha * (yaw_rate - self._yaw_lp)
            self._ay_lp += self._gate_alpha * (ay - self._ay_lp)
            self._gate_settled_s += dt
        self._gate_missing_s = 0.0

    @property
    def healthy(self) -> bool:
        """The estimator's state is finite (its published mass and 1-sigma can be trusted)."""
        return (math.isfinite(self._rls.theta) and math.isfinite(self._rls.P) and self._rls.P > 0
                and math.isfinite(self._yaw_lp) and math.isfinite(self._ay_lp))

    @property
    def saturated(self) -> bool:
        """The estimate sits at its saturation (nominal + ``max_extra`` or - ``max_less``): the
        data asks for more than the estimator may say, so the value is a clip, not an estimate."""
        c = self.config
        m = self.mass
        return m >= self.nominal + c.max_extra or m <= self.nominal - c.max_less

    def _new_journey(self, prior: float, prior_std: float | None = None) -> None:
        """A fresh estimation from ``prior`` kg with 1-sigma ``prior_std`` kg (the configured
        ``prior_std`` by default)."""
        c = self.config
        self._prior = float(prior)
        self._prior_std = float(c.prior_std if prior_std is None else prior_std)
        r_bar = self._radius(self._prior)
        self._rls = ScalarRLS(theta0=self._k_of(self._prior), p0=(self._prior_std * r_bar) ** 2,
                              r=self._noise_var, forgetting=self._forgetting)
        self.updates = 0
        self._armed = False
        self._straight_s = 0.0
        self._base_n, self._base_acc, self._base_moment = 0, 0.0, 0.0
        self._noise.clear()
        self.check.reset()
        self._mass_key = math.nan
        self._mass_value = self._prior
        self._std_key: tuple[float, float, float] | None = None
        self._std_value = self._prior_std

    # ---- outputs ------------------------------------------------------------------------------
    @property
    def mass(self) -> float:
        """kg, the prior until ``release_updates_s`` of updates, saturated."""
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
    def data_std(self) -> float:
        """kg, 1-sigma of what the data leave open: coloured accelerometer noise through the actual
        regression (exact to first order) with the prior's share, and the model-error floor."""
        c = self.config
        if self.updates < c.release_updates_s * self._fs:
            return self._prior_std
        quadratic = self._noise.quadratic
        key = (self._rls.theta, self._rls.P, quadratic)
        if key != self._std_key:               # read every step, changes only with an update
            k = self._rls.theta
            denom = self._noise_var / self._rls.P              # r / P0 + sum(phi^2)
            prior_w = self._noise_var / self._rls.p0
            var_k = (k * k * self._accel_var * quadratic + prior_w**2 * self._rls.p0) / denom**2
            slope = self._r0 - 2.0 * self._c * self.mass       # dk/dm, m
            noise_std = math.sqrt(max(var_k, 0.0)) / slope
            self._std_value = math.hypot(noise_std, c.model_error * self.mass)
            self._std_key = key
        return self._std_value

    @property
    def std(self) -> float:
        """kg, the published 1-sigma: `data_std` and the rolling radius's tolerance."""
        if self.updates < self.config.release_updates_s * self._fs:
            return self._prior_std
        m = self.mass                   # the radius's share: tolerance * s * m (module docstring)
        s = self._r0 / (self._r0 - 2.0 * self._c * m)
        return math.hypot(self.data_std, self.radius_tolerance * s * m)

    @property
    def converged(self) -> bool:
        return self.std < self.config.converged_rel * self.mass

    def std_converged(self) -> tuple[float, bool]:
        """(`std`, `converged`) with one evaluation of ``std``."""
        std = self.std
        return std, std < self.config.converged_rel * self.mass

    def learnt(self) -> tuple[float, bool]:
        """(`data_std`, whether it is below ``converged_rel`` of the mass): what the drive taught.
        Forces that all pass through the spec radius (`brake_gain`) need only this part."""
        std = self.data_std
        return std, std < self.config.converged_rel * self.mass

    def _share_correction(self, moments: Sequence[float], loads: Sequence[float]) -> float:
        """m/s^2 to take off the acceleration so that sum M_i = k (a - correction) holds when the
        wheels carry unequal shares of the force. With R_i = R_bar (1 - x_i),
        x_i = (F_z,i - m g / 4) / (C_z R_bar) and F_i = M_i / R_i, sum F_i = m a gives
        sum M_i = k a - sum M_i x_i / (1 - x_i). The loads come from the vertical-force module
        (which scales them with the mass estimate), so x_i / k is free of the mass to first order:
        the estimate only enters the higher orders and R_bar (a loop gain of < 1e-3)."""
        mass = self.mass
        r_bar = self._radius(mass)
        mean_load = self._quarter_g * mass
        total = 0.0
        for moment, load in zip(moments, loads):
            x = (load - mean_load) / (self._cz * r_bar)
            total += moment * x / (1.0 - x)
        return total / (mass * r_bar)

    # ---- one sample ---------------------------------------------------------------------------
    def step(self, *, ax: float, moments: Sequence[float], loads: Sequence[float], speed: float,
             ay: float, yaw_rate: float, steer: float, max_abs_slip: float, valid: bool) -> float:
        """One sample. ax: road-frame longitudinal acceleration (pitch-corrected), m/s^2;
        moments: (4,) N m, FL FR RL RR, each wheel's tyre moment about its centre projected on
        the car's x axis; loads: (4,) N, the wheels' vertical forces (the latest estimate; a
        non-finite value drops the unequal-share correction); speed m/s; ay m/s^2 and yaw_rate rad/s (road frame), steer rad
        (road-wheel), max_abs_slip (1) and valid feed the supervisor. Returns the mass, kg."""
        c = self.config
        self.enabled = False
        if not self.healthy:                          # cannot happen by design; never latch on it
            self.resets += 1
            self._yaw_lp = self._ay_lp = 0.0
            self._gate_missing_s = math.inf
            self._new_journey(self._prior if math.isfinite(self._prior) else self.nominal)
        if math.isfinite(speed) and abs(speed) < c.min_speed:
            self._standstill_s += 1.0 / self._fs
            if self._standstill_s > c.restart_standstill_s and self.updates:
                self._new_journey(self.mass)
        else:
            self._standstill_s = 0.0
        self._gate_step(yaw_rate, ay)
        m_fl, m_fr, m_rl, m_rr = moments
        moment_total = m_fl + m_fr + m_rl + m_rr
        # the observer's lag, on the acceleration's whole history (restarted after an IMU gap)
        if math.isfinite(ax):
            if not self._lag_started:
                self._lag.reset(ax)
                self._lag_started = True
            ax_lag = self._lag.step(ax)
        else:
            self._lag_started = False
        dt = 1.0 / self._fs
        if not (valid and math.isfinite(ax) and math.isfinite(moment_total)
                and math.isfinite(speed) and math.isfinite(steer)):
            self._gap_s += dt                         # a gap: the filters hold (see below)
            self._back_s = 0.0
            return self.mass
        if self._gap_s:
            # Inputs back after a gap: wait out the restarted observers, then go on from the held
            # band-pass states (if the gap was short) as if the gap's samples had never existed.
            # Both filters see the same samples, so m delta_a = delta_F holds for their outputs
            # exactly as it holds for the samples (linear filters); only the slow terms the
            # high-pass removes may move across the gap, which bounds its length.
            self._back_s += dt
            self._gap_s += dt
            if self._back_s < c.bridge_settle_s:
                return self.mass
            if self._gap_s > c.max_bridge_s:
                self._armed = False
                self._straight_s = 0.0
            self._gap_s = 0.0
        if not (speed > c.start_speed and abs(steer) < c.max_steer):
            self._armed = False                       # the longitudinal balance does not hold
            self._straight_s = 0.0
            return self.mass
        self._straight_s += 1.0 / self._fs
        if self._straight_s < c.start_delay_s:
            self._base_n, self._base_acc, self._base_moment = 0, 0.0, 0.0
            return self.mass
        accel = ax_lag
        if all(map(math.isfinite, loads)):
            accel -= self._share_correction(moments, loads)
        moment = moment_total - self._half_rho_cda * speed * abs(speed) * self._r_bar0
        if not self._armed:
            # A new straight-line phase: both filters start on the steady state of the mean of
            # the first baseline_s (one sample would put its noise, 0.3 % of a 4 m/s^2 step, into
            # the step's baseline); a constant offset between the signals (the resistances) then
            # leaves no transient, and the same mean of both keeps them consistent.
            self._base_n += 1
            self._base_acc += accel
            self._base_moment += moment
            if self._base_n < c.baseline_s * self._fs:
                return self.mass
            self._f_acc.reset(self._base_acc / self._base_n)
            self._f_force.reset(self._base_moment / self._base_n)
            self._noise.restart(self._base_n)
            self._armed = True
        da = self._f_acc.step(accel)
        df = self._f_force.step(moment)
        informative = (speed > c.min_speed and self._gate_missing_s == 0.0
                       and self._gate_settled_s >= self._gate_settle_s
                       and abs(self._ay_lp) < c.max_lateral_accel
                       and abs(self._yaw_lp) < c.max_yaw_rate and max_abs_slip < c.max_slip
                       and abs(da) > c.min_excitation)
        if self.check.step(self, da if informative else None, df, self._rls.theta,
                           self.learnt()[0] / self.mass):
            self.enabled = True
            self._rls.update(df, da)
            self._noise.step(da)
            self.updates += 1
        else:
            self._noise.step(0.0)
        return self.mass

    def snapshot(self) -> tuple:
        """The regression's state, for `MassCheck` to roll back to (`rollback`)."""
        return snapshot_of(self._rls, self._noise, self.updates)

    def rollback(self, snap: tuple) -> None:
        self._rls, self._noise, self.updates = snapshot_of(*snap)
