"""`vehcan replay --out` by suffix (.csv with units, .parquet, .mf4), the log-path errors, the
progress bar, the daemon without asammdf, and check-log's wrong-bus hint."""
from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest

from vehcan.cli import main as vehcan_main
from vehcan.outputs import COLUMNS, UNITS
from vehcan.outputs_read import read_output


def test_the_csv_has_a_row_of_si_units_under_its_names(outputs):
    path, result = outputs[".csv"]
    rows = list(csv.reader(open(path)))
    assert rows[0] == COLUMNS
    units = dict(zip(rows[0], rows[1]))
    assert units["t"] == "s" and units["Fx_FL"] == units["Fy_RR_std"] == "N"
    assert units["mass"] == units["mass_std"] == "kg" and units["Vx"] == units["v_wheel_FL"] == "m/s"
    assert units["roll"] == "rad" and units["slip_FL"] == units["mu"] == "1"
    assert units["Fz_RL_valid"] == units["mu_valid"] == units["gyro_valid"] == "bool"
    assert len(rows) - 2 == result.samples == 400
    data = np.array(rows[2:], dtype=float)            # every value a number (nan allowed)
    flags = data[:, [i for i, c in enumerate(COLUMNS) if units[c] == "bool"]]
    assert set(np.unique(flags)) <= {0.0, 1.0}
    # every estimate has its 1-sigma and validity beside it, mu-hat too
    for name in ("Fx_FL", "Fy_RR", "Fz_FR", "slip_RL", "mass", "Vx", "roll", "pitch", "mu"):
        assert f"{name}_valid" in COLUMNS and f"{name}_std" in COLUMNS


def test_the_wheel_speeds_are_the_car_speed_when_rolling_straight(outputs):
    """The inputs written beside the estimates: omega * r_dyn is V_x within a few % at speed."""
    columns, _ = read_output(outputs[".csv"][0])
    rolling = columns["Vx_valid"] & (columns["Vx"] > 5.0)
    assert rolling.sum() > 100
    mean_wheel = np.mean([columns[f"v_wheel_{w}"] for w in ("FL", "FR", "RL", "RR")], axis=0)
    assert np.median(np.abs(mean_wheel[rolling] / columns["Vx"][rolling] - 1.0)) < 0.05


def test_the_parquet_opens_in_pandas_with_the_columns_and_units(outputs):
    pd = pytest.importorskip("pandas")
    pq = pytest.importorskip("pyarrow.parquet")
    path, result = outputs[".parquet"]
    frame = pd.read_parquet(path)
    assert list(frame.columns) == COLUMNS and len(frame) == result.samples
    assert frame["Fx_FL_valid"].dtype == bool and frame["sample_counter"].dtype == np.int64
    schema = pq.read_schema(path)
    assert schema.field("Fz_FL").metadata[b"unit"] == b"N"
    assert b"vehcan.units" in schema.metadata
    csv_columns, _ = read_output(outputs[".csv"][0])
    valid = frame["Fx_FL_valid"].to_numpy()
    np.testing.assert_allclose(frame["Fx_FL"].to_numpy()[valid], csv_columns["Fx_FL"][valid],
                               rtol=1e-5)


def test_the_mf4_opens_in_asammdf_with_units_and_a_channel_per_validity(outputs):
    asammdf = pytest.importorskip("asammdf")
    path, result = outputs[".mf4"]
    with asammdf.MDF(str(path)) as mdf:
        fx = mdf.get("Fx_FL")
        assert fx.unit == "N" and len(fx.samples) == result.samples
        assert mdf.get("mass").unit == "kg" and mdf.get("Vx_std").unit == "m/s"
        valid = mdf.get("Fx_FL_valid")                 # its own channel
        assert set(np.unique(valid.samples)) <= {0, 1} and valid.samples.any()
        np.testing.assert_allclose(fx.timestamps, np.arange(result.samples) * 0.01, atol=1e-9)
    columns, units = read_output(path)
    assert units["Fz_RR"] == "N" and columns["Fz_RR_valid"].dtype == bool


def test_a_missing_output_package_is_one_line_naming_the_extra(own_log, tmp_path):
    code = ("import sys; sys.modules['asammdf'] = None; from vehcan.cli import main; "
            f"sys.exit(main(['replay', {str(own_log)!r}, '--out', {str(tmp_path / 'e.mf4')!r}]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 1
    assert proc.stderr.strip().count("\n") == 0
    assert "pip install 'vehcan[mf4]'" in proc.stderr and not (tmp_path / "e.mf4").exists()


def test_an_output_suffix_vehcan_does_not_write_is_refused_before_the_work(own_log, tmp_path,
                                                                          capsys):
    assert vehcan_main(["replay", str(own_log), "--out", str(tmp_path / "e.xlsx")]) == 1
    assert ".csv, .parquet or .mf4" in capsys.readouterr().err


def test_a_file_that_is_no_can_log_is_one_clear_line(capsys):
    assert vehcan_main(["replay", "/etc/passwd", "--out", "/tmp/never-written.csv"]) == 1
    err = capsys.readouterr().err
    assert err == ("vehcan: error: /etc/passwd: not a CAN log vehcan reads (candump -L .log, "
                   ".asc, .blf, .csv, .trc, ...)\n")


def test_a_missing_log_is_reported_before_the_estimator_is_imported(tmp_path):
    """The check comes before the imports of the replay (seconds on a loaded machine)."""
    code = ("import sys; from vehcan.cli import main; "
            f"rc = main(['replay', {str(tmp_path / 'none.log')!r}, '--out', "
            f"{str(tmp_path / 'e.csv')!r}]); "
            "print(rc, 'vehcan.replay' in sys.modules, 'numpy' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.stdout.split() == ["1", "False", "False"]
    assert "none.log: no such log file" in proc.stderr


def test_replay_shows_progress_on_a_terminal_only(own_log, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("VEHCAN_PROGRESS", "1")             # as on a terminal
    assert vehcan_main(["replay", str(own_log), "--out", str(tmp_path / "a.csv")]) == 0
    assert "replay" in capsys.readouterr().err
    monkeypatch.setenv("VEHCAN_PROGRESS", "0")             # as into a pipe or the journal
    assert vehcan_main(["replay", str(own_log), "--out", str(tmp_path / "b.csv")]) == 0
    assert capsys.readouterr().err == ""
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_the_daemon_runs_without_importing_asammdf():
    """`vehcan run`'s own path (the CLI's run entry, python-can, the bus, the loop): python-can
    imports asammdf at `import can` when installed; the daemon keeps it out, and runs."""
    pytest.importorskip("asammdf")                          # otherwise nothing to keep out
    code = ("import sys; from vehcan.cli import main; "
            "rc = main(['run', '--interface', 'virtual', '--channel', 'no-asammdf', "
            "'--max-seconds', '0.2', '--state-dir', 'none', '--quiet']); "
            "import can.io.mf4; "
            "print(rc, 'can' in sys.modules, sys.modules.get('asammdf') is not None, "
            "can.io.mf4.asammdf is None)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.stdout.split() == ["0", "True", "False", "True"], proc.stderr


def test_check_log_hints_at_the_wrong_bus_when_most_frames_fail(own_log, capsys):
    pytest.importorskip("opendbc")
    from sim_ecu.cli import main as sim_main

    assert sim_main(["check-log", "--car", "vw_egolf", str(own_log)]) == 1
    out = capsys.readouterr().out
    assert "is this the car's own bus? vehcan's own sensor bus needs no --car" in out


def test_the_wrong_bus_hint_stays_quiet_on_a_few_failures():
    from sim_ecu.car_bus import wrong_bus_hint

    assert wrong_bus_hint({"frames": 1000, "decode_errors": 0, "checksum_failures": 3}) == ""
    assert wrong_bus_hint({"frames": 0, "decode_errors": 0, "checksum_failures": 0}) == ""
    assert "own bus" in wrong_bus_hint({"frames": 100, "decode_errors": 10,
                                        "checksum_failures": 80})


def test_the_units_cover_every_column():
    assert set(UNITS) == set(COLUMNS) and len(COLUMNS) == len(set(COLUMNS))
