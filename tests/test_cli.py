"""The sim-ecu and vehcan command lines, run as a user runs them (separate processes)."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest

REQUIRED = ("t u v w p q r phi theta psi delta_sw delta_FL delta_FR ax_m ay_m az_m wx_m wy_m wz_m "
            "mass mu").split()
PER_WHEEL = ("T", "omega", "Fx", "Fy", "Fz", "kappa", "alpha")


def run(*args):
    return subprocess.run([sys.executable, "-m", "sim_ecu", *args], capture_output=True, text=True,
                          timeout=300)


def test_manoeuvres_lists_each_on_one_line():
    res = run("manoeuvres")
    assert res.returncode == 0
    names = [line.split()[0] for line in res.stdout.splitlines()]
    assert names == ["slalom-dry", "slalom-wet", "dlc-dry", "parked", "step-steer", "accel-brake"]


def test_simulate_writes_the_csv(tmp_path):
    out = tmp_path / "run.csv"
    res = run("simulate", "--manoeuvre", "slalom-wet", "--seed", "2", "--out", str(out))
    assert res.returncode == 0, res.stderr
    with open(out) as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    for name in REQUIRED:
        assert name in header
    for q in PER_WHEEL:
        for w in ("FL", "FR", "RL", "RR"):
            assert f"{q}_{w}" in header
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (1501, len(header))
    assert np.all(np.isfinite(data))
    t = data[:, header.index("t")]
    np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-9)
    assert "slalom-wet" in res.stdout


@pytest.mark.parametrize("args, needle", [
    (("simulate", "--manoeuvre", "moon-landing", "--out", "x.csv"), "valid: slalom-dry"),
    (("simulate", "--manoeuvre", "dlc-dry", "--out", "/no/such/dir/x.csv"), "/no/such/dir"),
    (("simulate", "--manoeuvre", "dlc-dry", "--out", "x.csv", "--seed", "-3"), "seed"),
    (("simulate", "--manoeuvre", "dlc-dry", "--out", "x.csv", "--frobnicate"), "--frobnicate"),
    (("fly",), "choose from"),
])
def test_bad_input_is_one_line_without_traceback(tmp_path, args, needle):
    res = subprocess.run([sys.executable, "-m", "sim_ecu", *args], capture_output=True, text=True,
                         cwd=tmp_path, timeout=300)
    assert res.returncode != 0
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert needle in lines[0]
    assert "Traceback" not in res.stderr


def test_bench_writes_realtime_factors(tmp_path):
    out = tmp_path / "bench.json"
    res = run("bench", "--repeats", "1", "--json", str(out))
    assert res.returncode == 0, res.stderr
    doc = json.loads(out.read_text())
    assert set(doc["realtime_factor"]) == {"slalom-dry", "slalom-wet", "dlc-dry"}
    assert all(v > 0 for v in doc["realtime_factor"].values())
    assert "x real time" in res.stdout


def test_vehicle_prints_the_derived_figures():
    res = run("vehicle")
    assert res.returncode == 0
    assert "roll gradient" in res.stdout and "sum 16873.2" in res.stdout


def test_vehcan_entry_point_reports_its_version():
    res = subprocess.run([sys.executable, "-m", "vehcan.cli", "--version"], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0 and res.stdout.startswith("vehcan ")


def test_validate_writes_the_paper_shaped_json(tmp_path):
    out, md = tmp_path / "r.json", tmp_path / "r.md"
    res = run("validate", "--manoeuvre", "dlc-dry", "--seeds", "0", "--json", str(out),
              "--markdown", str(md))
    assert res.returncode == 0, res.stderr
    doc = json.loads(out.read_text())
    assert doc["seeds"] == [0]
    row = doc["manoeuvres"]["dlc-dry"]
    for force in ("Fx", "Fy", "Fz"):
        assert set(row["nrms_percent"][force]) == {"FL", "FR", "RL", "RR"}
        assert set(row["worst"]["nrms_percent"][force]) == {"FL", "FR", "RL", "RR"}
        assert set(row["max"][force]) == {"FL", "FR", "RL", "RR"}
    for key in ("Vx", "Vx_baseline"):
        assert row["nrms_percent"][key] > 0
    assert {"mass_error_percent", "mass_converge_s"} <= set(row)
    assert "NRMS paper" in md.read_text()
