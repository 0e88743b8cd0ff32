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

import numpy as np

from ..config import EstimatorConfig, load_config
from .geometry import ackermann
from .lateral_force import LateralForceConfig, LateralForceEstimator, YawPlaneGeometry
from .longitudinal_force import ForceObserverConfig, LongitudinalForceObserver
from .mass import MassConfig, MassEstimator
from .roll_pitch import AngleObserver, AngleObserverConfig
from .slip import SlipConfig, SlipEstimator
from .types import Estimates, SensorSample
from .velocity import VelocityConfig, VelocityEstimator, VelocityGeometry
from .vertical_force import VerticalForceEstimator

G = 9.81
AIR_DENSITY = 1.2   # kg/m^3, ISO standard atmosphere near sea level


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
        self.mass = MassEstimator(mass_nominal=v.mass_nominal, fs=sample_rate_hz,
                                  force_bandwidth_hz=fx_cfg.natural_frequency_hz,
                                  force_damping=fx_cfg.damping_ratio, accel_var=s.accel_var,
                                  unloaded_radius=v.tyre_unloaded_radius,
                                  tyre_vertical_stiffness=v.tyre_vertical_stiffness, gravity=G,
                                  config=cfg.tuning_for("mass", MassConfig))
        self.fz = VerticalForceEstimator(v)
        self.slip = SlipEstimator(wheel_radius=v.wheel_radius_dynamic, wheel_inertia=v.wheel_inertia,
                                  loaded_radius=v.wheel_radius_loaded,
                                  config=cfg.tuning_for("slip", SlipConfig))
        self.velocity = VelocityEstimator(
            geometry=VelocityGeometry(track_front=v.track_front, track_rear=v.track_rear,
                                      wheel_radius=v.wheel_radius_dynamic),
            config=cfg.tuning_for("velocity", VelocityConfig))
        self.lateral = LateralForceEstimator(
            geometry=YawPlaneGeometry(cg_to_front_axle=v.cg_to_front_axle,
                                      cg_to_rear_axle=v.cg_to_rear_axle, track_front=v.track_front,
                                      track_rear=v.track_rear, yaw_inertia=v.yaw_inertia,
                                      mass_nominal=v.mass_nominal),
            accel_var=s.accel_var, gyro_var=s.gyro_var,
            config=cfg.tuning_for("lateral_force", LateralForceConfig))
        self._vx = 0.0
        self._slip = np.zeros(4)
        # static loads at the nominal mass until the first vertical-force estimate
        self._fz = np.array([v.cg_to_rear_axle, v.cg_to_rear_axle, v.cg_to_front_axle,
                             v.cg_to_front_axle]) * v.mass_nominal * G / (2 * v.wheelbase)
        self.steps = 0

    def step(self, sample: SensorSample, dt: float) -> Estimates:
        v = self.vehicle
        s = sample
        dt = min(max(float(dt), 1e-3), 0.05)
        torque = np.asarray(s.torque, float)
        omega = np.asarray(s.omega, float)
        wheel_ok = (np.asarray(s.torque_valid, bool) & np.asarray(s.omega_valid, bool)
                    & np.isfinite(torque) & np.isfinite(omega))
        accel = np.asarray(s.accel, float)
        gyro = np.asarray(s.gyro, float)
        imu_ok = bool(s.accel_valid and np.isfinite(accel).all())
        gyro_ok = bool(s.gyro_valid and np.isfinite(gyro).all())
        steer_ok = bool(s.steer_valid and math.isfinite(s.steer_wheel_angle))
        ax_m, ay_m, az_m = accel.tolist()
        p_rate, q_rate, yaw_rate = gyro.tolist()
        delta = s.steer_wheel_angle / v.steering_ratio if steer_ok else 0.0
        d_fl, d_fr = ackermann(delta, v.wheelbase, v.track_front)
        cos_d = np.array([math.cos(d_fl), math.cos(d_fr), 1.0, 1.0])

        # 1. longitudinal forces (wheel dynamics only). The observer estimates the tyre's moment
        # about the wheel centre; it becomes a force through the loaded radius at the current load
        # (last step's Fz), less the rolling-resistance moment that the wheel also feels.
        moment = self.fx.step(torque, omega, dt, valid=wheel_ok) * v.wheel_radius_loaded
        fx_valid = self.fx.valid.copy()
        all_fx_valid = bool(fx_valid.all())
        r_loaded = v.loaded_radius(self._fz)
        fx = (moment - v.rolling_resistance_coefficient * v.tyre_unloaded_radius
              * np.maximum(self._fz, 0.0) * np.tanh(omega / 2.0)) / r_loaded
        fx_used = np.where(fx_valid, fx, 0.0)
        omega_dot = np.where(wheel_ok, self.fx.wheel_acceleration(), 0.0)

        # 2. roll and pitch (1-DOF planes); their gains follow the mass estimate
        m_hat = self.mass.mass
        self.roll.gain = (m_hat - 4.0 * v.unsprung_mass) * self._roll_arm
        roll, roll_rate, roll_std = self.roll.step(ay_m, p_rate, dt, accel_ok=imu_ok, rate_ok=gyro_ok)
        fx_sum = float(np.sum(fx_used * cos_d))
        pitch, _, pitch_std = self.pitch.step(fx_sum, q_rate, dt, accel_ok=all_fx_valid,
                                              rate_ok=gyro_ok)
        angles_ok = self.roll.valid and self.pitch.valid
        # road-frame specific force: rotate the body-axis reading by roll, then pitch
        cr_, sr_ = math.cos(roll), math.sin(roll)
        cp_, sp_ = math.cos(pitch), math.sin(pitch)
        ay_road = cr_ * ay_m - sr_ * az_m
        z_tmp = sr_ * ay_m + cr_ * az_m
        ax_road = cp_ * ax_m + sp_ * z_tmp
        az_road = -sp_ * ax_m + cp_ * z_tmp

        # 5. mass (uses module 1 and the pitch angle; the supervisor uses the last velocity)
        moment_sum = float(np.sum(np.where(fx_valid, moment, 0.0) * cos_d))
        # Aerodynamic drag is the one resistance whose rise with speed the band-pass does not remove
        # at the acceleration steps; take it out of the tyres' moment (at the mean loaded radius).
        drag = 0.5 * AIR_DENSITY * v.drag_area * self._vx * abs(self._vx)
        moment_sum -= drag * (v.tyre_unloaded_radius - self.mass.mass * G / (4.0 * v.tyre_vertical_stiffness))
        self.mass.step(ax=ax_road, moment_total=moment_sum, speed=self._vx, ay=ay_road,
                       yaw_rate=yaw_rate if gyro_ok else math.inf, steer=delta,
                       max_abs_slip=max(abs(v) for v in self._slip.tolist()),
                       valid=imu_ok and angles_ok and steer_ok and all_fx_valid)
        mass = self.mass.mass

        # 3. vertical forces
        fz = self.fz.step(mass=mass, ax_road=ax_road, ay_road=ay_road, az=az_road, roll=roll,
                          roll_rate=roll_rate, pitch_accel=self.pitch.acceleration)
        fz_ok = imu_ok and angles_ok and bool(np.isfinite(fz).all())
        if fz_ok:
            self._fz = fz

        # 6. slip ratio per wheel, 7. longitudinal velocity
        slip, slip_std, slip_valid = self.slip.step(torque, omega, omega_dot, fz, ax_road,
                                                    wheel_ok & fz_ok, dt)
        vx, vx_ok, vxb, vxb_ok = self.velocity.step(omega, omega_dot, yaw_rate if gyro_ok else 0.0,
                                                    np.array([d_fl, d_fr]), slip, slip_valid,
                                                    wheel_ok, dt)
        if vx_ok:
            self._vx = vx
        self._slip = np.where(slip_valid, slip, 0.0)

        # 4. lateral forces
        fy, fy_std, fy_valid = self.lateral.step(
            ay=ay_road, yaw_rate=yaw_rate, vx=vx, delta=np.array([d_fl, d_fr, 0.0, 0.0]),
            fx=fx_used, fz=fz, mass=mass,
            valid=imu_ok and gyro_ok and steer_ok and vx_ok and fz_ok and all_fx_valid, dt=dt)

        self.steps += 1
        nan4 = np.full(4, math.nan)
        return Estimates(
            t=s.t,
            fx=np.where(fx_valid, fx, math.nan), fx_valid=fx_valid,
            fy=np.where(fy_valid, fy, math.nan), fy_valid=np.asarray(fy_valid, bool), fy_std=fy_std,
            fz=fz if fz_ok else nan4, fz_valid=np.full(4, fz_ok),
            slip=np.where(slip_valid, slip, math.nan), slip_valid=np.asarray(slip_valid, bool),
            slip_std=slip_std,
            mass=mass, mass_valid=True, mass_std=self.mass.std, mass_converged=self.mass.converged,
            vx=vx if vx_ok else math.nan, vx_valid=bool(vx_ok),
            vx_baseline=vxb if vxb_ok else math.nan, vx_baseline_valid=bool(vxb_ok),
            roll=roll if self.roll.valid else math.nan, roll_valid=self.roll.valid, roll_std=roll_std,
            pitch=pitch if self.pitch.valid else math.nan, pitch_valid=self.pitch.valid,
            pitch_std=pitch_std,
        )
