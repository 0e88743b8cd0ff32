"""Offline closed-loop validation (test bench): plant -> sensor models -> vehcan strategy, scored
with the paper's NRMS (eq. 13) against the plant's truth.

This is test-bench code: it runs vehcan as the device under test. The plant itself never imports
vehcan.
"""
from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import SimEcuError
from .manoeuvres import PAPER_MANOEUVRES, get_manoeuvre
from .params import WHEELS
from .sensors import SensorNoise
from .simulate import SimResult, simulate

#: The paper's Tables 2-4: NRMS in percent and the mass percentage error.
PAPER_TABLES = {
    "slalom-dry": {"Fx": (4.29, 4.17, 5.2, 4.19), "Fy": (12.55, 11.15, 6.66, 7.27),
                   "Fz": (5.9, 6.22, 7.45, 7.33), "Vx": 2.69, "mass": 0.13,
                   "max": {"Fx": (1791, 1794, 1985, 1953), "Fy": (6727, 6993, 5979, 6018),
                           "Fz": (9693, 9621, 8218, 8336), "Vx": 15.77}},
    "slalom-wet": {"Fx": (4.07, 4.24, 2.09, 2.15), "Fy": (13.08, 13.43, 12.13, 13.63),
                   "Fz": (4.01, 4.16, 7.02, 6.7), "Vx": 2.73, "mass": 1.49,
                   "max": {"Fx": (1973, 1973, 2034, 2034), "Fy": (4079, 4011, 3083, 3065),
                           "Fz": (8989, 8883, 6999, 7080), "Vx": 17.83}},
    "dlc-dry": {"Fx": (3.87, 3.81, 2.14, 2.09), "Fy": (10.83, 11.96, 9.11, 6.91),
                "Fz": (4.72, 5.1, 6.22, 6.76), "Vx": 2.12, "mass": 0.1335,
                "max": {"Fx": (1728, 1738, 1683, 1683), "Fy": (5229, 5331, 4756, 4506),
                        "Fz": (8955, 8740, 7167, 6926), "Vx": 15.47}},
}


def nrms_percent(actual: np.ndarray, estimate: np.ndarray) -> float:
    """Paper eq. 13 in percent. A missing (NaN) estimate counts as 0, i.e. its full error."""
    est = np.where(np.isfinite(estimate), estimate, 0.0)
    return float(100.0 * np.sqrt(np.mean((actual - est) ** 2)) / np.max(np.abs(actual)))


@dataclass
class Trace:
    """The strategy's outputs over one run, (n,) or (n, 4) arrays."""

    t: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    fz: np.ndarray
    slip: np.ndarray
    mass: np.ndarray
    vx: np.ndarray
    vx_baseline: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray


#: sensor sets the strategy can be validated with: channel name -> (array, column) blanked
SENSOR_SETS = {"full": (), "production": ("accel_z", "roll_rate", "pitch_rate")}
_CHANNEL = {"accel_z": ("accel", 2), "roll_rate": ("gyro", 0), "pitch_rate": ("gyro", 1)}


def sensor_samples(result: SimResult, absent: tuple[str, ...] = (), torque=None):
    """The run's sensor readings as the strategy's input, one `SensorSample` per 100 Hz sample
    (every signal valid), in order; the channels in ``absent`` (names of `SENSOR_SETS`) are NaN:
    the car has no such sensor, and the strategy is told so. ``torque`` ((n, 4) values, (n, 4)
    flags): the wheel torques as the car's drivetrain gives them (`drivetrain_torques`)."""
    from vehcan.estimators.types import SensorSample

    c = result.columns
    torque_valid = brake = None
    if torque is not None:
        torque, torque_valid, brake = torque
    else:
        torque = np.column_stack([c[f"T_m_{w}"] for w in WHEELS])
    omega = np.column_stack([c[f"omega_m_{w}"] for w in WHEELS])
    accel = np.column_stack([c["ax_m"], c["ay_m"], c["az_m"]])
    gyro = np.column_stack([c["wx_m"], c["wy_m"], c["wz_m"]])
    for name in absent:
        array, column = _CHANNEL[name]
        (accel if array == "accel" else gyro)[:, column] = np.nan
    t, steer = c["t"], c["delta_sw_m"]
    for k in range(result.n):
        if torque_valid is None:
            yield SensorSample(t=float(t[k]), torque=torque[k], omega=omega[k],
                               steer_wheel_angle=float(steer[k]), accel=accel[k], gyro=gyro[k])
        else:
            yield SensorSample(t=float(t[k]), torque=torque[k], omega=omega[k],
                               steer_wheel_angle=float(steer[k]), accel=accel[k], gyro=gyro[k],
                               torque_valid=torque_valid[k], brake_torque=brake[k])


def drivetrain_torques(result: SimResult, drivetrain, *, seed: int, torque_std: float = 0.0):
    """The run's wheel torques as a car of ``drivetrain`` (`sim_ecu.drivetrain.Drivetrain`)
    measures them: its motor torque and brake pressures (`sim_ecu.drivetrain.readings`) through
    vehcan's drivetrain box with the *spec* brake gains (the estimator's [drivetrain]); returns
    ((n, 4) N m, (n, 4) flags, (n, 4) N m the brakes' part) and that [drivetrain] config."""
    from vehcan.estimators.drivetrain import Drivetrain, DrivetrainConfig

    from .drivetrain import readings

    config = DrivetrainConfig(kind=drivetrain.kind, gear_ratio=drivetrain.gear_ratio,
                              brake_gain_front=drivetrain.brake_gain_front,
                              brake_gain_rear=drivetrain.brake_gain_rear,
                              brake_pressures=drivetrain.brake_pressures)
    ch = readings(result.columns, drivetrain, seed=seed, torque_std=torque_std)
    if drivetrain.brake_pressures == "master":       # the one pressure in every caliper
        for w in WHEELS:
            ch[f"brake_pressure_m_{w}"] = ch["brake_pressure_m"]
    box = Drivetrain(config)
    c = result.columns
    n = len(c["t"])
    values, flags, brakes = np.empty((n, 4)), np.zeros((n, 4), bool), np.zeros((n, 4))
    for k in range(n):
        torque, ok, brake = box.wheel_torques(
            (ch["motor_torque_m_front"][k], ch["motor_torque_m_rear"][k]), (True, True),
            tuple(ch[f"brake_pressure_m_{w}"][k] for w in WHEELS), (True,) * 4,
            tuple(c[f"omega_m_{w}"][k] for w in WHEELS))
        values[k], flags[k], brakes[k] = torque, ok, brake
    return (values, flags, brakes), config


def run_strategy(result: SimResult, config_path: Path | None = None, *,
                 sensor_set: str = "full", drivetrain=None) -> Trace:
    """The strategy over one run; ``sensor_set`` "production": the car has yaw rate, a_x and a_y
    but no roll rate, pitch rate or a_z (its configuration says so, its samples lack them)."""
    import dataclasses

    from vehcan.config import load_config
    from vehcan.estimators.strategy import Strategy

    config = load_config(config_path) if config_path else load_config()
    # what the sensor set lacks, and what the configuration says the car lacks (a car profile)
    absent = tuple(sorted(set(SENSOR_SETS[sensor_set])
                          | (set(config.absent_inputs) & set(_CHANNEL))))
    if absent:
        sensors = dataclasses.replace(config.sensors,
                                      absent=tuple(sorted(set(config.sensors.absent) | set(absent))))
        config = dataclasses.replace(config, sensors=sensors)
    torque = None
    if drivetrain is not None and drivetrain.kind != "in_wheel":
        c = result.columns
        plant_noise = float(np.std(c["T_m_FL"] - c["T_FL"]))     # the run's torque-sensor noise
        torque, dt_config = drivetrain_torques(result, drivetrain, seed=result.seed,
                                               torque_std=plant_noise)
        config = dataclasses.replace(config, drivetrain=dt_config)
    strategy = Strategy(config)
    n = result.n
    out = {k: np.full((n, 4), np.nan) for k in ("fx", "fy", "fz", "slip")}
    out.update({k: np.full(n, np.nan) for k in ("mass", "vx", "vx_baseline", "roll", "pitch")})
    t = result.columns["t"]
    for k, sample in enumerate(sensor_samples(result, absent, torque)):
        dt = float(t[k] - t[k - 1]) if k else 0.01
        e = strategy.step(sample, dt)
        out["fx"][k], out["fy"][k], out["fz"][k], out["slip"][k] = e.fx, e.fy, e.fz, e.slip
        out["mass"][k], out["vx"][k], out["vx_baseline"][k] = e.mass, e.vx, e.vx_baseline
        out["roll"][k], out["pitch"][k] = e.roll, e.pitch
    return Trace(t=t, **out)


def score(result: SimResult, trace: Trace) -> dict:
    c = result.columns
    row: dict = {"nrms_percent": {}, "max": {}}
    for key, label in (("fx", "Fx"), ("fy", "Fy"), ("fz", "Fz")):
        est = getattr(trace, key)
        row["nrms_percent"][label] = {w: nrms_percent(c[f"{label}_{w}"], est[:, i])
                                      for i, w in enumerate(WHEELS)}
        row["max"][label] = {w: float(np.max(np.abs(c[f"{label}_{w}"]))) for w in WHEELS}
    row["nrms_percent"]["Vx"] = nrms_percent(c["u"], trace.vx)
    row["nrms_percent"]["Vx_baseline"] = nrms_percent(c["u"], trace.vx_baseline)
    row["max"]["Vx"] = float(np.max(np.abs(c["u"])))
    mass = c["mass"]
    err = np.abs(trace.mass - mass) / mass * 100.0
    row["mass_error_percent"] = float(err[-1])
    bad = np.nonzero(~(err < 2.0))[0]
    row["mass_converge_s"] = float(trace.t[bad[-1] + 1]) if len(bad) and bad[-1] + 1 < len(err) \
        else (0.0 if not len(bad) else math.inf)
    return row


def _combine(rows: list[dict]) -> dict:
    """Mean over seeds (nrms, mass error, converge time) and, under "worst", the largest."""
    def over(fn, getter):
        return fn([getter(r) for r in rows])

    mean = {"nrms_percent": {}, "max": rows[0]["max"]}
    worst = {"nrms_percent": {}}
    for label in ("Fx", "Fy", "Fz"):
        mean["nrms_percent"][label] = {w: over(np.mean, lambda r: r["nrms_percent"][label][w]) for w in WHEELS}
        worst["nrms_percent"][label] = {w: over(max, lambda r: r["nrms_percent"][label][w]) for w in WHEELS}
    for label in ("Vx", "Vx_baseline"):
        mean["nrms_percent"][label] = over(np.mean, lambda r: r["nrms_percent"][label])
        worst["nrms_percent"][label] = over(max, lambda r: r["nrms_percent"][label])
    mean["mass_error_percent"] = over(np.mean, lambda r: r["mass_error_percent"])
    mean["mass_converge_s"] = over(np.mean, lambda r: r["mass_converge_s"])
    worst["mass_error_percent"] = over(max, lambda r: r["mass_error_percent"])
    worst["mass_converge_s"] = over(max, lambda r: r["mass_converge_s"])
    mean["worst"] = {k: (float(v) if not isinstance(v, dict) else
                         {kk: (float(vv) if not isinstance(vv, dict) else {w: float(x) for w, x in vv.items()})
                          for kk, vv in v.items()}) for k, v in worst.items()}
    for label in ("Fx", "Fy", "Fz"):
        mean["nrms_percent"][label] = {w: float(x) for w, x in mean["nrms_percent"][label].items()}
    for label in ("Vx", "Vx_baseline"):
        mean["nrms_percent"][label] = float(mean["nrms_percent"][label])
    mean["mass_error_percent"] = float(mean["mass_error_percent"])
    mean["mass_converge_s"] = float(mean["mass_converge_s"])
    return mean


def validate(names: list[str], seeds: list[int], *, config_path: Path | None = None,
             plots: Path | None = None, progress=None, noise: SensorNoise = SensorNoise(),
             sensor_set: str = "full", drivetrain=None, car=None) -> dict:
    """The paper's manoeuvres ``names`` over noise ``seeds``; ``drivetrain``
    (`sim_ecu.drivetrain.Drivetrain`, None: the paper's in-wheel motors) puts every manoeuvre's
    drive torque on its driven axle and gives the strategy the wheel torques as that car
    measures them. ``car`` (`sim_ecu.cars.Car`): the plant is that car, with its drivetrain,
    and the strategy runs on its vehcan profile (unless ``config_path`` names another)."""
    spec = None
    if car is not None:
        spec, drivetrain = car.spec, car.drivetrain
        config_path = config_path or car.profile
    from .drivetrain import driven_manoeuvre

    doc = {"seeds": seeds, "sensor_set": sensor_set, "noise": {"gyro_var": noise.gyro_var, "accel_var": noise.accel_var,
                                     "wheel_speed_var": noise.wheel_speed_var,
                                     "torque_var": noise.torque_var}, "manoeuvres": {}}
    total = len(names) * len(seeds)
    done = 0
    t_start = time.perf_counter()
    for name in names:
        m = get_manoeuvre(name)
        if drivetrain is not None:
            m = driven_manoeuvre(m, drivetrain)
            doc["drivetrain"] = dataclasses.asdict(drivetrain)
        if car is not None:
            doc["car"] = car.name
        rows = []
        for seed in seeds:
            result = simulate(m, seed=seed, noise=noise, spec=spec)
            trace = run_strategy(result, config_path, sensor_set=sensor_set, drivetrain=drivetrain)
            rows.append(score(result, trace))
            done += 1
            if progress:
                progress(done, total, name, seed, time.perf_counter() - t_start)
            if plots is not None and seed == seeds[0]:
                from .plots import plot_run
                plot_run(result, trace, plots)
        doc["manoeuvres"][name] = _combine(rows)
    return doc


def markdown(doc: dict) -> str:
    lines = [f"# Offline validation: ours vs the paper (NRMS %, seeds {doc['seeds']})", ""]
    for name, row in doc["manoeuvres"].items():
        paper = PAPER_TABLES.get(name)
        lines += [f"## {name}", "", "| | | FL | FR | RL | RR | N/A |", "|---|---|---|---|---|---|---|"]
        for label in ("Fx", "Fy", "Fz"):
            ours = row["nrms_percent"][label]
            worst = row["worst"]["nrms_percent"][label]
            cells = " | ".join(f"{ours[w]:.2f}" for w in WHEELS)
            lines.append(f"| {label} | NRMS ours | {cells} | |")
            lines.append(f"| | NRMS worst seed | {' | '.join(f'{worst[w]:.2f}' for w in WHEELS)} | |")
            if paper:
                lines.append(f"| | NRMS paper | {' | '.join(f'{x:.2f}' for x in paper[label])} | |")
            peaks = " | ".join(f"{row['max'][label][w]:.0f}" for w in WHEELS)
            lines.append(f"| | Max. ours | {peaks} | |")
        lines.append(f"| V_x | NRMS ours (with slip) | | | | | {row['nrms_percent']['Vx']:.2f} |")
        lines.append(f"| | NRMS ours (baseline) | | | | | {row['nrms_percent']['Vx_baseline']:.2f} |")
        if paper:
            lines.append(f"| | NRMS paper | | | | | {paper['Vx']:.2f} |")
        lines.append(f"| m | PE ours (mean / worst) | | | | | {row['mass_error_percent']:.3f} / "
                     f"{row['worst']['mass_error_percent']:.3f} |")
        if paper:
            lines.append(f"| | PE paper | | | | | {paper['mass']} |")
        lines.append(f"| | converged (< 2 %) after, mean / worst seed | | | | | "
                     f"{row['mass_converge_s']:.2f} / {row['worst']['mass_converge_s']:.2f} s |")
        lines.append("")
    return "\n".join(lines)


def parse_seeds(text: str) -> list[int]:
    seeds: list[int] = []
    try:
        for part in text.split(","):
            if "-" in part:
                lo, hi = part.split("-")
                seeds.extend(range(int(lo), int(hi) + 1))
            else:
                seeds.append(int(part))
    except ValueError:
        raise SimEcuError(f"seeds {text!r}: expected e.g. 0-4 or 0,2,5") from None
    if not seeds or min(seeds) < 0:
        raise SimEcuError(f"seeds {text!r}: expected non-negative integers, e.g. 0-4")
    return seeds


def write_json(doc: dict, path: Path) -> None:
    try:
        path.write_text(json.dumps(doc, indent=2) + "\n")
    except OSError as exc:
        raise SimEcuError(f"cannot write {path}: {exc.strerror}") from None


@contextlib.contextmanager
def progress_reporter(total: int) -> Iterator[Callable[[int, int, str, float, float], None]]:
    """The ``progress`` callback of `validate` for ``total`` runs: a bar on a terminal
    (`vehcan.progress`), else one plain line per run ("[3/15] dlc-dry seed 2  (4 s)"), which a
    log or the journal keeps as it is."""
    from vehcan import progress

    if progress.enabled():
        with progress.bar(total, "validate", unit="run") as bar:
            def on_bar(done: int, total: int, name: str, seed: int, elapsed: float) -> None:
                bar.set_postfix_str(f"{name} seed {seed}")
                bar.update(1)

            yield on_bar
        return

    def on_line(done: int, total: int, name: str, seed: int, elapsed: float) -> None:
        sys.stderr.write(f"[{done}/{total}] {name} seed {seed}  ({elapsed:.0f} s)\n")
        sys.stderr.flush()

    yield on_line


ALL = list(PAPER_MANOEUVRES)
