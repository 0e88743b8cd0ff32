"""The estimation strategy of the paper's Figure 1: every module, wired in its hierarchy.

    T, w ---------> [1 longitudinal force] --Fx, dw/dt---------------------------------+
    a_y, w_x -----> [2 roll]   --phi----+                                              |
    a_x, w_y -----> [2 pitch]  --theta--+--> [3 vertical force] --Fz--+--> [6 slip] --lambda--> [7 V_x]
    a_x, sum Fx --> [5 mass] --m-------+                              +--> [4 lateral force] --Fy
    delta, w_z ---------------------------------------------------------------^

Each module sees only bus-level inputs and the outputs of modules above it. One ``step`` per
sensor sample; ``dt`` comes from the sample times (the caller clamps it).
"""
from __future__ import annotations

import math
import operator

import numpy as np

from ..config import EstimatorConfig, load_config
from .geometry import ackermann
from .lateral_force import LateralForceConfig, LateralForceEstimator, YawPlaneGeometry
from .longitudinal_force import ForceObserverConfig, LongitudinalForceObserver
from .mass import MassConfig, MassEstimator
from .plausibility import InputPlausibility, PlausibilityConfig
from .roll_pitch import AngleObserver, AngleObserverConfig
from .sensor_noise import SensorNoise, SensorNoiseConfig
from .slip import SlipConfig, SlipEstimator
from .types import Estimates, SensorSample
from .velocity import VelocityConfig, VelocityEstimator, VelocityGeometry
from .velocity_aided import AidedVelocityConfig, AidedVelocityEstimator
from .vertical_force import VerticalForceEstimator

G = 9.81

#: [tuning.<module>] sections of the configuration and the dataclass each one overrides.
TUNING_SECTIONS = {"longitudinal_force": ForceObserverConfig, "roll_pitch": AngleObserverConfig,
                   "mass": MassConfig, "slip": SlipConfig, "velocity": VelocityConfig,
                   "velocity_aided": AidedVelocityConfig,
                   "lateral_force": LateralForceConfig, "plausibility": PlausibilityConfig,
                   "sensor_noise": SensorNoiseConfig}
AIR_DENSITY = 1.2   # kg/m^3, ISO standard atmosphere near sea level
PERIOD_S = 0.01     # s, the sample period
GAP_S = 0.055       # s: a longer step means more than four samples never arrived (silent bus)


def sample_row(s: SensorSample) -> tuple:
    """A sample as `Strategy.chain_values` takes it: (t, torque, omega, steer_wheel_angle, accel,
    gyro, torque_valid, omega_valid, steer_valid, accel_valid, gyro_valid), the arrays as lists of
    Python floats / bools, the form the step works on."""
    return (s.t, _floats(s.torque), _floats(s.omega), s.steer_wheel_angle, _floats(s.accel),
            _floats(s.gyro), _bools(s.torque_valid), _bools(s.omega_valid), s.steer_valid,
            s.accel_valid, s.gyro_valid)


_NAN_3, _NAN_4 = (math.nan,) * 3, (math.nan,) * 4
#: the all-missing sample a silent bus is stepped over as (``Strategy.step``)
_NOTHING_ROW = (math.nan, _NAN_4, _NAN_4, math.nan, _NAN_3, _NAN_3, (False,) * 4, (False,) * 4,
                False, False, False)


class Strategy:
    """All modules of Figure 1 for one vehicle. Usable as soon as constructed."""

    def __init__(self, config: EstimatorConfig | None = None, *, sample_rate_hz: float = 100.0) -> None:
        cfg = config or load_config()
        self.config = cfg
        v = cfg.vehicle
        s = cfg.sensors
        self.vehicle = v
        fx_cfg = cfg.tuning_for("longitudinal_force", ForceObserverConfig)
        self.fx = LongitudinalForceObserver(wheel_radius=v.wheel_radius_loaded,
                                            wheel_inertia=v.wheel_inertia, config=fx_cfg)
        angle_cfg = cfg.tuning_for("roll_pitch", AngleObserverConfig)
        length = v.wheelbase
        a_s = v.sprung_cg_to_front_axle
        h_ra = v.roll_centre_height_front + (v.roll_centre_height_rear - v.roll_centre_height_front) * a_s / length
        self._roll_arm = v.sprung_cg_height - h_ra
        self.roll = AngleObserver(inertia=v.roll_inertia, damping=sum(v.roll_damping()),
                                  stiffness=v.roll_stiffness_to_road(),
                                  input_gain=v.sprung_mass_nominal * self._roll_arm,
                                  accel_var=s.accel_var, gyro_var=s.gyro_var, config=angle_cfg)
        # Pitch is driven by the sum of the observed longitudinal forces (variance: four wheels'
        # torque noise through the loaded radius), not by m a_x: no mass in the loop.
        self.pitch = AngleObserver(inertia=v.pitch_inertia, damping=v.pitch_damping(),
                                   stiffness=v.pitch_stiffness_to_road(), input_gain=-v.cg_height,
                                   accel_var=4.0 * s.torque_var / v.wheel_radius_loaded**2,
                                   gyro_var=s.gyro_var, config=angle_cfg)
        mass_cfg = cfg.tuning_for("mass", MassConfig)
        self.plausibility = InputPlausibility(
            wheel_radius=v.wheel_radius_dynamic, wheel_inertia=v.wheel_inertia,
            loaded_radius=v.wheel_radius_loaded, steering_ratio=v.steering_ratio,
            max_mass=v.mass_nominal + mass_cfg.max_extra, gravity=G,
            config=cfg.tuning_for("plausibility", PlausibilityConfig))
        #: the input groups found implausible in the last sample ('omega_front', 'omega_rear',
        #: 'accel', 'gyro', 'steer'; both wheel groups while the speeds contradict a_x)
        self.implausible: frozenset[str] = frozenset()
        self.mass = MassEstimator(mass_nominal=v.mass_nominal, fs=sample_rate_hz,
                                  force_bandwidth_hz=fx_cfg.natural_frequency_hz,
                                  force_damping=fx_cfg.damping_ratio, accel_var=s.accel_var,
                                  unloaded_radius=v.tyre_unloaded_radius,
                                  tyre_vertical_stiffness=v.tyre_vertical_stiffness,
                                  drag_area=v.drag_area, air_density=AIR_DENSITY, gravity=G,
                                  config=mass_cfg)
        self.fz = VerticalForceEstimator(v)
        self.slip = SlipEstimator(wheel_radius=v.wheel_radius_dynamic, wheel_inertia=v.wheel_inertia,
                                  loaded_radius=v.wheel_radius_loaded,
                                  config=cfg.tuning_for("slip", SlipConfig))
        self.velocity = VelocityEstimator(
            geometry=VelocityGeometry(track_front=v.track_front, track_rear=v.track_rear,
                                      wheel_radius=v.wheel_radius_dynamic),
            config=cfg.tuning_for("velocity", VelocityConfig))
        # 7b. the published V_x: a_x integrated, corrected by the wheels that roll
        self.velocity_aided = AidedVelocityEstimator(
            wheel_radius=v.wheel_radius_dynamic, track_front=v.track_front,
            track_rear=v.track_rear, accel_var=s.accel_var, wheel_speed_var=s.wheel_speed_var,
            gyro_var=s.gyro_var, config=cfg.tuning_for("velocity_aided", AidedVelocityConfig))
        self.lateral = LateralForceEstimator(
            geometry=YawPlaneGeometry(cg_to_front_axle=v.cg_to_front_axle,
                                      cg_to_rear_axle=v.cg_to_rear_axle, track_front=v.track_front,
                                      track_rear=v.track_rear, yaw_inertia=v.yaw_inertia,
                                      mass_nominal=v.mass_nominal),
            accel_var=s.accel_var, gyro_var=s.gyro_var,
            config=cfg.tuning_for("lateral_force", LateralForceConfig))
        # the IMU's noise variances, learnt (`sensor_noise`); what the filters were last given
        self.noise = SensorNoise(accel_var=s.accel_var, gyro_var=s.gyro_var, period=PERIOD_S,
                                 config=cfg.tuning_for("sensor_noise", SensorNoiseConfig))
        self._noise_used = (s.accel_var, s.accel_var, s.gyro_var, s.gyro_var, s.gyro_var)
        # R of the lateral UKF (a_y, yaw rate): the chain decides it, the leaf applies it (each
        # partial step carries it, so a leaf in another process follows too)
        self._lateral_noise = self._leaf_noise = (s.accel_var, s.gyro_var)
        # the vehicle's constants the step uses, as plain attributes (read every sample)
        self._steering_ratio, self._wheelbase = v.steering_ratio, v.wheelbase
        self._track_front, self._r_loaded = v.track_front, v.wheel_radius_loaded
        self._r0, self._kz = v.tyre_unloaded_radius, v.tyre_vertical_stiffness
        self._crr_r0 = v.rolling_resistance_coefficient * v.tyre_unloaded_radius
        self._unsprung_4 = 4.0 * v.unsprung_mass
        self._sprung_cg_height = v.sprung_cg_height
        self._unsprung_pitch_arm = (4.0 * v.unsprung_mass
                                    * (v.sprung_cg_height - v.wheel_radius_loaded))
        self._vx = 0.0
        self._slip = (0.0, 0.0, 0.0, 0.0)   # last valid slip per wheel (0 where invalid)
        # static loads at the nominal mass until the first vertical-force estimate
        self._fz = tuple((np.array([v.cg_to_rear_axle, v.cg_to_rear_axle, v.cg_to_front_axle,
                                    v.cg_to_front_axle]) * v.mass_nominal * G
                          / (2 * v.wheelbase)).tolist())
        self.steps = 0
        self._roll_driven = self._pitch_driven = True     # the observers start at their priors
        # the body angles restart from quasi-static values and settle with the body's own
        # dynamics (restart error decays with ~50 ms time constant in a lane change): 20 samples
        self._warm_roll, self._warm_pitch, self._warm_fy = _Warmup(20), _Warmup(20), _Warmup()
        self._warm_fx = [_Warmup() for _ in range(4)]
        self._warm_slip = [_Warmup() for _ in range(4)]

    def step(self, sample: SensorSample, dt: float) -> Estimates:
        """One sensor sample; ``dt`` s since the previous one. A gap of more than ``GAP_S`` (the
        bus was silent) is first stepped over as one sample with every input missing, so that
        each module restarts from fresh data exactly as after a lost input (and its outputs wait
        out their warm-up), instead of integrating stale states across the gap."""
        return _estimates(self.step_values(sample, dt))

    def step_values(self, sample: SensorSample, dt: float) -> tuple:
        """`step`, its outputs as one flat tuple of Python floats and bools in the order of
        `VALUE_FIELDS` (no arrays: what a throughput job such as replay's CSV writer wants)."""
        if dt > GAP_S:
            self.leaf_values(self._chain(*_NOTHING_ROW, GAP_S))
            dt = PERIOD_S
        return self.leaf_values(self._chain(*sample_row(sample), dt))

    # -- the step in two parts: the chain, and the leaf of the hierarchy ---------------------------
    # The lateral-force module (4) is the one leaf of Figure 1: nothing else reads its outputs, in
    # this step or later. So a throughput job can run it one stage behind the rest, in another
    # process (`vehcan.replay`): ``chain_values`` on one core, ``leaf_values`` on the other, in the
    # same order, gives what ``step_values`` gives (tested).
    def chain_values(self, row: tuple, dt: float) -> list[tuple]:
        """Every module but the leaf, for one `sample_row`; returns the partial steps (two after a
        silent bus, see ``step``) that ``leaf_values`` completes, oldest first."""
        if dt > GAP_S:
            return [self._chain(*_NOTHING_ROW, GAP_S), self._chain(*row, PERIOD_S)]
        return [self._chain(*row, dt)]

    def leaf_values(self, partial: tuple) -> tuple:
        """The lateral-force module on one partial step of ``chain_values`` (on this or another
        Strategy of the same configuration, fed every partial in order): the `step_values` tuple."""
        lateral_in, head, middle, tail, end, noise = partial
        if noise != self._leaf_noise:
            self.lateral.set_noise(accel_var=noise[0], gyro_var=noise[1])
            self._leaf_noise = noise
        fy, fy_std, fy_valid = self.lateral.step_values(*lateral_in)
        fy_ok = self._warm_fy(fy_valid)
        return (head + (fy if fy_ok else _NAN4) + middle + (fy_ok, fy_ok, fy_ok, fy_ok) + tail
                + fy_std + end)

    def _chain(self, t: float, torque: list, omega: list, steer_wheel_angle: float, accel: list,
               gyro: list, torque_valid: list, omega_valid: list, steer_valid: bool,
               accel_valid: bool, gyro_valid: bool, dt: float) -> tuple:
        # Per-wheel quantities are lists / tuples of four Python floats end to end (numpy's
        # per-call cost dominates at this size; the modules' ``step_values`` take and return them)
        # and the output arrays are built once at the end. What is used when an input is missing
        # follows vehcan.degradation.TABLE (the tests hold the two together).
        isfinite = math.isfinite
        dt = min(max(float(dt), 1e-3), 0.05)
        t0, t1, t2, t3 = torque
        w0, w1, w2, w3 = omega
        tv0, tv1, tv2, tv3 = torque_valid
        wv0, wv1, wv2, wv3 = omega_valid
        present = (bool(wv0) and isfinite(w0), bool(wv1) and isfinite(w1),
                   bool(wv2) and isfinite(w2), bool(wv3) and isfinite(w3))
        torque_ok = (bool(tv0) and isfinite(t0), bool(tv1) and isfinite(t1),
                     bool(tv2) and isfinite(t2), bool(tv3) and isfinite(t3))
        ax_m, ay_m, az_m = accel
        p_rate, q_rate, yaw_rate = gyro
        accel_in = bool(accel_valid) and isfinite(ax_m) and isfinite(ay_m) and isfinite(az_m)
        gyro_in = bool(gyro_valid) and isfinite(p_rate) and isfinite(q_rate) and isfinite(yaw_rate)
        steer_in = bool(steer_valid and isfinite(steer_wheel_angle))
        # 0. plausibility: an implausible reading is treated as a lost one from here on
        omega_ok, steer_ok, imu_ok, gyro_ok, speeds_ok = self.plausibility.step(
            omega, torque, torque_ok, present, steer_wheel_angle, steer_in, accel, accel_in, gyro,
            gyro_in, dt)
        if (omega_ok != present or steer_ok != steer_in or imu_ok != accel_in
                or gyro_ok != gyro_in or not speeds_ok):
            self.implausible = _implausible_groups(present, omega_ok, steer_in, steer_ok,
                                                   accel_in, imu_ok, gyro_in, gyro_ok, speeds_ok)
        elif self.implausible:
            self.implausible = frozenset()
        self.noise.step(accel, imu_ok, gyro, gyro_ok, dt)
        if self.steps % 10 == 0:
            self._apply_noise()
        wheel_ok = (torque_ok[0] and omega_ok[0], torque_ok[1] and omega_ok[1],
                    torque_ok[2] and omega_ok[2], torque_ok[3] and omega_ok[3])
        delta = steer_wheel_angle / self._steering_ratio if steer_ok else 0.0
        d_fl, d_fr = ackermann(delta, self._wheelbase, self._track_front)
        c_fl, c_fr = math.cos(d_fl), math.cos(d_fr)

        # 1. longitudinal forces (wheel dynamics only). The observer estimates the tyre's moment
        # about the wheel centre; it becomes a force through the loaded radius at the current load
        # (last step's Fz), less the rolling-resistance moment that the wheel also feels.
        fxo = self.fx
        r_l = self._r_loaded
        m0, m1, m2, m3 = fxo.step_values(torque, omega, dt, wheel_ok)
        moment = (m0 * r_l, m1 * r_l, m2 * r_l, m3 * r_l)
        fx_valid = fxo.valid_values
        v0, v1, v2, v3 = fx_valid
        all_fx_valid = v0 and v1 and v2 and v3
        r0, kz, crr_r0 = self._r0, self._kz, self._crr_r0
        tanh = math.tanh
        f0, f1, f2, f3 = self._fz
        fz_prev = (max(f0, 0.0), max(f1, 0.0), max(f2, 0.0), max(f3, 0.0))
        f0, f1, f2, f3 = fz_prev
        # r0 - f / kz: the loaded radius
        fx = ((moment[0] - crr_r0 * f0 * tanh(w0 / 2.0)) / (r0 - f0 / kz),
              (moment[1] - crr_r0 * f1 * tanh(w1 / 2.0)) / (r0 - f1 / kz),
              (moment[2] - crr_r0 * f2 * tanh(w2 / 2.0)) / (r0 - f2 / kz),
              (moment[3] - crr_r0 * f3 * tanh(w3 / 2.0)) / (r0 - f3 / kz))
        fx_used = (fx[0] if v0 else 0.0, fx[1] if v1 else 0.0, fx[2] if v2 else 0.0,
                   fx[3] if v3 else 0.0)
        a0, a1, a2, a3 = fxo.wheel_acceleration_list()
        omega_dot = (a0 if wheel_ok[0] else 0.0, a1 if wheel_ok[1] else 0.0,
                     a2 if wheel_ok[2] else 0.0, a3 if wheel_ok[3] else 0.0)

        # 2. roll and pitch (1-DOF planes); their gains follow the mass estimate. Pitch is driven
        # by the sum of the wheel forces, or by m a_x while a wheel's force is unknown. A plane
        # whose driving input returns after a gap restarts from its quasi-static angle.
        m_hat = self.mass.mass
        self.roll.gain = (m_hat - self._unsprung_4) * self._roll_arm
        # pitch arm per newton of tyre force: the whole car's CG height, the payload at the sprung
        # CG: h_s - 4 m_u (h_s - R_l) / m
        self.pitch.gain = -(self._sprung_cg_height - self._unsprung_pitch_arm / m_hat)
        if imu_ok and not self._roll_driven:
            self.roll.restart(ay_m, p_rate if gyro_ok else math.nan)
        self._roll_driven = imu_ok
        roll, roll_rate, roll_std = self.roll.step(ay_m, p_rate, dt, accel_ok=imu_ok, rate_ok=gyro_ok)
        fx_sum = 0.0 + fx_used[0] * c_fl + fx_used[1] * c_fr + fx_used[2] + fx_used[3]
        pitch_in, pitch_in_ok = (fx_sum, True) if all_fx_valid else (m_hat * ax_m, imu_ok)
        if pitch_in_ok and not self._pitch_driven:
            self.pitch.restart(pitch_in, q_rate if gyro_ok else math.nan)
        self._pitch_driven = pitch_in_ok
        pitch, _, pitch_std = self.pitch.step(pitch_in, q_rate, dt, accel_ok=pitch_in_ok,
                                              rate_ok=gyro_ok)
        # without the rate gyro the angles run on the model alone: used inside, not published
        roll_valid = self._warm_roll(self.roll.valid and gyro_ok)
        pitch_valid = self._warm_pitch(self.pitch.valid and gyro_ok)
        angles_ok = roll_valid and pitch_valid
        # road-frame specific force: rotate the body-axis reading by roll, then pitch
        cr_, sr_ = math.cos(roll), math.sin(roll)
        cp_, sp_ = math.cos(pitch), math.sin(pitch)
        ay_road = cr_ * ay_m - sr_ * az_m
        z_tmp = sr_ * ay_m + cr_ * az_m
        ax_road = cp_ * ax_m + sp_ * z_tmp
        az_road = -sp_ * ax_m + cp_ * z_tmp

        # 5. mass (uses module 1 and the pitch angle; the supervisor uses the last velocity).
        # Any input missing: the estimate is held (and stays valid: it is learned, not measured).
        s0, s1, s2, s3 = self._slip
        mass = self.mass.step(ax=ax_road,
                              moments=((moment[0] if v0 else 0.0) * c_fl,
                                       (moment[1] if v1 else 0.0) * c_fr,
                                       moment[2] if v2 else 0.0, moment[3] if v3 else 0.0),
                              loads=fz_prev, speed=self._vx, ay=ay_road,
                              yaw_rate=yaw_rate if gyro_ok else math.inf, steer=delta,
                              max_abs_slip=max(abs(s0), abs(s1), abs(s2), abs(s3)),
                              valid=imu_ok and angles_ok and steer_ok and all_fx_valid and speeds_ok)

        # 3. vertical forces
        fz = self.fz.step_values(mass=mass, ax_road=ax_road, ay_road=ay_road, az=az_road,
                                 roll=roll, roll_rate=roll_rate,
                                 pitch_accel=self.pitch.acceleration)
        fz_ok = (imu_ok and angles_ok and isfinite(fz[0]) and isfinite(fz[1]) and isfinite(fz[2])
                 and isfinite(fz[3]))
        if fz_ok:
            self._fz = fz

        # 6. slip ratio per wheel, 7. longitudinal velocity. Without the steering angle the front
        # wheels' heading is unknown: the speed comes from the rear wheels alone.
        # (wheel speeds that contradict the accelerometer say nothing of slip or of V_x)
        slip_fz_ok = fz_ok and speeds_ok
        slip_in_ok = (wheel_ok[0] and slip_fz_ok, wheel_ok[1] and slip_fz_ok,
                      wheel_ok[2] and slip_fz_ok, wheel_ok[3] and slip_fz_ok)
        w_t = tuple(omega)
        slip, slip_std, slip_valid = self.slip.step_values(
            tuple(torque), w_t, omega_dot, fz, ax_road, slip_in_ok, dt)
        warm = self._warm_slip
        slip_valid_l = (warm[0](slip_valid[0]), warm[1](slip_valid[1]), warm[2](slip_valid[2]),
                        warm[3](slip_valid[3]))
        speed_wheels = (omega_ok[0] and steer_ok and speeds_ok,
                        omega_ok[1] and steer_ok and speeds_ok, omega_ok[2] and speeds_ok,
                        omega_ok[3] and speeds_ok)
        vx, vx_ok, vxb, vxb_ok = self.velocity.step_values(
            w_t, omega_dot, yaw_rate if gyro_ok else 0.0, (float(d_fl), float(d_fr)), slip,
            slip_valid_l, speed_wheels, dt)
        # 7b. published V_x: the wheel-based one aided by a_x,road (through all-wheel slip)
        vx, vx_ok = self.velocity_aided.step(
            w_t, omega_dot, wheel_ok, speed_wheels, slip, slip_std, slip_valid_l, fx, fx_valid,
            self._fz, yaw_rate if gyro_ok else 0.0, ay_road, (c_fl, c_fr), ax_road, imu_ok, pitch_std, vx, vx_ok, dt)
        if vx_ok:
            self._vx = vx
        sl0, sl1, sl2, sl3 = slip_valid_l
        self._slip = (slip[0] if sl0 else 0.0, slip[1] if sl1 else 0.0, slip[2] if sl2 else 0.0,
                      slip[3] if sl3 else 0.0)

        # 4. lateral forces: the leaf (``leaf_values``), on these inputs
        lateral_in = (float(ay_road), float(yaw_rate), float(vx), (d_fl, d_fr, 0.0, 0.0),
                      fx_used, fz, float(mass),
                      imu_ok and gyro_ok and steer_ok and vx_ok and fz_ok and all_fx_valid, dt)
        warm = self._warm_fx
        fx_out = (warm[0](fx_valid[0]), warm[1](fx_valid[1]), warm[2](fx_valid[2]),
                  warm[3](fx_valid[3]))

        self.steps += 1
        mass_std, mass_converged = self.mass.std_converged()
        # the mass is learnt, not measured: a lost input holds it (valid); it is invalid only if
        # its state is broken or it sits at its saturation (a clip, not an estimate)
        mass_ok = self.mass.healthy and not self.mass.saturated
        nan = math.nan
        fz_o = fz if fz_ok else _NAN4
        # the `VALUE_FIELDS` tuple around the leaf's fy, fy_valid and fy_std
        return (lateral_in,
                (t, fx[0] if fx_out[0] else nan, fx[1] if fx_out[1] else nan,
                 fx[2] if fx_out[2] else nan, fx[3] if fx_out[3] else nan),
                (fz_o[0], fz_o[1], fz_o[2], fz_o[3],
                 slip[0] if sl0 else nan, slip[1] if sl1 else nan, slip[2] if sl2 else nan,
                 slip[3] if sl3 else nan,
                 mass, vx if vx_ok else nan, vxb if vxb_ok else nan,
                 roll if roll_valid else nan, pitch if pitch_valid else nan, *fx_out),
                (fz_ok, fz_ok, fz_ok, fz_ok, sl0, sl1, sl2, sl3,
                 mass_ok, bool(vx_ok), bool(vxb_ok), roll_valid, pitch_valid),
                (*slip_std, mass_std, roll_std, pitch_std, mass_converged), self._lateral_noise)

    def _apply_noise(self) -> None:
        """Pass the learnt IMU noise variances on to the filters that use them, when one has moved
        by more than ``apply_change`` since it was last passed on: the lateral UKF's R (a_y, yaw
        rate; through the partial step to ``leaf_values``), the roll observer's input and gyro
        noise (a_y, roll rate), the pitch observer's gyro noise (its input is the tyre forces)
        and the mass estimator's 1-sigma (a_x)."""
        (ax, ay, _), (p, q, r) = self.noise.variances()
        new = (ax, ay, p, q, r)
        change = self.noise.config.apply_change
        if all(abs(a - b) <= change * b for a, b in zip(new, self._noise_used)):
            return
        self._noise_used = new
        self._lateral_noise = (ay, r)
        self.roll.set_noise(accel_var=ay, gyro_var=p)
        self.pitch.set_noise(gyro_var=q)
        self.mass.set_accel_noise(ax)

    # -- persistence (the daemon saves and restores this) -----------------------------------------
    def learned_state(self) -> dict:
        """What this strategy has learned that outlives a restart: the mass estimate, kg, its
        1-sigma, kg, whether it counts as converged, and the estimator's own state to restore."""
        return {"mass": self.mass.mass, "std": self.mass.std, "converged": self.mass.converged,
                "estimator": self.mass.state()}

    def restore_learned(self, estimator: dict, *, new_journey: bool, mass_kg: float | None = None,
                        std_kg: float = 0.0) -> None:
        """Start from ``learned_state()['estimator']`` (`MassEstimator.restore`: the saved mass
        ``mass_kg`` with 1-sigma ``std_kg`` becomes the prior of a fresh estimation); raises
        VehcanError, changing nothing, if it is unusable or contradicts ``mass_kg``."""
        self.mass.restore(estimator, new_journey=new_journey, mass_kg=mass_kg, std_kg=std_kg)


_NAN4 = (math.nan,) * 4
_WHEELS = ("FL", "FR", "RL", "RR")


def _implausible_groups(present, omega_ok, steer_in, steer_ok, accel_in, accel_ok, gyro_in,
                        gyro_ok, speeds_ok) -> frozenset[str]:
    """`Strategy.implausible` from the plausibility step's flags (the rare path)."""
    out = set()
    if not speeds_ok or omega_ok[0:2] != present[0:2]:
        out.add("omega_front")
    if not speeds_ok or omega_ok[2:4] != present[2:4]:
        out.add("omega_rear")
    if steer_ok != steer_in:
        out.add("steer")
    if accel_ok != accel_in:
        out.add("accel")
    if gyro_ok != gyro_in:
        out.add("gyro")
    return frozenset(out)

#: The outputs of `Strategy.step_values`, in order: the sample time, the per-wheel values (four
#: each, FL FR RL RR) and the scalars of `Estimates`, then their validity flags, then the 1-sigma
#: values and the mass's converged flag. The first 43 are replay's CSV columns.
VALUE_FIELDS = (("t",) + tuple(f"{q}_{w}" for q in ("fx", "fy", "fz", "slip") for w in _WHEELS)
                + ("mass", "vx", "vx_baseline", "roll", "pitch")
                + tuple(f"{q}_{w}_valid" for q in ("fx", "fy", "fz", "slip") for w in _WHEELS)
                + ("mass_valid", "vx_valid", "vx_baseline_valid", "roll_valid", "pitch_valid")
                + tuple(f"{q}_{w}_std" for q in ("fy", "slip") for w in _WHEELS)
                + ("mass_std", "roll_std", "pitch_std", "mass_converged"))


#: `VALUE_FIELDS` by name: which positions make up each per-wheel array of `Estimates` (values,
#: 1-sigmas, flags) and which are its scalars; `_estimates` builds it from these alone
_INDEX = {name: i for i, name in enumerate(VALUE_FIELDS)}
_FLOAT_ARRAYS = ("fx", "fy", "fz", "slip", "fy_std", "slip_std")
_FLAG_ARRAYS = ("fx_valid", "fy_valid", "fz_valid", "slip_valid")


def _wheel_names(array: str) -> tuple[str, ...]:
    """'fy_std' -> ('fy_FL_std', ..., 'fy_RR_std'): an `Estimates` array's `VALUE_FIELDS` names."""
    quantity, _, suffix = array.partition("_")
    return tuple(f"{quantity}_{w}" + (f"_{suffix}" if suffix else "") for w in _WHEELS)


_PER_WHEEL = {n for array in _FLOAT_ARRAYS + _FLAG_ARRAYS for n in _wheel_names(array)}
_SCALARS = tuple(n for n in VALUE_FIELDS if n not in _PER_WHEEL)
_take_floats = operator.itemgetter(*(_INDEX[n] for a in _FLOAT_ARRAYS for n in _wheel_names(a)))
_take_flags = operator.itemgetter(*(_INDEX[n] for a in _FLAG_ARRAYS for n in _wheel_names(a)))
_take_scalars = operator.itemgetter(*(_INDEX[n] for n in _SCALARS))


def _estimates(v: tuple) -> Estimates:
    """`Estimates` from a `VALUE_FIELDS` tuple, by name: the per-wheel arrays are views of one
    float and one flag array (two arrays built instead of ten)."""
    out = np.array(_take_floats(v))
    flags = np.array(_take_flags(v), dtype=bool)
    arrays = {name: out[4 * i:4 * i + 4] for i, name in enumerate(_FLOAT_ARRAYS)}
    arrays.update({name: flags[4 * i:4 * i + 4] for i, name in enumerate(_FLAG_ARRAYS)})
    return Estimates(**dict(zip(_SCALARS, _take_scalars(v))), **arrays)


def _floats(values) -> list[float]:
    """A sample's array as a list of Python floats (``np.asarray(values, float).tolist()``; an
    array of float64, what ingest gives, is listed directly)."""
    if type(values) is np.ndarray and values.dtype is _F8:
        return values.tolist()
    return np.asarray(values, float).tolist()


def _bools(values) -> list[bool]:
    """A sample's flags as a list of Python bools (``np.asarray(values, bool).tolist()``)."""
    if type(values) is np.ndarray and values.dtype is _B1:
        return values.tolist()
    return np.asarray(values, bool).tolist()


_F8, _B1 = np.dtype(float), np.dtype(bool)


class _Warmup:
    """An output whose inputs were lost is trusted again only ``n`` samples after they return:
    the filters restart from their held (stale) or quasi-static states and need a few of their
    time constants to settle. The slowest of the restarted loops, the wheel-force observer at
    20 Hz / zeta 1, settles (2 %) in about 4 / (zeta w_n) = 32 ms; 10 samples give three times that.
    At start-up the flag is not delayed: every filter starts from its prior as it always did."""

    __slots__ = ("n", "run")

    def __init__(self, n: int = 10) -> None:
        self.n = n
        self.run = n

    def __call__(self, ok: bool) -> bool:
        self.run = self.run + 1 if ok else 0
        return ok and self.run >= self.n
