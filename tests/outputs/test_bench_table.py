"""`vehcan bench`'s table: no label cut short, no 'nan', the RSS row says whether asammdf was
in the daemon."""
from __future__ import annotations

import math

from vehcan.bench_report import _summary, table


def _doc(rss: dict) -> dict:
    timers = {"stage/strategy": [100.0] * 30, "module/mass": [20.0] * 30,
              "module/lateral_force": [30.0] * 30}
    ticks = {"p50": 500.0, "p99": 900.0, "max": 1000.0}
    return {"tick_cpu_us": ticks, "ticks": 20, "warmup_ticks": 10, "first_tick_ms": 3.0,
            "reference": {"tick_cpu_us": ticks, "ratio_p50": 1.0},
            "compiled": {"tick_cpu_us": ticks, "modules_us": {}},
            "modules_us": _summary(timers, 10), "log": {"seconds": 60.0},
            "replay_x_realtime": 30.0, "replay_jobs": 2, "replay_x_realtime_cpu": 28.0,
            "replay_compiled_x_realtime": 34.0, "replay_interpreted_x_realtime": 28.0,
            "replay_one_process_x_realtime": 30.0,
            "replay_one_process_compiled_x_realtime": 34.0, "replay_process_x_realtime": 16.0,
            "rss_mb": 71.2, "rss": rss, "load_average": [1.0, 1.0, 1.0]}


def test_the_table_has_whole_labels_and_no_nan():
    text = table(_doc({"asammdf_installed": True, "asammdf_loaded": False,
                       "with_asammdf_mb": 144.0}))
    assert "nan" not in text
    glue = next(line for line in text.splitlines() if "strategy glue" in line)
    assert "(strategy.py outside the modules)" in glue and glue.split()[-2:] == ["-", "-"]
    mass = next(line for line in text.splitlines() if "module/mass" in line)
    assert mass.split()[-3:] == ["20.00", "20.00", "-"]          # no compiled figure: '-'
    header = next(line for line in text.splitlines() if line.startswith("per tick"))
    # right-aligned under their headings: the glue's mean (100 - 20 - 30 us) ends where they do
    assert header.index("daemon mean") + len("daemon mean") == glue.index("50.00") + len("50.00")
    assert len(header) == len(glue)
    assert ("daemon peak RSS: 71.2 MB (as 'vehcan run' runs: asammdf kept out; 144.0 MB with "
            "python-can's optional asammdf loaded)") in text


def test_the_rss_row_says_when_asammdf_was_loaded_or_is_absent():
    assert "(asammdf loaded)" in table(_doc({"asammdf_installed": True, "asammdf_loaded": True,
                                             "with_asammdf_mb": 144.0}))
    assert "(asammdf not installed)" in table(_doc({"asammdf_installed": False,
                                                    "asammdf_loaded": False,
                                                    "with_asammdf_mb": None}))


def test_the_glue_has_no_p99_in_the_json():
    summary = _summary({"stage/strategy": [5.0] * 3, "module/mass": [1.0] * 3}, 0)
    glue = summary["module/strategy glue (strategy.py outside the modules)"]
    assert glue["p99"] is None and math.isclose(glue["mean"], 4.0)
