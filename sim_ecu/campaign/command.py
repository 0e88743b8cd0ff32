"""``sim-ecu campaign``: run a SPEC on Dask into DIR, re-run one case, or the throughput benchmark.

Exit status: 0 done (failed cases are recorded, not fatal), 1 runtime error, 2 usage error (a bad
SPEC, DIR holding results without --resume), 130 interrupted (Ctrl-C) or 143 terminated (SIGTERM):
the results so far kept, the workers stopped.
"""
from __future__ import annotations

import math
import os
import signal
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from . import store, vocabulary
from .case import Case, case_from_manifest, execute, make_cases, run_case
from .errors import UsageError
from .keys import code_version
from .spec import parse_spec


def _unique(cases: list[Case]) -> list[Case]:
    seen: set[str] = set()
    out = []
    for c in cases:
        if c.case_id not in seen:
            seen.add(c.case_id)
            out.append(c)
    return out


def _history(out: Path) -> list[dict]:
    """The earlier runs of the command on DIR (campaign.json), for the total wall time."""
    import json

    try:
        return list(json.loads((out / "campaign.json").read_text()).get("history", []))
    except (OSError, ValueError):
        return []


def run_campaign(spec_path: Path, out: Path, *, workers: int | None = None,
                 scheduler: str | None = None, resume: bool = False, plots: bool = True,
                 quiet: bool = False, processes: bool = True) -> int:
    from .cluster import Progress, client, run_cases

    spec = parse_spec(spec_path)
    cases = make_cases(spec)
    have, broken = store.scan(out)
    if (have or broken) and not resume:
        raise UsageError(f"{out} already holds {len(have) + len(broken)} case results: add --resume "
                         "to reuse them, or give another --out")
    store.prepare(out)
    if broken:            # said even with --quiet: results that were thought safe were not
        cid, why = next(iter(broken.items()))
        sys.stderr.write(f"campaign: {len(broken)} case file(s) in {out / store.CASES} hold no result "
                         f"(e.g. {cid}.json: {why}): running those cases again\n")
    pending = [c for c in _unique(cases) if c.case_id not in have]
    where = scheduler or f"LocalCluster, {workers or len(os.sched_getaffinity(0))} workers"
    meta = {"name": spec.name, "spec": str(spec_path), "code_version": cases[0].code_version,
            "vocabulary": vocabulary.SOURCE, "bus": spec.bus, "cases": len(cases),
            "workers": where, "started": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    store.write_text(out / "spec.toml", Path(spec_path).read_text())
    progress = Progress(total=len(pending), skipped=len(cases) - len(pending), quiet=quiet)
    if not pending and not quiet:
        sys.stderr.write(f"campaign: all {len(cases)} cases are already in {out}: nothing to run\n")
    t0 = time.perf_counter()
    interrupted, signum = False, signal.SIGINT
    try:
        if pending:
            with client(workers=workers, scheduler=scheduler, processes=processes) as c:
                run_cases(c, pending, lambda case, row: store.save_case(out, case, row), progress)
    except KeyboardInterrupt as exc:          # Ctrl-C, or SIGTERM (`vehcan.cli_common.Interrupted`)
        interrupted, signum = True, getattr(exc, "signum", signal.SIGINT)
    wall = time.perf_counter() - t0
    df = store.table(out, cases)
    store.write_tables(out, df)
    history = _history(out) + [{"started": meta["started"], "workers": where, "ran": progress.done,
                                 "failed": progress.failed, "wall_s": wall,
                                 "interrupted": interrupted}]
    meta.update({"wall_s": wall, "ran": progress.done, "stored": len(df),
                 "failed": int((df["error"] != "").sum()) if len(df) else 0,
                 "interrupted": interrupted, "history": history,
                 "wall_s_all_runs": sum(h["wall_s"] for h in history if h["ran"])})
    if interrupted:
        store.write_json(out / "campaign.json", meta)
        what = "interrupted" if signum == signal.SIGINT else "terminated"
        sys.stderr.write(f"sim-ecu: {what}: {len(df)} of {len(cases)} cases are in {out} "
                         "(the same command with --resume goes on from there)\n")
        return 128 + signum
    from .summary import markdown

    store.write_text(out / "summary.md", markdown(df, meta) + "\n")
    written = []
    if plots and len(df):
        from .plots import write_plots

        written = write_plots(df, out / "plots")
    store.write_json(out / "campaign.json", meta)
    if not quiet:
        print(f"campaign {spec.name}: {len(df)} cases ({meta['failed']} failed), {progress.done} run "
              f"now in {wall:.1f} s, {len(cases) - len(pending)} already in {out}")
        for p in [out / "results.parquet", out / "results.csv", out / "summary.md", *written]:
            print(f"  {p}")
    return 0


def rerun_case(out: Path, cid: str, *, plots: bool) -> int:
    """Run one stored case again in this process; compare with the stored row; its figures."""
    doc = store.load_case(out, cid)
    case = case_from_manifest(doc["case"])
    stored_code = doc["case"].get("code_version")
    if stored_code != code_version():
        print(f"note: the case was run with code {stored_code}, this is {code_version()}: "
              "the numbers may differ")
    row = run_case(case)
    old = doc["row"]
    if row.get("error"):
        print(f"case {cid}: {row['error']}")
    else:
        diffs = [abs(row[k] - old[k]) for k in row if k.startswith("nrms_") and k in old
                 and isinstance(old[k], (int, float))]
        same = diffs and max(diffs) == 0.0
        print(f"case {cid} ({case.label}, seed {case.seed}): "
              + ("reproduced exactly" if same else f"largest NRMS change {max(diffs or [math.nan]):.3g} pp"))
        for key in ("nrms_Fx_FL", "nrms_Fy_FL", "nrms_Fz_FL", "nrms_Vx", "mass_error_percent"):
            print(f"  {key:<22} {row[key]:10.3f}")
        print("  params: " + ", ".join(f"{k}={v}" for k, v in case.describe().items()))
    if plots:
        from vehcan.filters import jit

        from ..plots import plot_run

        jit.use_compiled()
        result, trace, _, _ = execute(case)
        folder = out / "case-plots" / cid
        for p in plot_run(result, trace, folder):
            print(f"  {p}")
    return 0


def main(args) -> int:
    if args.bench:
        from .bench import main as bench_main

        return bench_main(cases=args.bench_cases, repeats=args.bench_repeats, json_path=args.json)
    if args.case:
        return rerun_case(Path(args.case[0]), args.case[1], plots=args.plots)
    return run_campaign(Path(args.spec), Path(args.out), workers=args.workers,
                        scheduler=args.scheduler, resume=args.resume, plots=not args.no_plots,
                        quiet=args.quiet)
