"""The estimation strategy of the paper's Figure 1: every module, wired in its hierarchy.

    T, w ---------> [1 longitudinal force] --Fx, dw/dt---------------------------------+
    a_y, w_x -----> [2 roll]   --phi----+                                              |
    a_x, w_y -----> [2 pitch]  --theta--+--> [3 vertical force] --Fz--+--> [6 slip] --lambda--> [7 V_x]
    a_x, sum Fx --> [5 mass] --m-------+                              +--> [4 lateral force] --Fy
    delta, w_z ---------------------------------------------------------------^

Each module sees only bus-level inputs and the outputs of modules above it. One ``step`` per
sensor sample; ``dt`` comes from the sample times (the caller clamps it). This is the glue: the
boxes are the modules, what passes between them is named (`vehcan.estimators.values`).
"""
from __future__ import annotations

import math

from ..config import EstimatorConfig, load_config
from .geometry import RoadWheels
from .learned import LearnedState
from .brake_gain import FrictionBrakes
from .drivetrain import PairSpin
from .friction import FrictionEstimator
from .imu_bias import ImuBias
from .lateral_force import LateralForceEstimator
from .longitudinal_force import LongitudinalForceObserver, TyreForceAtLoad
from .mass import MassEstimator
from .plausibility import InputPlausibility
from .publication import Publication
from .roll_pitch import BodyPlanes
from .sensor_noise import SensorNoise
from .slip import SlipEstimator
from .supervisor import PhysicsSupervisor
from .tuning import TUNING_SECTIONS
from .types import Estimates, SensorSample
from .values import (NAN4, NOTHING_ROW, VALUE_FIELDS, ChainStep, LateralInputs, complete,
                     estimates, sample_row)
from .velocity import VelocityEstimator
from .velocity_aided import AidedVelocityEstimator
from .vertical_force import VerticalForceEstimator
from .warmup import Warmup

__all__ = ["Strategy", "TUNING_SECTIONS", "VALUE_FIELDS", "GAP_S", "sample_row"]

G = 9.81
AIR_DENSITY = 1.2   # kg/m^3, ISO standard atmosphere near sea level
PERIOD_S = 0.01     # s, the sample period
GAP_S = 0.055       # s: a longer step means more than four samples never arrived (silent bus)


class Strategy(LearnedState):
    """All modules of Figure 1 for one vehicle. Usable as soon as constructed."""

    def __init__(self, config: EstimatorConfig | None = None, *, sample_rate_hz: float = 100.0) -> None:
        cfg = self.config = config or load_config()
        v, s = cfg.vehicle, cfg.sensors
        self.vehicle = v
        tuning = lambda name: cfg.tuning_for(name, TUNING_SECTIONS[name])  # noqa: E731
        fx_cfg, mass_cfg = tuning("longitudinal_force"), tuning("mass")
        self.absent = cfg.absent_inputs     # lacking by design (`vehcan.inputs`: a_z, p, q modelled)
        self.brakes = FrictionBrakes.for_vehicle(     # brakes known as a pressure: `brake_gain`
            v, s, cfg.drivetrain_config, air_density=AIR_DENSITY, gravity=G, config=tuning("brake_gain"))
        self.plausibility = InputPlausibility.for_vehicle(
            v, max_mass=v.mass_nominal + mass_cfg.max_extra, gravity=G, config=tuning("plausibility"),
            absent=self.absent)
        #: the input groups found implausible in the last sample (`implausible_groups`)
        self.implausible: frozenset[str] = frozenset()
        self.fx, self.tyre = LongitudinalForceObserver.for_vehicle(v, s, fx_cfg), TyreForceAtLoad.for_vehicle(v)
        self.body = BodyPlanes(v, accel_var=s.accel_var, gyro_var=s.gyro_var, torque_var=s.torque_var,
                               config=tuning("roll_pitch"), absent=self.absent, gravity=G)
        self.roll, self.pitch = self.body.roll, self.body.pitch
        tol = cfg.tolerance_config
        self.mass = MassEstimator.for_vehicle(v, s, fs=sample_rate_hz, force_observer=fx_cfg,
                                              air_density=AIR_DENSITY, gravity=G, config=mass_cfg,
                                              radius_tolerance=tol.rolling_radius, check=tuning("mass_check"))
        self.fz, self.slip = VerticalForceEstimator(v), SlipEstimator.for_vehicle(v, s, tuning("slip"))
        self.velocity = VelocityEstimator.for_vehicle(v, s, tuning("velocity"))
        self.velocity_aided = AidedVelocityEstimator.for_vehicle(   # 7b. the published V_x
            v, s, tuning("velocity_aided"), radius_tolerance=tol.rolling_radius)
        self.lateral = LateralForceEstimator.for_vehicle(v, s, tuning("lateral_force"))
        self.out = Publication(v, s, tol, fx_cfg, self.mass, self.velocity_aided, self.slip, sample_rate_hz)
        self.supervisor = PhysicsSupervisor(0.5 * AIR_DENSITY * v.drag_area, tuning("supervisor"))  # forces/body
        self.friction = FrictionEstimator.for_vehicle(v, tuning("friction"), gyro_var=s.gyro_var)  # mu
        # the IMU's noise variances, learnt (`sensor_noise`); what the filters were last given
        self.noise = SensorNoise(accel_var=s.accel_var, gyro_var=s.gyro_var, period=PERIOD_S,
                                 config=tuning("sensor_noise"))
        self._noise_used = (s.accel_var, s.accel_var, s.gyro_var, s.gyro_var, s.gyro_var)
        # the IMU's offsets, learnt where observable (`imu_bias`), taken off its readings
        self.bias = ImuBias.for_vehicle(v, s, gravity=G, period=PERIOD_S, config=tuning("imu_bias"),
                                        absent=self.absent)
        # the lateral UKF's R (a_y, yaw rate): the chain decides, each partial step carries it
        self._lateral_noise = self._leaf_noise = (s.accel_var, s.gyro_var)
        self.steering, self.steps = RoadWheels.for_vehicle(v), 0
        self._vx, self._slip = 0.0, (0.0,) * 4     # the best V_x (valid or not); slips (inf: invalid)
        # the slip the mass supervisor gates on (an axle motor's pair against each other)
        self.pair_spin = PairSpin.for_vehicle(v, cfg.drivetrain_config)
        self._fz = self.fz.static_loads(v.mass_nominal)    # until the first estimate
        self._warm_fy, self._warm_fx, self._warm_slip = Warmup(), [Warmup() for _ in range(4)], [Warmup() for _ in range(4)]

    def step(self, sample: SensorSample, dt: float) -> Estimates:
        """One sensor sample; ``dt`` s since the previous one. A gap over ``GAP_S`` (a silent bus)
        is first stepped over as one sample with every input missing: each module restarts from
        fresh data as after a lost input (its outputs wait out their warm-up)."""
        return estimates(self.step_values(sample, dt))

    def step_values(self, sample: SensorSample, dt: float) -> tuple:
        """`step`, its outputs as one flat tuple of Python floats and bools in the order of
        `VALUE_FIELDS` (no arrays: what a throughput job such as replay's CSV writer wants)."""
        if dt > GAP_S:
            self.leaf_values(self._chain(*NOTHING_ROW, GAP_S))
            dt = PERIOD_S
        return self.leaf_values(self._chain(*sample_row(sample), dt))

    # -- the step in two parts: the chain, and the leaf of the hierarchy ---------------------------
    # The lateral-force module (4) is the one leaf of Figure 1: nothing else reads its outputs, in
    # this step or later. So a throughput job can run it one stage behind the rest, in another
    # process (`vehcan.replay`): ``chain_values`` on one core, ``leaf_values`` on the other, in the
    # same order, gives what ``step_values`` gives (tested).
    def chain_values(self, row: tuple, dt: float) -> list[ChainStep]:
        """Every module but the leaf, for one `sample_row`; returns the partial steps (two after a
        silent bus, see ``step``) that ``leaf_values`` completes, oldest first."""
        if dt > GAP_S:
            return [self._chain(*NOTHING_ROW, GAP_S), self._chain(*row, PERIOD_S)]
        return [self._chain(*row, dt)]

    def leaf_values(self, partial: ChainStep) -> tuple:
        """The lateral-force module on one partial step of ``chain_values`` (on this or another
        Strategy of the same configuration, fed every partial in order): the `step_values` tuple."""
        if partial.noise != self._leaf_noise:
            self._leaf_noise = partial.noise
            self.lateral.set_noise(accel_var=partial.noise[0], gyro_var=partial.noise[1])
        fy, fy_own, fy_valid = self.lateral.step_values(*partial.lateral)
        std, fy_ok = self.out.fy(fy, fy_own, partial.fy_budget,
                                 self._warm_fy(fy_valid) and partial.mass_valid)
        return complete(partial, fy if fy_ok else NAN4, fy_ok, std)

    def _chain(self, t: float, torque, omega, steer_wheel_angle: float, accel, gyro, torque_valid,
               omega_valid, steer_valid: bool, accel_valid: bool, gyro_valid: bool, brake,
               imu_fresh, dt: float) -> ChainStep:
        # Per-wheel quantities are tuples of four Python floats end to end (numpy's per-call cost
        # dominates at this size; the modules' ``step_values`` take and return them). What is used
        # when an input is missing follows vehcan.degradation.TABLE (the tests hold them together).
        dt = min(max(float(dt), 1e-3), 0.05)
        if self.brakes:
            torque = self.brakes.corrected(torque, brake)
        # 0. plausibility: an implausible reading is treated as a lost one from here on
        torque_ok, omega_ok, steer_ok, imu_ok, gyro_ok, speeds_ok, self.implausible, accel, gyro = \
            self.plausibility.screen(torque, omega, steer_wheel_angle, accel, gyro, torque_valid,
                                     omega_valid, steer_valid, accel_valid, gyro_valid, dt)
        self.noise.step(accel, imu_ok, gyro, gyro_ok, dt, imu_fresh)
        # the learnt IMU noise, once moved, to its filters; the leaf's goes with the partial step
        if self.steps % 10 == 0 and (new := self.noise.pass_on(
                self._noise_used, self.body, self.friction, self.mass, self.velocity_aided)):
            self._noise_used, self._lateral_noise = new, (new[1], new[4])
        (accel, gyro), raw_gyro = self.bias.correct(accel, gyro), gyro
        yaw_rate = gyro[2]
        wheel_ok = tuple(a and b for a, b in zip(torque_ok, omega_ok))
        delta, d_fl, d_fr = self.steering.angles(steer_wheel_angle, steer_ok)
        c_fl, c_fr, r_z = math.cos(d_fl), math.cos(d_fr), yaw_rate if gyro_ok else 0.0
        heading = (d_fl, d_fr) if steer_ok else (math.nan, math.nan)   # for mu: unknown if lost

        # 1. longitudinal forces (wheel dynamics only): the tyre moment, at the last step's load
        moment = self.tyre.moments(self.fx.step_values(torque, omega, dt, wheel_ok))
        fx_valid = self.fx.valid_values
        all_fx_valid, fz_prev = all(fx_valid), tuple(max(f, 0.0) for f in self._fz)
        fx = self.tyre.forces(moment, fz_prev, omega)
        fx_used = tuple(f if ok else 0.0 for f, ok in zip(fx, fx_valid))
        omega_dot = tuple(a if ok else 0.0
                          for a, ok in zip(self.fx.wheel_acceleration_list(), wheel_ok))

        # 2. roll and pitch (their gains follow the mass estimate), the road-frame specific force
        fx_sum = 0.0 + fx_used[0] * c_fl + fx_used[1] * c_fr + fx_used[2] + fx_used[3]
        body = self.body.step(self.mass.mass, accel, gyro, imu_ok, gyro_ok, fx_sum, all_fx_valid, dt)
        angles_ok = body.roll_valid and body.pitch_valid
        self.bias.step(raw_gyro, gyro_ok, body.roll, body.pitch, body.az_road, imu_ok, omega,
                       omega_ok, fx, fx_valid, fz_prev, body.ay_road, self._vx, dt)

        # 5. mass (module 1, the pitch, the last V_x; an input missing: held), on agreeing forces
        agree = speeds_ok and not self.mass.check.disagreeing and self.supervisor.forces_agree(
            fx_used, fx_valid, (c_fl, c_fr), self.mass.mass, self.mass.std, body.ax_road, body.ay_road, self._vx,
            imu_ok and angles_ok)
        mass = self.mass.step(ax=body.ax_road,
                              moments=tuple(m * c if ok else 0.0 for m, c, ok in
                                            zip(moment, (c_fl, c_fr, 1.0, 1.0), fx_valid)),
                              loads=fz_prev, speed=self._vx, ay=body.ay_road,
                              yaw_rate=yaw_rate if gyro_ok else math.inf, steer=delta,
                              max_abs_slip=self.pair_spin.max_abs_slip(
                                  self._slip, omega, omega_ok, yaw_rate if gyro_ok else math.inf,
                                  self._vx),
                              valid=imu_ok and angles_ok and steer_ok and all_fx_valid and speeds_ok
                              and not (self.brakes and self.brakes.braking(brake))
                              and agree and not self.velocity_aided.peak)   # no tyre at its limit
        if self.brakes:
            self.brakes.learn(fx, (c_fl, c_fr), brake, self.mass, body, self._vx,
                              imu_ok and angles_ok and all_fx_valid and speeds_ok and agree)

        # 3. vertical forces
        fz = self.fz.step_values(mass=mass, ax_road=body.ax_road, ay_road=body.ay_road,
                                 az=body.az_road, roll=body.roll, roll_rate=body.roll_rate,
                                 pitch_accel=body.pitch_accel)
        if fz_ok := imu_ok and angles_ok and all(math.isfinite(f) for f in fz):
            self._fz = fz
        # the published 1-sigmas: the modules' own and what the spec sheet may get wrong
        loads = self.out.loads(mass, body, fz, fz_ok, self._noise_used[0])
        fx_std, fx_out = self.out.fx(fx, tuple(w(ok and agree) for w, ok in zip(self._warm_fx, fx_valid)),
                                     mass, torque=torque, omega_dot=omega_dot, fz=fz_prev,
                                     brake=brake, brakes=self.brakes, dt=dt)

        # 6. slip, 7. V_x (without steering from the rear wheels; none that contradict a_x)
        w_t = tuple(omega)
        slip, slip_std, slip_valid = self.slip.step_values(
            tuple(torque), w_t, omega_dot, fz, body.ax_road,
            tuple(ok and fz_ok and speeds_ok for ok in wheel_ok), dt, self.friction.road())
        slip_valid = tuple(warm(ok) for warm, ok in zip(self._warm_slip, slip_valid))
        bound, _ = self.slip.published(slip, slip_std, slip_valid)   # on a wet road at worst
        speed_wheels = tuple(ok and speeds_ok and (steer_ok or i >= 2) for i, ok in enumerate(omega_ok))
        vx, vx_ok, vxb, vxb_ok = self.velocity.step_values(
            w_t, omega_dot, r_z, (float(d_fl), float(d_fr)), slip, slip_valid, speed_wheels, dt)
        # 7b. published V_x: the wheel-based one aided by a_x,road (through all-wheel slip)
        vx, vx_ok = self.velocity_aided.step(
            w_t, omega_dot, wheel_ok, speed_wheels, slip, bound, slip_valid, fx, fx_valid,
            self._fz, r_z, body.ay_road, (c_fl, c_fr), body.ax_road, imu_ok, body.pitch_std, vx,
            vx_ok, dt)
        self._vx = vx if math.isfinite(vx) else self._vx   # while invalid: dead-reckoned, not stale
        self.friction.step(w_t, fx, fx_valid, self._fz, vx, self.velocity_aided.std, vx_ok, r_z
                           if gyro_ok else math.nan, heading, body.ay_road, (mass, self.mass.std), dt)
        self._slip = tuple(s if ok else math.inf for s, ok in zip(slip, slip_valid))

        self.steps, nan = self.steps + 1, math.nan
        vx_std, vx_ok, slip_std, slip_valid = self.out.speed_and_slip(
            vx, vx_ok, slip, slip_std, slip_valid, w_t, r_z, (c_fl, c_fr), self._noise_used[4])
        return ChainStep(
            # 4. lateral forces: the leaf (``leaf_values``), on these inputs
            lateral=LateralInputs(float(body.ay_road), float(yaw_rate), float(vx),
                                  (d_fl, d_fr, 0.0, 0.0), fx_used, fz, float(mass),
                                  imu_ok and gyro_ok and steer_ok and vx_ok and fz_ok
                                  and all_fx_valid, dt, self.friction.known()),
            t=t, fx=tuple(f if ok else nan for f, ok in zip(fx, fx_out)),
            fz=tuple(f if ok else nan for f, ok in zip(fz, loads.fz_valid)),
            slip=tuple(s if ok else nan for s, ok in zip(slip, slip_valid)),
            mass=mass, vx=vx if vx_ok else nan, vx_baseline=vxb if vxb_ok else nan,
            roll=body.roll if body.roll_valid else nan,
            pitch=body.pitch if body.pitch_valid else nan,
            fx_valid=fx_out, fz_valid=loads.fz_valid, slip_valid=slip_valid,
            # the mass is learnt, not measured: a lost input holds it, valid (`publication`)
            mass_valid=loads.mass_valid, vx_valid=bool(vx_ok),
            vx_baseline_valid=bool(vxb_ok), roll_valid=body.roll_valid,
            pitch_valid=body.pitch_valid, fx_std=fx_std, fz_std=loads.fz_std, slip_std=slip_std,
            mass_std=loads.mass_std, vx_std=vx_std, roll_std=loads.roll_std,
            pitch_std=body.pitch_sigma, mass_converged=loads.mass_converged,
            friction=self.friction.published(), noise=self._lateral_noise, fy_budget=loads.lateral)
