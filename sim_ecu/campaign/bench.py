"""``sim-ecu campaign --bench``: campaign throughput with 1 and 2 workers in the same run, and the
per-case overhead of running cases on Dask. A benchmark, not a test.

The same N cases (the ``slalom`` family over mu, payload, its position and speed, noise seed 0)
run on a fresh LocalCluster of 1 worker, then of 2. For each:

- ``start_s``: cluster start + every worker's warm-up (numba caches), before the first case;
- ``wall_s``: from submitting the cases to the last result; ``cases_per_min`` = N / wall_s;
- ``case_cpu_s``: mean CPU seconds inside a case (thread time of `run_case`);
- ``overhead_s``: per case, the worker-time not spent inside a case: (workers x wall_s - sum of the
  cases' own wall time) / N: scheduling, transfer of the case and its row, and the tail where one
  worker waits for the other's last case. ``overhead_pct`` = overhead_s / case_cpu_s (target
  <= 10 %); ``start_pct`` = start_s / N / case_cpu_s, the start amortised over these N cases;
- ``contention``: sum of the cases' wall time / their CPU time (two workers on two vCPUs slow each
  other: ~20 % is expected).

The ratio 2 workers / 1 worker of cases_per_min is the scaling figure (target >= 1.5x). The
rounds alternate (1, 2, 1, 2, ...) and the best of each count is compared, so that other work on a
shared machine does not decide it; every round is printed with the load average.
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

from .case import Case, make_cases
from .cluster import client, run_cases
from .errors import CampaignError
from .spec import CampaignSpec, FamilySpec, Range

TARGET_RATIO = 1.5
TARGET_OVERHEAD_PCT = 10.0


def bench_cases(n: int) -> list[Case]:
    family = FamilySpec(family="slalom", label="bench", cases=n, seeds=(0,), ranges=(
        ("mu", Range(lo=0.5, hi=1.0)), ("payload_kg", Range(lo=0.0, hi=400.0)),
        ("payload_x", Range(lo=-1.5, hi=1.5)), ("speed_kmh", Range(lo=40.0, hi=70.0))),
        fixed=(("amplitude_deg", 60.0),))
    spec = CampaignSpec(path=Path("bench"), name="bench", sample_seed=0, bus=False, config_path=None,
                        families=(family,))
    return make_cases(spec)


def measure(workers: int, cases: list[Case]) -> tuple[dict, dict[str, dict]]:
    rows: dict[str, dict] = {}
    t0 = time.perf_counter()
    with client(workers=workers) as c:
        t_ready = time.perf_counter()
        run_cases(c, cases, lambda case, row: rows.__setitem__(case.case_id, row))
        t_done = time.perf_counter()
    failed = [r["error"] for r in rows.values() if r.get("error")]
    if failed:
        raise CampaignError(f"benchmark case failed: {failed[0]}")
    n = len(cases)
    wall = t_done - t_ready
    cpu = sum(r["cpu_s"] for r in rows.values())
    inside = sum(r["wall_s"] for r in rows.values())
    overhead = (workers * wall - inside) / n
    return {"workers": workers, "cases": n, "start_s": t_ready - t0, "wall_s": wall,
            "cases_per_min": n / wall * 60.0, "case_cpu_s": cpu / n, "case_wall_s": inside / n,
            "overhead_s": overhead, "overhead_pct": 100.0 * overhead / (cpu / n),
            "start_pct": 100.0 * (t_ready - t0) / n / (cpu / n), "contention": inside / cpu}, rows


def main(*, cases: int = 12, repeats: int = 2, json_path: Path | None = None) -> int:
    """``repeats`` rounds of (1 worker, 2 workers), interleaved so that a burst of other load on
    the machine hits both; the ratio is of the best round of each (as `sim-ecu bench` takes the
    best of its timed runs), every round is printed."""
    todo = bench_cases(cases)
    load_before = os.getloadavg()
    rounds = []
    reference = None
    for _ in range(repeats):
        for workers in (1, 2):
            row, rows = measure(workers, todo)
            if reference is None:
                reference = rows
            row["results_identical"] = all(
                rows[k][c] == reference[k][c] for k in reference for c in reference[k]
                if c.startswith("nrms_") or c == "mass_error_percent")
            row["load_1min"] = os.getloadavg()[0]
            rounds.append(row)
    best = {w: max((r for r in rounds if r["workers"] == w), key=lambda r: r["cases_per_min"])
            for w in (1, 2)}
    ratio = best[2]["cases_per_min"] / best[1]["cases_per_min"]
    same = all(r["results_identical"] for r in rounds)
    print(f"{'workers':>7} {'cases':>5} {'start s':>8} {'wall s':>7} {'cases/min':>10} "
          f"{'CPU/case s':>11} {'overhead/case s':>16} {'overhead %CPU':>14} {'start %CPU':>11} "
          f"{'wall/CPU':>9} {'load':>5}")
    for r in rounds:
        print(f"{r['workers']:>7} {r['cases']:>5} {r['start_s']:8.2f} {r['wall_s']:7.2f} "
              f"{r['cases_per_min']:10.1f} {r['case_cpu_s']:11.3f} {r['overhead_s']:16.3f} "
              f"{r['overhead_pct']:14.1f} {r['start_pct']:11.1f} {r['contention']:9.2f} "
              f"{r['load_1min']:5.2f}")
    print(f"throughput 2 workers / 1 worker (best round of each): {ratio:.2f}x (target >= "
          f"{TARGET_RATIO}x); per-case overhead {best[1]['overhead_pct']:.1f} % (1 worker) and "
          f"{best[2]['overhead_pct']:.1f} % (2 workers) of a case's CPU (target <= "
          f"{TARGET_OVERHEAD_PCT:.0f} %); results of every round {'identical' if same else 'DIFFERENT'}")
    print(f"load average (1 min) before {load_before[0]:.2f} on {os.cpu_count()} CPUs; a round whose "
          "wall/CPU is far above the others' shared its cores with something else")
    print("(start: LocalCluster + warm-up, not in wall; overhead: worker-time outside the cases "
          "per case; wall/CPU: inside the cases, >1 when the workers slow each other)")
    if json_path:
        doc = {"load_average_1min_before": load_before[0], "rounds": rounds,
               "best": {str(w): r for w, r in best.items()}, "ratio": ratio,
               "results_identical": same,
               "targets": {"ratio": TARGET_RATIO, "overhead_pct": TARGET_OVERHEAD_PCT}}
        try:
            json_path.write_text(json.dumps(doc, indent=2) + "\n")
        except OSError as exc:
            raise CampaignError(f"cannot write {json_path}: {exc.strerror}") from None
    return 0
