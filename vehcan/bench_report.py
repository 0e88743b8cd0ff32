"""``vehcan bench``'s figures: timings made into statistics (nearest-rank percentiles, the mean
and p99 of every stage and module per tick) and the figures as a plain-text table or a JSON file.
`vehcan.bench` measures; this module only computes from and formats what it measured.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from .errors import VehcanError


@dataclass(frozen=True)
class Percentiles:
    """Nearest-rank p50 and p99, and the maximum, of a list of timings (their unit)."""

    p50: float
    p99: float
    max: float

    @classmethod
    def of(cls, values: list[float]) -> Percentiles:
        s = sorted(values)
        if not s:
            return cls(math.nan, math.nan, math.nan)
        return cls(p50=_rank(s, 0.50), p99=_rank(s, 0.99), max=s[-1])

    def as_dict(self, digits: int = 1) -> dict[str, float]:
        return {"p50": round(self.p50, digits), "p99": round(self.p99, digits),
                "max": round(self.max, digits)}


def _rank(sorted_values: list[float], q: float) -> float:
    """Nearest-rank percentile of a sorted list."""
    k = max(0, min(len(sorted_values) - 1, math.ceil(q * len(sorted_values)) - 1))
    return sorted_values[k]


def _summary(timers: dict[str, list[float]], warmup: int) -> dict[str, dict[str, float]]:
    """Mean and p99 per tick of every timer, after the warm-up ticks."""
    out = {}
    for label, values in timers.items():
        steady = values[warmup:]
        out[label] = {"mean": round(sum(steady) / len(steady), 2),
                      "p99": round(Percentiles.of(steady).p99, 2)}
    modules = [k for k in out if k.startswith("module/")]
    if "stage/strategy" in out:
        glue = out["stage/strategy"]["mean"] - sum(out[k]["mean"] for k in modules)
        out["module/strategy glue (strategy.py outside the modules)"] = {
            "mean": round(glue, 2), "p99": None}     # a difference of means has no p99
    return out


def table(doc: dict) -> str:
    """The figures as a plain-text table."""
    t, r, f = doc["tick_cpu_us"], doc["reference"]["tick_cpu_us"], doc["compiled"]["tick_cpu_us"]
    head = (f"service tick, CPU us ({doc['ticks']} ticks after {doc['warmup_ticks']} warm-up; "
            f"first tick {doc['first_tick_ms']} ms)")
    lines = [head, f"  {'':44} {'p50':>8} {'p99':>8} {'max':>8}"]
    for label, row, extra in (("vehcan daemon (interpreted kernels)", t, ""),
                              ("reference codec (cantools generic)", r,
                               f"   x{doc['reference']['ratio_p50']} at p50"),
                              ("compiled kernels (as replay runs them)", f, "")):
        lines.append(f"  {label:44} {row['p50']:8.1f} {row['p99']:8.1f} {row['max']:8.1f}{extra}")
    fast = doc["compiled"]["modules_us"]
    width = max([44] + [len(label) for label in doc["modules_us"]])     # no label cut short
    lines.append(f"{'per tick, us (instrumented)':{width + 2}} {'daemon mean':>11} {'p99':>8} "
                 f"{'compiled mean':>13}")
    for label, v in doc["modules_us"].items():
        c = fast.get(label, {}).get("mean")
        lines.append(f"  {label:{width}} {_us(v['mean']):>11} {_us(v['p99']):>8} {_us(c):>13}")
    replay = (f"replay ({doc['log']['seconds']:.0f} s log): {doc['replay_x_realtime']:.0f}x real "
              f"time in-process, {doc['replay_jobs']} process(es) "
              f"({doc['replay_x_realtime_cpu']:.0f}x per CPU second); kernels compiled "
              f"{doc['replay_compiled_x_realtime']:.0f}x, interpreted "
              f"{doc['replay_interpreted_x_realtime']:.0f}x; in one process "
              f"{doc['replay_one_process_x_realtime']:.0f}x (compiled "
              f"{doc['replay_one_process_compiled_x_realtime']:.0f}x); "
              f"{doc['replay_process_x_realtime']:.0f}x as a whole CLI process")
    lines += [replay, _rss_line(doc),
              f"(load average during the run: {doc['load_average']}; 2 cores shared)"]
    return "\n".join(lines)


def _us(value) -> str:
    """A per-tick figure, or '-' where there is none (the glue's p99: a difference of means)."""
    return f"{value:.2f}" if value is not None and math.isfinite(value) else "-"


def _rss_line(doc: dict) -> str:
    """The daemon's peak RSS, and whether python-can's optional asammdf was in it."""
    rss = doc.get("rss", {})
    line = f"daemon peak RSS: {doc['rss_mb']:.1f} MB"
    if not rss:
        return line
    if rss["asammdf_loaded"]:
        return line + " (asammdf loaded)"
    if not rss["asammdf_installed"]:
        return line + " (asammdf not installed)"
    return (line + f" (as 'vehcan run' runs: asammdf kept out; {rss['with_asammdf_mb']:.1f} MB "
            "with python-can's optional asammdf loaded)")


def write_json(doc: dict, path: Path) -> None:
    try:
        path.write_text(json.dumps(doc, indent=2) + "\n")
    except OSError as exc:
        raise VehcanError(f"cannot write {path}: {exc.strerror}") from None
