"""Run a manoeuvre: plant + driver at 1 kHz, truth and sensor readings at 100 Hz, as named columns.

Two entry points share one path: :func:`simulate` runs a manoeuvre of ``data/manoeuvres.toml``
(flat road, one friction, payload at the sprung CG, the spec's tyres and the paper's sensors), and
:func:`sim_ecu.scenarios.run_scenario` runs a :class:`sim_ecu.scenario.Scenario`; both end in
:func:`run_plant` and :func:`result_columns`.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._jit import first_call_note
from .errors import SimEcuError
from .manoeuvres import Manoeuvre
from .model.integrate import PHASE_PROFILE, SAMPLE_S, STEP_S, road_env, run
from .model.rhs import evaluate
from .model.state import N_ENV, N_INPUTS, N_OUT, N_STATES, O, S, U_IN
from .params import WHEELS, Payload, PlantParams, VehicleSpec, load_tyre, load_vehicle, plant_params
from .sensors import SensorModel, SensorNoise, measure
from .tyre.mf61 import effective_rolling_radius_r0, mf_forces


def static_corner_loads(p: PlantParams) -> np.ndarray:
    """(4,) N static tyre loads, FL FR RL RR."""
    return np.array([p.tyre.CZ * rho for rho in p.rho0])


def _zero_force_slip(fz: float, p: PlantParams, mirror: bool,
                     mu: float | None = None) -> tuple[float, float]:
    """(kappa, alpha) at which the tyre gives no force: MF's offsets (ply-steer, conicity, shifts)
    make that a small non-zero slip. Found by Newton's method on the 2x2 system."""
    mu = p.mu if mu is None else mu
    k, a = 0.0, 0.0
    h = 1e-6
    for _ in range(20):
        fx, fy = mf_forces(fz, k, a, mu, p.tyre, mirror)
        if abs(fx) < 1e-9 and abs(fy) < 1e-9:
            break
        fxk, fyk = mf_forces(fz, k + h, a, mu, p.tyre, mirror)
        fxa, fya = mf_forces(fz, k, a + h, mu, p.tyre, mirror)
        jac = np.array([[(fxk - fx) / h, (fxa - fx) / h], [(fyk - fy) / h, (fya - fy) / h]])
        dk, da = np.linalg.solve(jac, [-fx, -fy])
        k, a = k + dk, a + da
    return k, a


def initial_state(p: PlantParams, speed: float = 0.0,
                  mu_wheels: tuple[float, float, float, float] | None = None) -> np.ndarray:
    """Static equilibrium on flat ground, rolling straight at ``speed`` m/s (0 = standing).

    ``mu_wheels``: road friction under each wheel at the start (default ``p.mu`` everywhere).
    """
    x = np.zeros(N_STATES)
    x[S.U] = speed
    loads = static_corner_loads(p)
    for i in range(4):
        mu = None if mu_wheels is None else mu_wheels[i]
        kappa, alpha = _zero_force_slip(loads[i], p, mirror=(i % 2 == 1), mu=mu)
        x[S.UX_FL + i] = kappa * p.tyre.SIGMA_KAPPA
        x[S.UY_FL + i] = alpha * p.tyre.SIGMA_ALPHA   # alpha here is MF's tan(alpha)
        r_eff = effective_rolling_radius_r0(loads[i], speed / p.r0[i], p.r0[i], p.tyre)
        x[S.OM_FL + i] = speed * (1.0 + kappa) / r_eff
    return x


@dataclass(frozen=True)
class SimResult:
    """One manoeuvre's samples: ``columns`` maps a CSV column name to an (n,) array."""

    manoeuvre: str
    seed: int
    columns: dict[str, np.ndarray]

    @property
    def n(self) -> int:
        return len(self.columns["t"])

    def write_csv(self, path: Path | str) -> None:
        path = Path(path)
        if path.parent and not path.parent.exists():
            raise SimEcuError(f"cannot write {path}: directory {path.parent} does not exist")
        names = list(self.columns)
        data = np.column_stack([self.columns[n] for n in names])
        try:
            with open(path, "w", newline="") as fh:
                writer = csv.writer(fh)
                writer.writerow(names)
                for row in data:
                    writer.writerow([f"{v:.9g}" for v in row])
        except OSError as exc:
            raise SimEcuError(f"cannot write {path}: {exc.strerror}") from None


def build_params(m: Manoeuvre, spec: VehicleSpec | None = None) -> PlantParams:
    spec = spec or load_vehicle()
    tyre = load_tyre(wheel_spin_inertia=spec.wheel_spin_inertia)
    return plant_params(spec, tyre, mu=m.mu, payload=Payload(mass=m.payload_kg))


@dataclass(frozen=True)
class PlantRun:
    """The plant's raw arrays at the 100 Hz samples (see :func:`sim_ecu.model.integrate.run`)."""

    states: np.ndarray       # (n, N_STATES)
    inputs: np.ndarray       # (n, N_INPUTS) applied torques and steering-wheel angle
    outputs: np.ndarray      # (n, N_OUT) truth outputs
    derivatives: np.ndarray  # (n, N_STATES)
    road: np.ndarray         # (n, 6) mu FL FR RL RR, grade rad, bank rad
    demand: np.ndarray       # (n, 4) N m, torque demand before the slip limiter
    limited: np.ndarray      # (n, 4) 1.0 when the slip limiter acted in the sample's interval


def flat_road(mu: float) -> tuple[np.ndarray, bool, np.ndarray]:
    """(mu table, by time, slope table) of a flat road of one friction."""
    return np.array([[0.0, mu, mu]]), False, np.zeros((1, 3))


def run_plant(p: PlantParams, *, name: str, duration: float, speed_table: np.ndarray,
              phases: np.ndarray, steer_table: np.ndarray, mu_table: np.ndarray,
              mu_by_time: bool, slope_table: np.ndarray, path: np.ndarray | None = None,
              path_cfg: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> PlantRun:
    """Integrate one run of ``duration`` s from standstill; raise SimEcuError if it diverges.
    ``path`` (n, 2) ground X, Y and ``path_cfg`` switch on the path follower (see
    :func:`sim_ecu.model.integrate.path_steering`)."""
    n = int(round(duration / SAMPLE_S)) + 1
    steps = int(round(SAMPLE_S / STEP_S))
    r_nominal = p.tyre.R0 - 0.5 * (p.rho0_f + p.rho0_r)   # static loaded radius (spec tyre)
    r_wheel = np.array([r0 - 0.5 * (p.rho0_f + p.rho0_r) for r0 in p.r0])  # tyres fitted
    env = np.empty(N_ENV)
    road0 = np.empty(6)
    road_env(0.0, np.zeros(N_STATES), p, mu_table, mu_by_time, slope_table, env, road0)
    mu0 = tuple(float(v) for v in road0[:4])
    x0 = initial_state(p) if all(v == p.mu for v in mu0) else initial_state(p, mu_wheels=mu0)
    # the first call in a process compiles the kernels (or loads numba's cache): say so on a
    # terminal, it can take a minute on a loaded machine
    with first_call_note(run, "the plant's kernels"):
        xs, us, outs, xds, road, demand, limited, n_valid = _run(
            x0, p, n, steps, path, path_cfg, speed_table, phases, steer_table, mu_table,
            mu_by_time, slope_table, r_nominal, r_wheel)
    if n_valid < n or not np.all(np.isfinite(outs)):
        t_bad = n_valid * SAMPLE_S
        raise SimEcuError(f"manoeuvre {name}: the plant diverged at t = {t_bad:.2f} s")
    return PlantRun(xs, us, outs, xds, road, demand, limited)


def _run(x0, p, n, steps, path, path_cfg, speed_table, phases, steer_table, mu_table, mu_by_time,
         slope_table, r_nominal, r_wheel):
    """The compiled integrator over one run, its arguments in the layouts it was compiled for."""
    return run(
        x0, p, n, steps, STEP_S, np.ascontiguousarray(speed_table, dtype=float),
        np.ascontiguousarray(phases, dtype=float),
        np.ascontiguousarray(steer_table, dtype=float).reshape(-1, 5),
        np.zeros((0, 2)) if path is None else np.ascontiguousarray(path, dtype=float).reshape(-1, 2),
        np.array(path_cfg, dtype=float), np.ascontiguousarray(mu_table, dtype=float), bool(mu_by_time),
        np.ascontiguousarray(slope_table, dtype=float), r_nominal, r_wheel)


def manoeuvre_phases(m: Manoeuvre) -> np.ndarray:
    """A TOML manoeuvre's driver: follow its speed profile throughout, with its torque split."""
    return np.array([[0.0, PHASE_PROFILE, 0.0, m.drive_front_share, m.brake_front_share]])


def integrate(m: Manoeuvre, p: PlantParams):
    """Raw arrays (states, inputs, outputs, derivatives) at the 100 Hz samples."""
    mu_table, by_time, slope = flat_road(p.mu)
    r = run_plant(p, name=m.name, duration=m.duration, speed_table=m.speed_table,
                  phases=manoeuvre_phases(m), steer_table=m.steer_table, mu_table=mu_table,
                  mu_by_time=by_time, slope_table=slope)
    return r.states, r.inputs, r.outputs, r.derivatives


def result_columns(p: PlantParams, r: PlantRun, *, seed: int,
                   sensors: SensorModel) -> dict[str, np.ndarray]:
    """The named 100 Hz columns of a run: truth, sensor readings (``*_m``) and the run's road and
    slip-limiter activity. See docs/plant.md ("Scenario vocabulary") for the new ones."""
    xs, us, outs = r.states, r.inputs, r.outputs
    n = xs.shape[0]
    t = np.arange(n) * SAMPLE_S
    omega = xs[:, S.OM_FL:S.OM_FL + 4]
    torque = us[:, U_IN.T_FL:U_IN.T_FL + 4]
    rates = outs[:, [O.P, O.Q, O.RB]]
    sf = outs[:, [O.AX, O.AY, O.AZ]]
    meas = measure(rates, sf, omega, torque, us[:, U_IN.DELTA_SW], seed=seed, model=sensors, t=t)

    cols: dict[str, np.ndarray] = {"t": t}
    for name, idx in (("X", S.X), ("Y", S.Y), ("u", S.U), ("v", S.V), ("w", S.W)):
        cols[name] = xs[:, idx]
    cols["p"], cols["q"], cols["r"] = outs[:, O.P], outs[:, O.Q], outs[:, O.RB]
    cols["phi"], cols["theta"], cols["psi"] = xs[:, S.PHI], xs[:, S.THETA], xs[:, S.PSI]
    cols["delta_sw"] = us[:, U_IN.DELTA_SW]
    cols["delta_FL"], cols["delta_FR"] = outs[:, O.DELTA_FL], outs[:, O.DELTA_FR]
    for k, w in enumerate(WHEELS):
        cols[f"T_{w}"] = torque[:, k]
    for k, w in enumerate(WHEELS):
        cols[f"omega_{w}"] = omega[:, k]
    for label, base in (("Fx", O.FX_FL), ("Fy", O.FY_FL), ("Fz", O.FZ_FL),
                        ("kappa", O.KAPPA_FL), ("alpha", O.ALPHA_FL), ("Re", O.RE_FL)):
        for k, w in enumerate(WHEELS):
            cols[f"{label}_{w}"] = outs[:, base + k]
    cols["ax"], cols["ay"], cols["az"] = sf[:, 0], sf[:, 1], sf[:, 2]
    cols["ax_m"], cols["ay_m"], cols["az_m"] = meas.accel[:, 0], meas.accel[:, 1], meas.accel[:, 2]
    cols["wx_m"], cols["wy_m"], cols["wz_m"] = meas.gyro[:, 0], meas.gyro[:, 1], meas.gyro[:, 2]
    for k, w in enumerate(WHEELS):
        cols[f"omega_m_{w}"] = meas.wheel_speed[:, k]
    for k, w in enumerate(WHEELS):
        cols[f"T_m_{w}"] = meas.torque[:, k]
    cols["delta_sw_m"] = meas.steer_wheel_angle
    cols["mass"] = np.full(n, p.mass)
    mu = r.road[:, :4]
    uniform = np.all(mu == mu[:, :1], axis=1)
    cols["mu"] = np.where(uniform, mu[:, 0], mu.mean(axis=1))
    # Added by the scenario vocabulary (after the original columns, which keep their order).
    for k, w in enumerate(WHEELS):
        cols[f"mu_{w}"] = mu[:, k].copy()
    cols["grade"], cols["bank"] = r.road[:, 4].copy(), r.road[:, 5].copy()
    for k, w in enumerate(WHEELS):
        cols[f"T_demand_{w}"] = r.demand[:, k].copy()
    for k, w in enumerate(WHEELS):
        cols[f"slip_limited_{w}"] = r.limited[:, k].copy()
    return cols


def simulate(m: Manoeuvre, *, seed: int = 0, noise: SensorNoise = SensorNoise(),
             spec: VehicleSpec | None = None) -> SimResult:
    p = build_params(m, spec)
    mu_table, by_time, slope = flat_road(p.mu)
    r = run_plant(p, name=m.name, duration=m.duration, speed_table=m.speed_table,
                  phases=manoeuvre_phases(m), steer_table=m.steer_table, mu_table=mu_table,
                  mu_by_time=by_time, slope_table=slope)
    cols = result_columns(p, r, seed=seed, sensors=SensorModel(noise=noise))
    return SimResult(manoeuvre=m.name, seed=seed, columns=cols)


def derivative(x: np.ndarray, u: np.ndarray, p: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """dx/dt and the truth outputs at one point (a convenience for tests and tools)."""
    xdot = np.empty(N_STATES)
    out = np.empty(N_OUT)
    evaluate(np.asarray(x, float), np.asarray(u, float).reshape(N_INPUTS), p, xdot, out)
    return xdot, out
