"""The published 1-sigma of each force, and when a value is too uncertain to go out valid.

A box beside the modules of Figure 1: it takes their estimates and their own 1-sigmas (what the
filters know) and adds what the spec sheet may get wrong (`tolerances`), carried to each output
by linearisation (every relation here is linear in the spec values, or nearly: the load
transfer in the CG's position and height, a force in its lever arm). The sources are independent;
within one source the wheels' errors are correlated (a CG further forward loads both front
wheels), so each source is a vector over the wheels and the variances add per wheel.

An unknown payload moves the CG by m_p / m times its position, m_p = m - m_nominal from the
mass estimate with its 1-sigma, the position anywhere in the load envelope (`PayloadEnvelope`):
    sigma_x^2 = cg_x^2 + E[m_p^2] / m^2 E[x_p^2],    E[m_p^2] = (m - m_nom)^2 + sigma_m^2
(likewise y, and the height about the spec CG height); an empty car keeps the spec's tolerance.

Validity limits: a force whose 1-sigma passes `FORCE_LIMIT_SHARE` of the mean wheel load
(m g / 4: 2.1 kN on a 1720 kg car) tells a controller little more than its sign, and goes out
invalid; likewise V_x beyond `vx_limit`, the mass beyond `MASS_LIMIT_SHARE` of its nominal.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from .tolerances import PayloadEnvelope, ToleranceConfig

G = 9.81
#: a force is published valid while its 1-sigma is at most this share of the mean wheel load:
#: beyond it the 2-sigma band spans most of a wheel's load range, and the value says little more
#: than its sign. A car of unknown payload, its mass still the prior, is inside it (its front
#: loads' 1-sigma, measured: 37 % of m g / 4 on the midsize car, 40 % on a front-heavy small car)
FORCE_LIMIT_SHARE = 0.5
#: V_x is published valid while its 1-sigma is at most max(abs, rel |V_x|): m/s, 1 (a controller
#: that needs better reads the 1-sigma; the radius tolerance alone is ~3 % of the speed)
VX_LIMIT_ABS, VX_LIMIT_REL = 0.5, 0.05
#: the mass is published valid while its 1-sigma is at most this share of the nominal mass, or
#: the prior's 1-sigma if larger: the prior (400 kg, the load rating; 25 % of a 1585 kg car) is a
#: usable value, every load budget carries it; `Mass_Converged` says learnt
MASS_LIMIT_SHARE = 0.25


def vx_limit(vx: float) -> float:
    """m/s: the largest 1-sigma V_x ``vx`` may go out valid with."""
    return max(VX_LIMIT_ABS, VX_LIMIT_REL * abs(vx))


class CgSpread(NamedTuple):
    """1-sigma of the CG's position, m, about the spec's (payload included)."""

    x: float
    y: float
    z: float
    payload_rms: float      # kg, sqrt(E[m_p^2])


class LateralBudget(NamedTuple):
    """What the lateral-force leaf needs of the budget (`Uncertainty.lateral_budget`)."""

    cg_x: float               # m, 1-sigma of the CG's x
    mass_rel: float           # 1, mass 1-sigma / mass
    inertia_rel: float        # 1, yaw inertia 1-sigma / yaw inertia (spec and payload)
    share_front: float        # 1, 1-sigma of a front wheel's share of its axle's force
    share_rear: float
    limit: float              # N, the validity limit of a force

    @classmethod
    def unknown(cls) -> LateralBudget:
        nan = math.nan
        return cls(nan, nan, nan, nan, nan, nan)


class Uncertainty:
    """The force budgets of one vehicle (module docstring). Stateless but for the previous
    longitudinal force estimates (their rate, for the observer's lag)."""

    @classmethod
    def for_vehicle(cls, vehicle, sensors, tolerances: ToleranceConfig, *,
                    force_bandwidth_hz: float, force_damping: float,
                    sample_period: float = 0.01) -> Uncertainty:
        return cls(vehicle, sensors, tolerances, force_bandwidth_hz=force_bandwidth_hz,
                   force_damping=force_damping, sample_period=sample_period)

    def __init__(self, vehicle, sensors, tolerances: ToleranceConfig, *,
                 force_bandwidth_hz: float, force_damping: float,
                 sample_period: float = 0.01) -> None:
        v, t = vehicle, tolerances
        self.tol = t
        self.nominal = v.mass_nominal
        self._a, self._b, self._l = v.cg_to_front_axle, v.cg_to_rear_axle, v.wheelbase
        self._tf, self._tr = v.track_front, v.track_rear
        kf, kr = v.roll_stiffness()
        tyre_f = 0.5 * v.tyre_vertical_stiffness * v.track_front ** 2
        tyre_r = 0.5 * v.tyre_vertical_stiffness * v.track_rear ** 2
        self._kf, self._kr = kf * tyre_f / (kf + tyre_f), kr * tyre_r / (kr + tyre_r)
        self._share_e = self._kf / (self._kf + self._kr)     # front share of the elastic transfer
        a_s = v.sprung_cg_to_front_axle
        self._sf, self._sr = (self._l - a_s) / self._l, a_s / self._l
        self._hf, self._hr = v.roll_centre_height_front, v.roll_centre_height_rear
        self._mu4 = 4.0 * v.unsprung_mass
        self._iy, self._iz = v.pitch_inertia, v.yaw_inertia
        # the roll plane (as `BodyPlanes`): the sprung CG's arm over the roll axis, N m/rad to road
        h_ra = self._hf + (self._hr - self._hf) * a_s / self._l
        self._roll_arm = v.sprung_cg_height - h_ra
        self._k_roll = v.roll_stiffness_to_road()
        self.envelope = PayloadEnvelope.of(t, cg_to_front_axle=self._a, cg_to_rear_axle=self._b,
                                           cg_height=v.cg_height)
        # longitudinal force: lever arm, wheel inertia, the observer's noise and lag
        self._r_l, self._j = v.wheel_radius_loaded, v.wheel_inertia
        wn = 2.0 * math.pi * force_bandwidth_hz
        self._lag_s = 2.0 * force_damping / wn             # tracking error per N/s of force rate
        # white wheel-speed noise through F = -(J / r) wn^2 s / (s^2 + 2 zeta wn s + wn^2) w
        speed_noise = (self._j / self._r_l) ** 2 * sensors.wheel_speed_var * sample_period \
            * wn ** 3 / (4.0 * force_damping)
        self._fx_noise_var = sensors.torque_var / self._r_l ** 2 + speed_noise
        self._crr = v.rolling_resistance_coefficient
        self._period = sample_period
        self._fx_prev = (math.nan,) * 4

    # ---- the CG ----------------------------------------------------------------------------------
    def cg(self, mass: float, mass_std: float) -> CgSpread:
        """The CG's 1-sigma for a car of ``mass`` +- ``mass_std`` kg (module docstring)."""
        t, e = self.tol, self.envelope
        extra = mass - self.nominal
        sm = mass_std if math.isfinite(mass_std) else 0.0
        p2 = extra * extra + sm * sm
        w = p2 / (mass * mass) if mass > 0.0 else 0.0
        return CgSpread(math.sqrt(t.cg_x ** 2 + w * e.x2), math.sqrt(t.cg_y ** 2 + w * e.y2),
                        math.sqrt(t.cg_height ** 2 + w * e.z2), math.sqrt(p2))

    def force_limit(self, mass: float) -> float:
        """N: the validity limit of a force's 1-sigma (`FORCE_LIMIT_SHARE` of m g / 4)."""
        return FORCE_LIMIT_SHARE * 0.25 * G * (mass if mass > 0.0 else self.nominal)

    # ---- the body's roll ---------------------------------------------------------------------------
    def roll_std(self, roll_sigma: float, roll: float, mass: float, cg: CgSpread) -> float:
        """rad: the roll observer's published 1-sigma with what a payload adds: its height moves
        the roll arm (the angle scales with it; the spec's own tolerance is in ``roll_sigma``), and
        its offset from the centre line tilts the body statically, which the accelerometer reads
        as g sin(phi_0) of a_y and the roll model turns into m_s h' g phi_0 / K of roll (the truth
        is measured from the laden car's rest)."""
        t = self.tol
        dz = math.sqrt(max(cg.z * cg.z - t.cg_height * t.cg_height, 0.0))
        dy = math.sqrt(max(cg.y * cg.y - t.cg_y * t.cg_y, 0.0))
        m_s = mass - self._mu4
        tilt = mass * G * dy / self._k_roll
        static = m_s * self._roll_arm * G * tilt / self._k_roll
        scale = dz / self._roll_arm * roll
        return math.sqrt(roll_sigma * roll_sigma + scale * scale + static * static)

    # ---- vertical forces ---------------------------------------------------------------------------
    def fz(self, *, mass: float, mass_std: float, cg: CgSpread, ax: float, ay: float, az: float,
           roll: float, roll_std: float, pitch_accel: float, fz: tuple, accel_var: float
           ) -> tuple[tuple[float, float, float, float], tuple[float, float]]:
        """(1-sigma (4,) N of the loads ``fz`` of `VerticalForceEstimator`, FL FR RL RR; the
        1-sigma of each axle's left/right transfer (front, rear), N). Inputs as that module's,
        ``roll_std`` the roll angle's published 1-sigma, rad; ``accel_var`` (m/s^2)^2."""
        t = self.tol
        l, tf, tr = self._l, self._tf, self._tr
        m_s = mass - self._mu4
        fzf = fz[0] + fz[1]
        fzr = fz[2] + fz[3]
        # sources acting on the axle loads (both wheels alike) and on the transfer (+ right wheel)
        vt_f = vt_r = 0.0
        # 1. the mass: every load scales with it
        rel = (mass_std / mass) if mass > 0.0 and math.isfinite(mass_std) else 0.0
        # 2. the CG's x: the axle split of m a_z, and the axles' shares of the roll-centre transfer
        axle = mass * az * cg.x / (2.0 * l)
        tfx = self._hf * m_s * ay * cg.x / (l * tf)
        trx = -self._hr * m_s * ay * cg.x / (l * tr)
        # 3. the CG's height: the pitch transfer m a_x h / L, and the roll moment m a_y h
        axh = mass * ax * cg.z / (2.0 * l)
        tfh = self._share_e * mass * ay * cg.z / tf
        trh = (1.0 - self._share_e) * mass * ay * cg.z / tr
        # 4. the CG's y: a left CG loads the left wheels by the axle load y / t
        tfy, try_ = fzf * cg.y / tf, fzr * cg.y / tr
        # 5. the roll angle, 6. the front share of the roll stiffness, 7. the roll centres
        tfr, trr = self._kf * roll_std / tf, self._kr * roll_std / tr
        moment = (self._kf + self._kr) * roll
        tfs, trs = t.roll_stiffness_share * moment / tf, -t.roll_stiffness_share * moment / tr
        tfc = t.roll_centre_height * m_s * ay * self._sf / tf
        trc = t.roll_centre_height * m_s * ay * self._sr / tr
        # 8. the pitch inertia, 9. the accelerometer's noise on a_z (the axle loads)
        ai = t.inertia * self._iy * pitch_accel / (2.0 * l)
        sz = math.sqrt(accel_var) if accel_var > 0.0 else 0.0
        azf, azr = mass * self._b * sz / (2.0 * l), mass * self._a * sz / (2.0 * l)
        vt_f = tfh * tfh + tfy * tfy + tfr * tfr + tfs * tfs + tfc * tfc
        vt_r = trh * trh + try_ * try_ + trr * trr + trs * trs + trc * trc
        out = []
        for i, (sign_axle, sign_side) in enumerate(((1.0, -1.0), (1.0, 1.0), (-1.0, -1.0),
                                                    (-1.0, 1.0))):
            front = i < 2
            xs = sign_axle * axle + sign_side * (tfx if front else trx)
            hs = -sign_axle * axh + sign_side * (tfh if front else trh)
            others = (vt_f - tfh * tfh) if front else (vt_r - trh * trh)
            noise = azf if front else azr
            var = ((rel * fz[i]) ** 2 + xs * xs + hs * hs + others + ai * ai + noise * noise
                   + (t.model * fz[i]) ** 2)
            out.append(math.sqrt(var))
        return (out[0], out[1], out[2], out[3]), (math.sqrt(vt_f), math.sqrt(vt_r))

    # ---- longitudinal forces ----------------------------------------------------------------------
    def fx(self, *, fx: tuple, torque: tuple, omega_dot: tuple, fz: tuple, brake: tuple,
           brake_std: float, dt: float) -> tuple[float, float, float, float]:
        """1-sigma (4,) N of the observer's forces ``fx`` (N) from the measured ``torque`` (N m),
        the observers' ``omega_dot`` (rad/s^2), the loads ``fz`` (N), the brakes' torque at the
        spec gain ``brake`` (N m) and that gain's relative 1-sigma ``brake_std``."""
        t = self.tol
        r, prev = self._r_l, self._fx_prev
        rate_scale = self._lag_s / max(dt, 1e-3)
        out = []
        for i in range(4):
            f = fx[i]
            var = (self._fx_noise_var + (t.rolling_radius * f) ** 2
                   + (t.drive_torque * torque[i] / r) ** 2
                   + (t.wheel_inertia * self._j * omega_dot[i] / r) ** 2
                   + (self._crr * max(fz[i], 0.0)) ** 2 + (brake_std * brake[i] / r) ** 2)
            if math.isfinite(prev[i]):
                lag = rate_scale * (f - prev[i])
                var += lag * lag
            out.append(math.sqrt(var) if math.isfinite(var) else math.nan)
        self._fx_prev = tuple(fx)
        return out[0], out[1], out[2], out[3]

    # ---- lateral forces ----------------------------------------------------------------------------
    def lateral_budget(self, *, mass: float, mass_std: float, cg: CgSpread, fz: tuple,
                       transfer_std: tuple[float, float]) -> LateralBudget:
        """The budget the lateral-force leaf completes with its own axle forces (`fy_std`)."""
        rel = (mass_std / mass) if mass > 0.0 and math.isfinite(mass_std) else 0.0
        e = self.envelope
        iz = self._iz * mass / self.nominal
        inertia = math.hypot(self.tol.inertia, cg.payload_rms * (e.x2 + e.y2) / iz)
        fzf, fzr = fz[0] + fz[1], fz[2] + fz[3]
        share_f = transfer_std[0] / fzf if fzf > 0.0 else 0.5
        share_r = transfer_std[1] / fzr if fzr > 0.0 else 0.5
        return LateralBudget(cg.x, rel, inertia, min(share_f, 0.5), min(share_r, 0.5),
                             self.force_limit(mass))


def fy_std(fy: tuple, fy_std: tuple, budget: LateralBudget, *, cg_to_front_axle: float,
           cg_to_rear_axle: float) -> tuple[float, float, float, float]:
    """1-sigma (4,) N of the leaf's per-wheel lateral forces ``fy`` (N): its filter's own (the
    axle force's 1-sigma times the wheel's share, ``fy_std``) and the budget's: the CG's x moves
    the axle split of the total F by F sigma_x / L, the mass scales both, the yaw inertia's error
    moves the split by its share of the yaw moment M = a F_f - b F_r, and each wheel's share of
    its axle's force is as uncertain as its load's transfer (module docstring)."""
    a, b = cg_to_front_axle, cg_to_rear_axle
    length = a + b
    f_front, f_rear = fy[0] + fy[1], fy[2] + fy[3]
    total = f_front + f_rear
    moment = a * f_front - b * f_rear
    split = total * budget.cg_x / length
    inertia = moment * budget.inertia_rel / length
    out = []
    for i in range(4):
        front = i < 2
        axle = f_front if front else f_rear
        own = fy_std[0] + fy_std[1] if front else fy_std[2] + fy_std[3]    # the axle's (shares sum to 1)
        share = fy[i] / axle if axle != 0.0 else 0.5
        axle_var = own * own + split * split + (budget.mass_rel * axle) ** 2 + inertia * inertia
        s_std = budget.share_front if front else budget.share_rear
        out.append(math.sqrt(share * share * axle_var + (s_std * axle) ** 2))
    return out[0], out[1], out[2], out[3]


def slip_agrees(slip: tuple, slip_std: tuple, valid: tuple, omega: tuple, vx: float,
                vx_std: float, yaw_rate: float, cos_steer: tuple, *, radius: float,
                half_tracks: tuple, gyro_var: float
                ) -> tuple[bool, bool, bool, bool]:
    """Which of the slip estimates ``slip`` (1, with their 1-sigma and ``valid`` flags) the
    wheel kinematics confirm: each wheel's slip against the published V_x, lambda_kin =
    w r cos(delta) / (u - r_z y) - 1, is known to sigma_kin^2 = (1 + lambda)^2 (sigma_u / u)^2
    + (sigma_r y / u)^2 (the speed's published 1-sigma holds the rolling radius's tolerance, which
    the wheel's own w r shares; the yaw rate's noise across the track); a slip more than 3 combined sigmas from it is not published valid (traction control
    holding four wheels at 0.3 slip on ice, which the force-based filter, on its modal curve,
    reads as 0.01). Without a valid V_x nothing confirms a slip: none is valid."""
    if not (math.isfinite(vx) and math.isfinite(vx_std) and abs(vx) > 1.0):
        return (False, False, False, False)
    rz = yaw_rate if math.isfinite(yaw_rate) else 0.0
    rel2 = (vx_std / vx) ** 2
    out = []
    for i in range(4):
        ok = valid[i]
        if ok:
            y = half_tracks[i]
            ground = vx - rz * y
            w = omega[i]
            if not (math.isfinite(w) and abs(ground) > 0.5):
                ok = False
            else:
                kin = w * radius * cos_steer[i] / ground - 1.0
                var = ((1.0 + kin) ** 2 * rel2 + gyro_var * (y / ground) ** 2
                       + slip_std[i] * slip_std[i])
                ok = (slip[i] - kin) ** 2 <= 9.0 * var
        out.append(bool(ok))
    return out[0], out[1], out[2], out[3]

