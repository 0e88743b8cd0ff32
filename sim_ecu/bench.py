"""Plant benchmarks: real-time factor per manoeuvre beside CommonRoad's multi-body model, and a
batched mode across processes; plus the 60 s log `vehcan bench` replays.

- ``realtime_factor``: our plant alone (RK4 at 1 kHz, truth outputs at 100 Hz), simulated seconds
  per wall second, best of the timed runs after a warm-up (numba cache load).
- ``commonroad``: CommonRoad's multi-body model (PyPI ``commonroad-vehicle-models``, BSD-3; 29
  states, pure Python) integrated by the same fixed-step RK4 at 1 kHz over the same duration, fed
  the same manoeuvre as its own inputs (road-wheel steering rate from our steering programme and
  the ratio, longitudinal acceleration from our speed profile's driver feed-forward), in the same
  run; ``ratio`` = ours / CommonRoad's. Its parameters are its own vehicle 2 (a BMW 320i): the
  figure compares the cost of a model of this size, not its answers. Missing package: the figures
  are ``None`` with the command that installs it (``pip install -e '.[bench]'``).
- ``batch``: many conditions (manoeuvre x road friction x payload) simulated with sensor models,
  spread over worker processes (fork: the workers inherit the compiled plant); simulated
  vehicle-seconds per CPU-second of the workers (their whole CPU time, start-up included) and per
  wall second.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import resource
import time
from pathlib import Path

from .errors import SimEcuError
from .manoeuvres import PAPER_MANOEUVRES, get_manoeuvre
from .simulate import build_params, integrate


def realtime_factors(names=PAPER_MANOEUVRES, repeats: int = 5, progress=None) -> dict[str, dict]:
    """Time the plant alone (integration + truth outputs) on each manoeuvre; best of ``repeats``.

    The first run of each manoeuvre compiles nothing new after the very first call, but it is
    still excluded so that cache loading is not counted.
    """
    rows: dict[str, dict] = {}
    for name in names:
        m = get_manoeuvre(name)
        p = build_params(m)
        integrate(m, p)  # warm-up: JIT compile / cache load
        walls = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            integrate(m, p)
            walls.append(time.perf_counter() - t0)
        best = min(walls)
        rows[name] = {"simulated_s": m.duration, "wall_s_best": best,
                      "wall_s_median": sorted(walls)[len(walls) // 2],
                      "realtime_factor": m.duration / best}
        if progress:
            progress(name, rows[name])
    return rows


INSTALL_HINT = "pip install -e '.[bench]'  (PyPI: commonroad-vehicle-models)"


def _commonroad_inputs(m, p, step_s: float) -> tuple[list[float], list[float]]:
    """The manoeuvre as CommonRoad's inputs per step: road-wheel steering rate (rad/s, the change
    of our steering programme / ratio over the step) and longitudinal acceleration (m/s^2, our
    driver's feed-forward from the speed profile)."""
    from .model.integrate import speed_reference, steering_wheel_angle

    n = round(m.duration / step_s)
    ratio = p.steer_ratio
    delta = [steering_wheel_angle(k * step_s, m.steer_table) / ratio for k in range(n + 1)]
    rate = [(delta[k + 1] - delta[k]) / step_s for k in range(n)]
    accel = [speed_reference(k * step_s, m.speed_table)[1] for k in range(n)]
    return rate, accel


def commonroad_factor(name: str, step_s: float = 1e-3) -> dict | None:
    """CommonRoad's multi-body model over our manoeuvre ``name``, RK4 at ``step_s``; None when the
    package is not installed."""
    try:
        from vehiclemodels.init_mb import init_mb
        from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
        from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb
    except ImportError:
        return None
    m = get_manoeuvre(name)
    rate, accel = _commonroad_inputs(m, build_params(m), step_s)
    cp = parameters_vehicle2()
    x = init_mb([0.0, 0.0, 0.0, max(float(m.speed_table[0, 1]), 0.0), 0.0, 0.0, 0.0], cp)
    h, n = step_s, len(rate)
    t0 = time.perf_counter()
    for k in range(n):
        u = [rate[k], accel[k]]
        k1 = vehicle_dynamics_mb(x, u, cp)
        k2 = vehicle_dynamics_mb([a + 0.5 * h * b for a, b in zip(x, k1)], u, cp)
        k3 = vehicle_dynamics_mb([a + 0.5 * h * b for a, b in zip(x, k2)], u, cp)
        k4 = vehicle_dynamics_mb([a + h * b for a, b in zip(x, k3)], u, cp)
        x = [a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
             for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
    wall = time.perf_counter() - t0
    finite = all(math.isfinite(v) for v in x)
    return {"simulated_s": n * h, "wall_s": wall, "realtime_factor": n * h / wall,
            "final_speed_m_s": x[3] if finite else math.nan, "finite": finite}


def _batch_task(cond: tuple[str, float, float, int]) -> tuple[float, float]:
    """One condition (manoeuvre, mu, payload kg, seed): (simulated s, CPU s of this task)."""
    from .simulate import simulate

    name, mu, payload, seed = cond
    m = dataclasses.replace(get_manoeuvre(name), mu=mu, payload_kg=payload)
    t0 = time.thread_time()
    result = simulate(m, seed=seed)
    return result.n * 0.01, time.thread_time() - t0


def batch(names=PAPER_MANOEUVRES, mus=(1.0, 0.8, 0.6), payloads=(0.0, 200.0), seeds=(0, 1),
          processes: int | None = None) -> dict:
    """Every (manoeuvre, mu, payload, seed) with the sensor models, across worker processes."""
    import multiprocessing

    conds = [(n, mu, pl, sd) for n in names for mu in mus for pl in payloads for sd in seeds]
    processes = processes or os.cpu_count() or 1
    ctx = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods()
                                      else None)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with ctx.Pool(processes) as pool:
        results = pool.map(_batch_task, conds)
        pool.close()
        pool.join()
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    vehicle_s = sum(r[0] for r in results)
    task_cpu = sum(r[1] for r in results)
    return {"runs": len(conds), "processes": processes, "vehicle_s": vehicle_s, "wall_s": wall,
            "worker_cpu_s": cpu, "task_cpu_s": task_cpu,
            "vehicle_s_per_cpu_s": vehicle_s / cpu if cpu > 0 else math.nan,
            "vehicle_s_per_task_cpu_s": vehicle_s / task_cpu if task_cpu > 0 else math.nan,
            "vehicle_s_per_wall_s": vehicle_s / wall,
            "conditions": {"manoeuvres": list(names), "mu": list(mus), "payload_kg": list(payloads),
                           "seeds": list(seeds)}}


def write_json(rows: dict[str, dict], path: Path, commonroad: dict | None = None,
               batched: dict | None = None) -> None:
    doc = {"realtime_factor": {k: v["realtime_factor"] for k, v in rows.items()},
           "detail": rows,
           "integration": {"method": "RK4", "step_s": 1e-3, "output_s": 1e-2}}
    if commonroad is not None:
        doc["commonroad"] = commonroad
    if batched is not None:
        doc["batch"] = batched
    try:
        path.write_text(json.dumps(doc, indent=2) + "\n")
    except OSError as exc:
        raise SimEcuError(f"cannot write {path}: {exc.strerror}") from None


def bench_result(seconds: float = 60.0):
    """A SimResult of ``seconds`` of driving: the paper's manoeuvres one after another (noise seeds
    0, 1, ... on each pass), cut to length, with one continuous sample index (so the alive counters
    run on across the joins). Each manoeuvre starts and ends at rest, so the joins are gentle."""
    import numpy as np

    from .simulate import SimResult, simulate

    n_target = round(seconds / 0.01)
    parts, n, k = [], 0, 0
    while n < n_target:
        name = PAPER_MANOEUVRES[k % len(PAPER_MANOEUVRES)]
        part = simulate(get_manoeuvre(name), seed=k // len(PAPER_MANOEUVRES))
        parts.append(part)
        n += part.n
        k += 1
    cols = {key: np.concatenate([p.columns[key] for p in parts])[:n_target] for key in parts[0].columns}
    cols["t"] = np.arange(n_target) * 0.01
    return SimResult(manoeuvre="+".join(p.manoeuvre for p in parts), seed=0, columns=cols)


def write_bench_log(path: Path, seconds: float = 60.0) -> int:
    """The benchmark log of `vehcan bench`: `bench_result` as a candump -L log with sensor and
    truth frames, as the sim-ECU puts them on the bus. Returns the frame count."""
    from .ecu import write_log

    return write_log(bench_result(seconds), Path(path))
