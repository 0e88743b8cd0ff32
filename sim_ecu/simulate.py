"""Run a manoeuvre: plant + driver at 1 kHz, truth and sensor readings at 100 Hz, as named columns."""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import SimEcuError
from .manoeuvres import Manoeuvre
from .model.integrate import SAMPLE_S, STEP_S, run
from .model.rhs import evaluate
from .model.state import N_INPUTS, N_OUT, N_STATES, O, S, U_IN
from .params import WHEELS, Payload, PlantParams, VehicleSpec, load_tyre, load_vehicle, plant_params
from .sensors import SensorNoise, measure
from .tyre.mf61 import effective_rolling_radius, mf_forces


def static_corner_loads(p: PlantParams) -> np.ndarray:
    """(4,) N static tyre loads, FL FR RL RR."""
    front = p.tyre.CZ * p.rho0_f
    rear = p.tyre.CZ * p.rho0_r
    return np.array([front, front, rear, rear])


def _zero_force_slip(fz: float, p: PlantParams, mirror: bool) -> tuple[float, float]:
    """(kappa, alpha) at which the tyre gives no force: MF's offsets (ply-steer, conicity, shifts)
    make that a small non-zero slip. Found by Newton's method on the 2x2 system."""
    k, a = 0.0, 0.0
    h = 1e-6
    for _ in range(20):
        fx, fy = mf_forces(fz, k, a, p.mu, p.tyre, mirror)
        if abs(fx) < 1e-9 and abs(fy) < 1e-9:
            break
        fxk, fyk = mf_forces(fz, k + h, a, p.mu, p.tyre, mirror)
        fxa, fya = mf_forces(fz, k, a + h, p.mu, p.tyre, mirror)
        jac = np.array([[(fxk - fx) / h, (fxa - fx) / h], [(fyk - fy) / h, (fya - fy) / h]])
        dk, da = np.linalg.solve(jac, [-fx, -fy])
        k, a = k + dk, a + da
    return k, a


def initial_state(p: PlantParams, speed: float = 0.0) -> np.ndarray:
    """Static equilibrium on flat ground, rolling straight at ``speed`` m/s (0 = standing)."""
    x = np.zeros(N_STATES)
    x[S.U] = speed
    loads = static_corner_loads(p)
    for i in range(4):
        kappa, alpha = _zero_force_slip(loads[i], p, mirror=(i % 2 == 1))
        x[S.UX_FL + i] = kappa * p.tyre.SIGMA_KAPPA
        x[S.UY_FL + i] = alpha * p.tyre.SIGMA_ALPHA   # alpha here is MF's tan(alpha)
        r_eff = effective_rolling_radius(loads[i], speed / p.tyre.R0, p.tyre)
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


def integrate(m: Manoeuvre, p: PlantParams):
    """Raw arrays (states, inputs, outputs, derivatives) at the 100 Hz samples."""
    n = int(round(m.duration / SAMPLE_S)) + 1
    steps = int(round(SAMPLE_S / STEP_S))
    r_nominal = p.tyre.R0 - 0.5 * (p.rho0_f + p.rho0_r)   # static loaded radius
    xs, us, outs, xds, n_valid = run(initial_state(p), p, n, steps, STEP_S, m.speed_table,
                                     m.steer_table, r_nominal, m.drive_front_share,
                                     m.brake_front_share)
    if n_valid < n or not np.all(np.isfinite(outs)):
        t_bad = n_valid * SAMPLE_S
        raise SimEcuError(f"manoeuvre {m.name}: the plant diverged at t = {t_bad:.2f} s")
    return xs, us, outs, xds


def simulate(m: Manoeuvre, *, seed: int = 0, noise: SensorNoise = SensorNoise(),
             spec: VehicleSpec | None = None) -> SimResult:
    p = build_params(m, spec)
    xs, us, outs, _ = integrate(m, p)
    n = xs.shape[0]
    t = np.arange(n) * SAMPLE_S
    omega = xs[:, S.OM_FL:S.OM_FL + 4]
    torque = us[:, U_IN.T_FL:U_IN.T_FL + 4]
    rates = outs[:, [O.P, O.Q, O.RB]]
    sf = outs[:, [O.AX, O.AY, O.AZ]]
    meas = measure(rates, sf, omega, torque, us[:, U_IN.DELTA_SW], seed=seed, noise=noise)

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
    cols["mu"] = np.full(n, p.mu)
    return SimResult(manoeuvre=m.name, seed=seed, columns=cols)


def derivative(x: np.ndarray, u: np.ndarray, p: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """dx/dt and the truth outputs at one point (a convenience for tests and tools)."""
    xdot = np.empty(N_STATES)
    out = np.empty(N_OUT)
    evaluate(np.asarray(x, float), np.asarray(u, float).reshape(N_INPUTS), p, xdot, out)
    return xdot, out
