"""Slip ratio per wheel: a scalar unscented Kalman filter per wheel (paper section 2.2, eqs. 2-6).

State (per wheel): the slip ratio of eq. 2, lambda = (w r - v) / v, positive when driving.

Process, eq. 3 discretised by forward Euler (eq. 4)::

    dlambda/dt = (w_dot / w)(lambda + 1) - (v_dot / (w r))(lambda + 1)^2
    lambda_k+1 = lambda_k + dt f(lambda_k) + w_k,     w_k ~ N(0, Q_k)

with w_dot the model-based wheel acceleration of the longitudinal-force observer (never a raw
difference of wheel speeds) and v_dot = a_x, the car's measured longitudinal acceleration, taken as
the acceleration of every wheel centre, as the paper assumes.

Measurement, eq. 6 (torque balance of the wheel, eq. 5)::

    T_k = F_z C(lambda_k) r_l + I w_dot_k + v_k,      v_k ~ N(0, R_k)

``C`` is a *modal* normalised friction-slip curve, with no tyre-specific coefficients::

    C(lambda) = mu_n tanh(k lambda / mu_n),     C'(0) = k,   |C| < mu_n

k = 20 per unit slip is a generic passenger-tyre normalised slip stiffness (C_kappa / F_z is 15-25
for passenger tyres). The slip stiffness is nearly independent of road friction; the peak is not
(dry ~1, wet ~0.6) and is unknown here. So the curve is trusted only at small normalised force:
the update is skipped when |T - I w_dot| / (F_z r_l) exceeds ``trust_ratio`` mu_n, or when the slope
C'(lambda_hat) has fallen below ``min_slope_ratio`` k, and the kinematic prediction (eq. 4) carries.
Once the road friction is known (`vehcan.estimators.friction`: a valid mu_hat with its lowest
plausible road mu_lo = mu_hat - 2 sigma), the curve's asymptote is mu_hat, the dry/wet spread of R
becomes the spread between mu_hat and mu_lo, and the force gate moves with the road: the nominal
gate accepts forces up to trust_ratio mu_n / mu_low (83 %) of the lowest road it allows, and so
does the known-road gate, of mu_lo. On a road of 0.4 the dry curve reads a force of 0.35 of the
load as a slip of 0.018 where a Magic-Formula tyre of the same stiffness is at 0.025: with mu_hat
that update is skipped (past 83 % of mu_lo); a force of 0.2 reads 0.0110 (that tyre: 0.0108, the
dry curve: 0.0101).

Noise, from physics (all 1-sigma values are ``SlipConfig`` fields):

- R = sigma_T^2 + ((fz_rel_std^2 + slope_rel_std^2) (F_z C r_l)^2) + (F_z r_l dC)^2:
  torque noise (motor torque and the observer's I w_dot), a multiplicative error of the curve
  (the estimated F_z, 5 %, and the unknown slip stiffness of this tyre), and the spread between the
  dry and the wet curve, dC = |C_mu_n(lambda) - C_mu_low(lambda)|, which grows towards the peak.
- Q = dt sigma_rw^2 + (dt (1 + lambda) / w)^2 (sigma_wdot^2 + ((1 + lambda) sigma_a / r)^2):
  a random walk for what eq. 3 does not model, plus the eq. 3 terms driven by the noise of w_dot
  and by the mismatch between a_x and each wheel centre's v_dot (yaw, pitch, lateral motion).

Why a hand-written UKF: the state is a scalar, so the unscented transform is three sigma points and
a few lines of `math`; filterpy's UnscentedKalmanFilter costs ~76 us per step and per wheel, which
is 30 % of the 100 Hz budget for four wheels. The steps below follow filterpy's scaled sigma points
(van der Merwe) with alpha = 1, beta = 2, kappa = 3 - n = 2: for n = 1 the points sit at +-sqrt(3)
sigma (the Gauss-Hermite nodes), which samples the curvature of tanh; a tiny alpha would collapse
the filter to an EKF. The four wheels' steps are one kernel (`_slip_step` in
`vehcan.estimators.slip_kernel`, plain Python or compiled, `vehcan.filters.jit`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import VehcanError
from ..filters.jit import kernel
from .slip_kernel import (_K_ACC_STD, _K_INERTIA, _K_LEVER, _K_LIMIT, _K_MAX_VAR, _K_MIN_FZ,
                          _K_MIN_SLOPE, _K_MIN_SPEED, _K_MU, _K_MU_LOW, _K_P0, _K_RADIUS,
                          _K_REL_VAR, _K_RW_VAR, _K_SLOPE, _K_TQ_VAR, _K_TRUST, _K_WD_VAR, _N_K,
                          _slip_step)


def _check(name: str, value: float, lo: float, hi: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (lo <= value <= hi):
        raise VehcanError(f"SlipConfig.{name} = {value!r} is outside {lo}..{hi}")


@dataclass(frozen=True, kw_only=True)
class SlipConfig:
    """Tuning of the slip filter. One configuration for every manoeuvre, road and payload."""

    slip_stiffness: float = 20.0        # 1/unit slip, C'(0) of the modal curve (C_kappa / F_z)
    peak_friction_nominal: float = 1.0  # 1, asymptote mu_n of the curve: dry (mu-hat once valid)
    peak_friction_low: float = 0.6      # 1, lowest road for R's dC: wet (mu-hat - 2 sigma once valid)
    lowest_road_mu: float = 0.1         # 1, the lowest road of a published slip while mu is unknown
    trust_ratio: float = 0.5            # 1, skip the update when |T - I w_dot|/(F_z r_l) > this * mu_n
    min_slope_ratio: float = 0.5        # 1, skip the update when C'(lambda_hat) < this * k
    torque_noise_std: float = 10.0      # N m, motor torque noise plus the error of I w_dot
    fz_rel_std: float = 0.05            # 1, relative error of the estimated vertical load
    slope_rel_std: float = 0.15         # 1, relative spread of real slip stiffness around k
    slip_rate_std: float = 0.01         # 1/sqrt(s), random-walk intensity of unmodelled slip change
    omega_dot_std: float = 2.0          # rad/s^2, noise of the observer's wheel acceleration
    accel_model_std: float = 0.3        # m/s^2, mismatch between a_x and a wheel centre's v_dot
    initial_slip_std: float = 0.02      # 1, standard deviation on (re)start (slip is ~1e-3..0.1)
    max_valid_std: float = 0.015        # 1, above this the estimate is published as invalid
    offset_std: float = 0.002           # 1, slip of a tyre at zero force (horizontal shift, rolling
                                        #    resistance; |S_Hx| of passenger tyres ~0.001-0.003)
    min_speed: float = 3.0              # m/s, below |w| r = this lambda is held at 0 (eq. 2 is 0/0)
    slip_limit: float = 0.5             # 1, the state is clipped to +-this
    min_fz: float = 200.0               # N, below this (lift-off) the torque says nothing of slip
    max_dt: float = 0.1                 # s, longer sample gaps are clamped to this

    def __post_init__(self) -> None:
        _check("slip_stiffness", self.slip_stiffness, 1.0, 100.0)
        _check("peak_friction_nominal", self.peak_friction_nominal, 0.2, 2.0)
        _check("peak_friction_low", self.peak_friction_low, 0.05, self.peak_friction_nominal)
        _check("lowest_road_mu", self.lowest_road_mu, 0.02, self.peak_friction_low)
        _check("trust_ratio", self.trust_ratio, 0.05, 0.95)
        _check("min_slope_ratio", self.min_slope_ratio, 0.0, 0.99)
        _check("torque_noise_std", self.torque_noise_std, 1e-3, 1e3)
        _check("fz_rel_std", self.fz_rel_std, 0.0, 1.0)
        _check("slope_rel_std", self.slope_rel_std, 0.0, 1.0)
        _check("slip_rate_std", self.slip_rate_std, 1e-6, 10.0)
        _check("omega_dot_std", self.omega_dot_std, 0.0, 1e3)
        _check("accel_model_std", self.accel_model_std, 0.0, 50.0)
        _check("initial_slip_std", self.initial_slip_std, 1e-4, 1.0)
        _check("max_valid_std", self.max_valid_std, 1e-4, 1.0)
        _check("offset_std", self.offset_std, 0.0, 0.1)
        _check("min_speed", self.min_speed, 0.1, 30.0)
        _check("slip_limit", self.slip_limit, 0.05, 0.9)
        _check("min_fz", self.min_fz, 0.0, 1e5)
        _check("max_dt", self.max_dt, 1e-3, 1.0)


def modal_friction(slip: float, stiffness: float, peak: float) -> float:
    """Modal curve C(lambda) = peak tanh(stiffness lambda / peak), 1 (normalised force Fx/Fz)."""
    return peak * math.tanh(stiffness * slip / peak)


def modal_slope(slip: float, stiffness: float, peak: float) -> float:
    """dC/dlambda of `modal_friction`, 1/unit slip."""
    c = math.tanh(stiffness * slip / peak)
    return stiffness * (1.0 - c * c)


class SlipEstimator:
    """Four independent scalar UKFs on the slip ratio (eqs. 3-6). Arrays (4,), order FL FR RL RR.

    Parameters
    ----------
    wheel_radius : m, dynamic rolling radius r of eq. 2 (ground speed of a free-rolling wheel / w)
    wheel_inertia : kg m^2, spin inertia I of wheel + rotor (eq. 5)
    config : tuning, see `SlipConfig`
    loaded_radius : m, lever arm r_l of the tyre force in eq. 6; defaults to ``wheel_radius``
    """

    @classmethod
    def for_vehicle(cls, vehicle, sensors, config: SlipConfig) -> SlipEstimator:
        """The four wheels' filters of a `VehicleConfig`."""
        return cls(wheel_radius=vehicle.wheel_radius_dynamic, wheel_inertia=vehicle.wheel_inertia,
                   loaded_radius=vehicle.wheel_radius_loaded, config=config)

    def __init__(self, *, wheel_radius: float, wheel_inertia: float,
                 config: SlipConfig = SlipConfig(), loaded_radius: float | None = None) -> None:
        for name, value in (("wheel_radius", wheel_radius), ("wheel_inertia", wheel_inertia)):
            if not (isinstance(value, (int, float)) and 0.0 < value < 100.0):
                raise VehcanError(f"{name} = {value!r} must be a positive number (SI units)")
        lever = wheel_radius if loaded_radius is None else loaded_radius
        if not (isinstance(lever, (int, float)) and 0.0 < lever < 100.0):
            raise VehcanError(f"loaded_radius = {loaded_radius!r} must be a positive number (m)")
        self.radius = float(wheel_radius)
        self.lever = float(lever)
        self.inertia = float(wheel_inertia)
        self.config = config
        self._p0 = config.initial_slip_std ** 2
        self._rw_var = config.slip_rate_std ** 2          # constants of `_q` and the valid test
        self._wd_var = config.omega_dot_std ** 2
        self._max_var = config.max_valid_std ** 2
        # per-wheel state, tuples of 4 (see `_slip_step`; arrays via the properties below)
        self._slip = (0.0,) * 4                   # 1, lambda_hat
        self._var = (self._p0,) * 4               # 1, P
        self._valid = (False,) * 4
        self._gated = (False,) * 4                # True where the last update was skipped (near peak)
        self._nis = (0.0,) * 4                    # normalised innovation squared of the last update
        self._force = (0.0,) * 4                  # |T - I w_dot| / (F_z r_l) of the last step
        self.resets = 0                           # count of non-finite / degenerate filter states
        self._prm = self._prm_nominal = self._params()
        self._road: tuple[float, float] | None = None   # (mu_hat, mu_lo) the curve last used
        self._kernel = kernel(_slip_step)

    @property
    def slip(self) -> np.ndarray:
        return np.array(self._slip)

    @property
    def var(self) -> np.ndarray:
        return np.array(self._var)

    @property
    def valid(self) -> np.ndarray:
        return np.array(self._valid, dtype=bool)

    @property
    def gated(self) -> np.ndarray:
        return np.array(self._gated, dtype=bool)

    @property
    def nis(self) -> np.ndarray:
        return np.array(self._nis)

    def reset(self, wheel: int | None = None) -> None:
        """Restart one wheel (or all) from lambda = 0 with the initial variance."""
        idx = range(4) if wheel is None else (wheel,)
        slip, var, valid = list(self._slip), list(self._var), list(self._valid)
        for i in idx:
            slip[i], var[i], valid[i] = 0.0, self._p0, False
        self._slip, self._var, self._valid = tuple(slip), tuple(var), tuple(valid)

    def published(self, slip: tuple, std: tuple, valid: tuple, any_road: bool = False
                  ) -> tuple[tuple, tuple]:
        """(1-sigma, flags) as published, from the last step's (slip, 1-sigma, flags). The filter's
        own variance is that of the noise it was told of; the curve's errors are common to every
        sample and never average away: this tyre's slip stiffness and the load (``slope_rel_std``,
        ``fz_rel_std`` of the slip), the slip a tyre shows at zero force (``offset_std``), and the
        road: the same force is a larger slip on a road of lower friction, so the 1-sigma holds
        the distance to the slip of this force on the lowest road that may be under the wheel
        (mu_lo of the step's ``road``, from a valid friction estimate, else ``peak_friction_low``:
        the wet road the filter is designed for; with ``any_road``, what goes out, else
        ``lowest_road_mu``: ice, for nothing rules it out, and on a road of 0.19 a force of 0.135
        read as a slip of 0.007 +- 0.002 was 0.02 on the front left), less its slip on the step's curve; a
        force at that road's peak has no slip bound at all. A wheel whose update was skipped near
        the friction peak, or whose 1-sigma so widened exceeds ``max_valid_std``, is not published
        valid. The aided V_x takes the wet road's bound (a wheel without one is no measurement of
        the car's speed; `velocity_aided_config`); the filter and the mass supervisor are
        unchanged."""
        c = self.config
        rel = c.fz_rel_std * c.fz_rel_std + c.slope_rel_std * c.slope_rel_std
        floor = c.offset_std * c.offset_std
        k, mu, low = c.slip_stiffness, self._prm[_K_MU], self._prm[_K_MU_LOW]   # the step's curve
        if any_road and self._prm is self._prm_nominal:
            low = c.lowest_road_mu
        out, ok = [], []
        for lam, sd, v, gated, f in zip(slip, std, valid, self._gated, self._force):
            # the same force's slip on the lowest road, less on the curve's: inf past that road's peak
            road = ((low * math.atanh(f / low) - mu * math.atanh(f / mu)) / k if f < 0.99 * low
                    else math.inf)
            s = math.sqrt(sd * sd + rel * lam * lam + floor + road * road)
            out.append(s)
            ok.append(v and not gated and s <= c.max_valid_std)
        return tuple(out), tuple(ok)

    # -- the model ---------------------------------------------------------------------------------
    def _fx(self, lam: float, omega: float, omega_dot: float, ax: float, dt: float) -> float:
        """Eq. 4: forward Euler of eq. 3. ``omega`` already clamped away from 0."""
        s = lam + 1.0
        return lam + dt * (omega_dot / omega * s - ax / (omega * self.radius) * s * s)

    def _hx(self, lam: float, sign: float, fz: float, omega_dot: float) -> float:
        """Eq. 6 without noise: wheel torque, N m. ``sign`` = sign(w): reversing, lambda > 0 brakes."""
        c = self.config
        return fz * sign * modal_friction(lam, c.slip_stiffness, c.peak_friction_nominal) * self.lever \
            + self.inertia * omega_dot

    def _q(self, lam: float, omega: float, dt: float) -> float:
        c = self.config
        g = dt * (1.0 + lam) / abs(omega)
        accel = (1.0 + lam) * c.accel_model_std / self.radius
        return dt * c.slip_rate_std ** 2 + g * g * (c.omega_dot_std ** 2 + accel * accel)

    def _r(self, f_norm: float, fz: float) -> float:
        """R of eq. 6, N^2 m^2, at the slip where the nominal curve gives the measured normalised force
        ``f_norm`` = |T - I w_dot| / (F_z r_l): the measurement, not the (possibly poor) prior, says
        how far up the curve the tyre is."""
        c = self.config
        mu = c.peak_friction_nominal
        lam = mu / c.slip_stiffness * math.atanh(min(f_norm / mu, 0.99))
        cn = modal_friction(lam, c.slip_stiffness, c.peak_friction_nominal)
        spread = cn - modal_friction(lam, c.slip_stiffness, c.peak_friction_low)
        arm = fz * self.lever
        rel = c.fz_rel_std ** 2 + c.slope_rel_std ** 2
        # products, not ** 2: Python floats raise OverflowError on ** but give inf on *
        return c.torque_noise_std ** 2 + rel * (arm * cn) * (arm * cn) + (arm * spread) * (arm * spread)

    # -- all four wheels, one sample (compiled) ---------------------------------------------------
    def _params(self) -> tuple[float, ...]:
        """The kernel's constants (layout `_K_*`); squares taken here, once."""
        c = self.config
        prm = [0.0] * _N_K
        prm[_K_RADIUS], prm[_K_LEVER], prm[_K_INERTIA] = self.radius, self.lever, self.inertia
        prm[_K_SLOPE], prm[_K_MU], prm[_K_MU_LOW] = (c.slip_stiffness, c.peak_friction_nominal,
                                                      c.peak_friction_low)
        prm[_K_TRUST], prm[_K_MIN_SLOPE] = c.trust_ratio, c.min_slope_ratio
        prm[_K_TQ_VAR] = c.torque_noise_std ** 2
        prm[_K_REL_VAR] = c.fz_rel_std ** 2 + c.slope_rel_std ** 2
        prm[_K_RW_VAR], prm[_K_WD_VAR] = self._rw_var, self._wd_var
        prm[_K_ACC_STD], prm[_K_P0], prm[_K_MAX_VAR] = c.accel_model_std, self._p0, self._max_var
        prm[_K_MIN_SPEED], prm[_K_LIMIT], prm[_K_MIN_FZ] = c.min_speed, c.slip_limit, c.min_fz
        return tuple(float(v) for v in prm)

    def _road_params(self, road: tuple[float, float] | None) -> tuple[float, ...]:
        """The kernel's constants for a known road (mu_hat, mu_lo), see the module doc; the
        nominal ones for None (or a road that is not two finite numbers: bad data, not a crash)."""
        try:
            mu_hat, lowest = float(road[0]), float(road[1])
        except (TypeError, ValueError, IndexError):
            return self._prm_nominal
        if not (math.isfinite(mu_hat) and math.isfinite(lowest)):
            return self._prm_nominal
        c, prm = self.config, list(self._prm_nominal)
        low = min(max(lowest, 0.02), 2.0)
        mu = max(min(mu_hat, 2.0), low + 0.01)
        gate = c.trust_ratio * c.peak_friction_nominal / c.peak_friction_low   # of the lowest road
        prm[_K_MU], prm[_K_MU_LOW], prm[_K_TRUST] = mu, low, min(gate * low / mu, 0.95)
        return tuple(prm)

    def step(self, torque: np.ndarray, omega: np.ndarray, omega_dot: np.ndarray, fz: np.ndarray,
             ax: float, valid: np.ndarray, dt: float, road: tuple[float, float] | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance all four filters by one sample.

        torque (4,) N m, applied wheel torque (+ drives forward); omega (4,) rad/s measured wheel
        spin; omega_dot (4,) rad/s^2 model-based wheel acceleration from the longitudinal-force
        observer (NOT a raw difference); fz (4,) N estimated vertical loads; ax float m/s^2,
        longitudinal acceleration of the car (used as v_dot of each wheel centre, eq. 3);
        valid (4,) bool, inputs usable per wheel; dt s, time since the previous sample; road
        (mu_hat, mu_lo) of a valid friction estimate, else None (the dry curve, see the module doc).

        Returns (slip (4,) 1, slip_std (4,) 1, slip_valid (4,) bool), copies. Never raises on data:
        a wheel with missing or non-finite inputs holds its slip, its variance grows by the random
        walk dt sigma_rw^2 (capped at the initial variance), and it is flagged invalid. Below
        ``min_speed`` a wheel holds lambda = 0 with the initial variance and is flagged invalid.
        The filter steps themselves are `slip_kernel._wheel` (compiled), numbered as in the module
        doc.
        """
        if (type(valid) is list and len(valid) == 4 and type(torque) is list and len(torque) == 4
                and type(omega) is list and len(omega) == 4 and type(omega_dot) is list
                and len(omega_dot) == 4 and type(fz) is list and len(fz) == 4):
            # Lists of four (the strategy's fast path): the same values the arrays would give.
            try:
                t, w, wd, f = (tuple(map(float, torque)), tuple(map(float, omega)),
                               tuple(map(float, omega_dot)), tuple(map(float, fz)))
                ok_in = tuple(map(bool, valid))
            except (TypeError, ValueError):
                t = w = wd = f = (0.0,) * 4
                ok_in = (False,) * 4
        else:
            try:
                arrays = [np.asarray(a, float).reshape(-1) for a in (torque, omega, omega_dot, fz)]
                ok_arr = np.asarray(valid, bool).reshape(-1)
            except (TypeError, ValueError):
                arrays, ok_arr = [], np.zeros(0, bool)
            if len(arrays) != 4 or any(a.shape != (4,) for a in arrays) or ok_arr.shape != (4,):
                ok_arr = np.zeros(4, bool)   # malformed input is bad data, not a crash
                arrays = [np.zeros(4)] * 4
            t, w, wd, f = (tuple(a.tolist()) for a in arrays)
            ok_in = tuple(ok_arr.tolist())
        try:
            ax_f, dt_f = float(ax), float(dt)
        except (TypeError, ValueError):
            ax_f, dt_f = math.nan, math.nan
        slip, std, valid_out = self.step_values(t, w, wd, f, ax_f, ok_in, dt_f, road)
        return np.array(slip), np.array(std), np.array(valid_out, dtype=bool)

    def step_values(self, torque: tuple[float, ...], omega: tuple[float, ...],
                    omega_dot: tuple[float, ...], fz: tuple[float, ...], ax: float,
                    valid: tuple[bool, ...], dt: float, road: tuple[float, float] | None = None
                    ) -> tuple[tuple[float, ...], tuple[float, ...], tuple[bool, ...]]:
        """`step` on tuples of four Python floats / bools and float ``ax``, ``dt``, already checked
        by the caller (the strategy's path: no arrays). Returns (slip, slip_std, slip_valid),
        tuples of four."""
        if road != self._road:
            self._road, self._prm = road, self._road_params(road)
        common = math.isfinite(ax) and math.isfinite(dt) and dt > 0.0
        dt = min(dt, self.config.max_dt) if common else 0.0
        (self._slip, self._var, self._valid, self._gated, self._nis, resets) = self._kernel(
            self._slip, self._var, self._valid, self._gated, self._nis, self._prm, torque, omega,
            omega_dot, fz, valid, ax, dt, common)
        self.resets += resets
        inertia, lever = self.inertia, self.lever
        self._force = tuple(abs(t - inertia * a) / (f * lever) if f > 1.0 and math.isfinite(t - a)
                            else math.inf for t, a, f in zip(torque, omega_dot, fz))
        sqrt, var = math.sqrt, self._var
        return self._slip, (sqrt(var[0]), sqrt(var[1]), sqrt(var[2]), sqrt(var[3])), self._valid
