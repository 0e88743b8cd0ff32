"""Real-time factor of the plant: simulated seconds per wall-clock second, per manoeuvre."""
from __future__ import annotations

import json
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


def write_json(rows: dict[str, dict], path: Path) -> None:
    doc = {"realtime_factor": {k: v["realtime_factor"] for k, v in rows.items()},
           "detail": rows,
           "integration": {"method": "RK4", "step_s": 1e-3, "output_s": 1e-2}}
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
