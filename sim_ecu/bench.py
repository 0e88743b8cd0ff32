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
