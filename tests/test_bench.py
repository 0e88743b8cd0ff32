"""`vehcan bench` and `sim-ecu bench`: the figures' shape and sanity (never their size: timing
depends on the machine)."""
import itertools
import json
import math

import pytest

from sim_ecu import bench as plant_bench
from sim_ecu.cli import main as sim_main
from vehcan.can.publish import OUTPUTS
from vehcan import bench
from vehcan.can.bus import read_log
from vehcan.can.codec import Codec
from vehcan.cli import main as vehcan_main


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("bench") / "short.log"
    plant_bench.write_bench_log(path, seconds=4.0)
    return path


def test_bench_log_is_continuous(short_log):
    codec = Codec()
    groups = bench.sample_groups(short_log, codec)
    assert len(groups) == 400 and all(len(g) == 6 for g in groups)      # 6 sensor frames each
    counters = [codec.counter(g[0][1]) for g in groups]
    assert all((b - a) & 0x0F == 1 for a, b in itertools.pairwise(counters))   # across the joins too
    assert sum(1 for _ in read_log(short_log)) == 400 * 10                   # + 4 truth frames


def test_ticks_send_every_output_and_time_every_stage(short_log):
    codec = Codec()
    groups = bench.sample_groups(short_log, codec)[:150]
    timers: dict = {}
    ticks, sent = bench.run_ticks(groups, codec, timers=timers, channel="test-bench-ticks")
    assert len(ticks) == 150 and all(t > 0 for t in ticks)
    assert sent == 150 * len(OUTPUTS)                     # every estimate frame + status per tick
    assert {f"module/{label}" for label, _, _ in bench.MODULES} <= set(timers)
    assert all(len(v) == 150 for v in timers.values())
    summary = bench._summary(timers, 10)
    assert summary["stage/strategy"]["mean"] > summary["module/lateral_force"]["mean"] > 0


def test_reference_codec_ticks_publish_the_same_frames(short_log):
    codec, ref = Codec(), bench.ReferenceCodec()
    groups = bench.sample_groups(short_log, codec)[:50]
    assert bench.run_ticks(groups, ref, channel="test-bench-ref")[1] == 50 * len(OUTPUTS)


def test_run_reports_every_figure(short_log, tmp_path):
    doc = bench.run(short_log, repeats=1, warmup=20)
    for block in (doc["tick_cpu_us"], doc["reference"]["tick_cpu_us"], doc["compiled"]["tick_cpu_us"]):
        assert 0 < block["p50"] <= block["p99"] <= block["max"]
    assert doc["ticks"] == 380 and doc["frames_sent"] == 400 * len(OUTPUTS)
    assert doc["replay"]["samples"] == 400 and doc["replay_x_realtime"] > 0
    assert doc["replay_process_x_realtime"] > 0 and doc["replay_interpreted_x_realtime"] > 0
    assert doc["replay_compiled_x_realtime"] > 0 and doc["replay_one_process_x_realtime"] > 0
    assert doc["replay_one_process_compiled_x_realtime"] > 0
    assert doc["replay_jobs"] == 1                # a 4 s log is below the pipeline's threshold
    assert 10 < doc["rss_mb"] < 2000
    assert set(doc["acceptance"]) == {"tick_cpu_us.p99 <= 1500", "replay_x_realtime >= 100",
                                      "rss_mb <= 150"}
    text = bench.table(doc)
    assert "lateral_force" in text and "RSS" in text
    bench.write_json(doc, tmp_path / "b.json")
    assert json.loads((tmp_path / "b.json").read_text())["log"]["samples"] == 400


def test_vehcan_bench_cli_names_a_missing_log(tmp_path, capsys):
    assert vehcan_main(["bench", "--log", str(tmp_path / "none.log")]) == 1
    assert "no such log file" in capsys.readouterr().err


def test_commonroad_reference_and_batch(monkeypatch):
    cr = plant_bench.commonroad_factor("dlc-dry")
    if cr is None:
        pytest.skip(f"CommonRoad's models are not installed ({plant_bench.INSTALL_HINT})")
    assert cr["finite"] and math.isclose(cr["simulated_s"], 15.0) and cr["realtime_factor"] > 0
    b = plant_bench.batch(names=("slalom-wet",), mus=(0.6,), payloads=(0.0, 200.0), seeds=(0,),
                          processes=2)
    assert b["runs"] == 2 and math.isclose(b["vehicle_s"], 2 * 15.01, rel_tol=1e-6)
    assert b["vehicle_s_per_cpu_s"] > 0 and b["vehicle_s_per_wall_s"] > 0


def test_sim_ecu_bench_without_the_extra_says_how_to_install(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(plant_bench, "commonroad_factor", lambda name: None)
    out = tmp_path / "s.json"
    assert sim_main(["bench", "--repeats", "1", "--no-batch", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "pip install -e '.[bench]'" in text
    doc = json.loads(out.read_text())
    assert set(doc["realtime_factor"]) == {"slalom-dry", "slalom-wet", "dlc-dry"}
    assert all(v > 0 for v in doc["realtime_factor"].values())
    assert doc["commonroad"]["installed"] is False
