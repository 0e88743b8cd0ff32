"""`vehcan plot`: the figures of a replay output (every format) and of a real log, their
invalid spans, and its errors."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from vehcan.cli import main as vehcan_main

pytest.importorskip("matplotlib")

PAGES = ("", "-forces", "-speed", "-mass", "-inputs")


def _pages(out):
    return [out.with_name(out.stem + page + out.suffix) for page in PAGES]


def test_plot_of_a_csv_writes_the_overview_and_a_png_per_topic(outputs, tmp_path, capsys):
    out = tmp_path / "p.png"
    assert vehcan_main(["plot", str(outputs[".csv"][0]), "--out", str(out)]) == 0
    for page in _pages(out):
        data = page.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, page
    assert "400 samples" in capsys.readouterr().out


def test_plot_as_svg_keeps_its_text_and_labels_the_invalid_spans(outputs, tmp_path):
    out = tmp_path / "p.svg"
    assert vehcan_main(["plot", str(outputs[".csv"][0]), "--out", str(out)]) == 0
    forces = (tmp_path / "p-forces.svg").read_text()
    assert forces.startswith("<?xml") and "Fz_FL [kN]" in forces and "1-sigma band" in forces
    assert "t [s]" in (tmp_path / "p-speed.svg").read_text()
    assert "mass 1-sigma [%]" in (tmp_path / "p-mass.svg").read_text()


@pytest.mark.parametrize("suffix", [".parquet", ".mf4"])
def test_plot_reads_every_output_format(outputs, tmp_path, suffix):
    if suffix not in outputs:
        pytest.skip("asammdf is not installed (pip install 'vehcan[mf4]')")
    out = tmp_path / "p.png"
    assert vehcan_main(["plot", str(outputs[suffix][0]), "--out", str(out)]) == 0
    assert all(p.stat().st_size > 20_000 for p in _pages(out))


def test_the_figures_shade_invalid_spans_with_a_legend_entry(outputs):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vehcan.plot.data import Table, load
    from vehcan.plot.figures import forces, speed

    table = load(outputs[".csv"][0])
    dropout = table["Fx_FL_valid"].copy()
    dropout[100:150] = False                               # 0.5 s of Fx_FL not valid
    table = Table({**table.columns, "Fx_FL_valid": dropout}, table.units)
    fig = forces(plt, table)
    a = fig.axes[0]
    assert a.get_ylabel() == "Fx_FL [kN]"
    labels = a.get_legend_handles_labels()[1]
    assert labels.count("invalid") == 1 and "Fx_FL" in labels and "1-sigma band" in labels
    shaded = [p for p in a.patches if p.get_label() == "invalid"]
    start, width = shaded[0].get_x(), shaded[0].get_width()
    assert (start, start + width) == pytest.approx((table.t[100], table.t[150]), abs=1e-6)
    assert "invalid" not in fig.axes[1].get_legend_handles_labels()[1]    # Fx_FR valid throughout
    fig = speed(plt, table)
    assert "Vx (estimate)" in fig.axes[0].get_legend_handles_labels()[1]
    plt.close("all")
    from vehcan.plot.draw import spans

    t = np.arange(6) * 0.01
    found = spans(t, np.array([0, 1, 1, 0, 1, 0], bool))        # each sample stands for 10 ms
    assert np.allclose(found, [(0.01, 0.03), (0.04, 0.05)])


def test_plot_of_a_real_log_replays_it_on_the_fly(kona_log, tmp_path, capsys):
    pytest.importorskip("opendbc")
    out = tmp_path / "kona.png"
    assert vehcan_main(["plot", str(kona_log), "--car", "hyundai_kona_ev", "--channel", "can1",
                        "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "replayed" in captured.err and "samples" in captured.out
    assert all(p.stat().st_size > 20_000 for p in _pages(out))


def test_plot_without_matplotlib_is_one_line_naming_the_extra(outputs, tmp_path):
    code = ("import sys; sys.modules['matplotlib'] = None; from vehcan.cli import main; "
            f"sys.exit(main(['plot', {str(outputs['.csv'][0])!r}, '--out', "
            f"{str(tmp_path / 'p.png')!r}]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 1 and proc.stderr.count("\n") == 1
    assert "pip install 'vehcan[plot]'" in proc.stderr


def test_plot_errors_are_one_line(outputs, tmp_path, capsys):
    assert vehcan_main(["plot", str(outputs[".csv"][0]), "--out", str(tmp_path / "p.pdf")]) == 1
    assert ".png or .svg" in capsys.readouterr().err
    assert vehcan_main(["plot", "/etc/passwd", "--out", str(tmp_path / "p.png")]) == 1
    assert "not a CAN log vehcan reads" in capsys.readouterr().err
    assert vehcan_main(["plot", str(tmp_path / "none.csv"), "--out", str(tmp_path / "p.png")]) == 1
    assert "no such file" in capsys.readouterr().err
