"""What the long commands show: `sim-ecu validate` without --json (the table on stdout), progress
bars on a terminal (`vehcan.progress`) and plain lines into a pipe, the HIL headline's scoring
note, and the campaign's figures."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _validate(tmp_path, *extra, progress: str | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(REPO))     # this checkout's code, from any directory
    env.pop("VEHCAN_PROGRESS", None)
    if progress is not None:
        env["VEHCAN_PROGRESS"] = progress
    return subprocess.run([sys.executable, "-m", "sim_ecu", "validate", "--car", "vw_egolf",
                           "--manoeuvre", "dlc-dry", "--seeds", "0-1", *extra],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path, env=env)


def test_validate_needs_no_json_and_prints_the_table_with_one_line_per_run(tmp_path):
    proc = _validate(tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith("# Offline validation: ours vs the paper") and "| V_x |" in proc.stdout
    assert list(tmp_path.iterdir()) == []                       # no file written
    assert proc.stderr.splitlines() == ["[1/2] dlc-dry seed 0  (0 s)", "[2/2] dlc-dry seed 1  (1 s)"] \
        or [ln.split("  (")[0] for ln in proc.stderr.splitlines()] == ["[1/2] dlc-dry seed 0",
                                                                       "[2/2] dlc-dry seed 1"]
    assert "\r" not in proc.stderr                               # a log stays clean


def test_validate_draws_a_bar_on_a_terminal(tmp_path):
    proc = _validate(tmp_path, "--json", str(tmp_path / "v.json"), progress="1")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "validate:" in proc.stderr and "/2 [" in proc.stderr and "run/s" in proc.stderr
    assert "[1/2]" not in proc.stderr
    assert (tmp_path / "v.json").stat().st_size > 100


def test_the_campaign_progress_is_a_bar_on_a_terminal_and_lines_in_a_pipe(monkeypatch, capsys):
    from types import SimpleNamespace

    from sim_ecu.campaign.cluster import Progress

    case = SimpleNamespace(label="slalom", seed=3)
    for forced, bar in (("1", True), ("0", False)):
        monkeypatch.setenv("VEHCAN_PROGRESS", forced)
        p = Progress(total=2, skipped=1)
        p.start()
        p.case(case, {"error": "", "cpu_s": 1.0})
        p.case(case, {"error": "ValueError: x"})
        p.close()
        p.close()                                        # twice is fine
        err = capsys.readouterr().err
        assert err.startswith("campaign: 2 cases to run, 1 already in DIR\n")
        assert ("campaign:" in err and "/2 [" in err and "case/s" in err) if bar else True
        assert ("[1/2]" in err) is not bar
        assert "FAILED ValueError: x" in err               # a failure is said in both
        assert p.done == 2 and p.failed == 1


def test_the_hil_headline_says_how_invalid_and_fault_samples_count():
    from sim_ecu.hil import nrms_note
    from sim_ecu.validate import nrms_percent

    import numpy as np

    clean, faulted = nrms_note(False), nrms_note(True)
    assert "flagged invalid counts as 0" in clean and "fault" not in clean
    assert "flagged invalid counts as 0" in faulted and "fault periods are included" in faulted
    # what the note says is what the scorer does: an invalid (NaN) estimate is an estimate of 0
    truth = np.array([1.0, 2.0, 3.0, 4.0])
    assert nrms_percent(truth, np.array([1.0, np.nan, 3.0, 4.0])) == \
        nrms_percent(truth, np.array([1.0, 0.0, 3.0, 4.0]))


@pytest.fixture(scope="module")
def committed():
    import pandas as pd

    df = pd.read_csv(REPO / "campaigns" / "results" / "robustness-results.csv")
    df["error"] = df["error"].astype(object).fillna("")
    return df


def test_worst10_is_a_plot_of_the_ten_worst_cases_not_a_table(committed, tmp_path, monkeypatch):
    import matplotlib.axes

    from sim_ecu.campaign import plots

    tables, scatters = [], []
    monkeypatch.setattr(matplotlib.axes.Axes, "table", lambda *a, **k: tables.append(1))
    real = matplotlib.axes.Axes.scatter
    monkeypatch.setattr(matplotlib.axes.Axes, "scatter",
                        lambda self, *a, **k: scatters.append(len(a[0])) or real(self, *a, **k))
    path = plots.worst_figure(committed, tmp_path / "worst10.png")
    assert path.stat().st_size > 10_000 and tables == []
    assert scatters.count(10) == len(plots.WORST_KINDS)      # each quantity of the ten cases


def test_heatmap_numbers_are_not_covered_by_the_axles_or_the_colour_bar_notes(committed, tmp_path,
                                                                              monkeypatch):
    """Every cell's number is drawn above the dots and the axle lines, on a box of its own; the
    axles' names and the paper's mark are outside the cells."""
    import matplotlib.figure

    from sim_ecu.campaign import plots

    figures = []
    real = matplotlib.figure.Figure.savefig
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig",
                        lambda self, *a, **k: figures.append(self) or real(self, *a, **k))
    assert plots.heatmaps(committed, tmp_path / "h.png").stat().st_size > 10_000
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = figures[0]
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    panels = [ax for ax in fig.axes if ax.get_title()]
    assert len(panels) == 6
    for ax in panels:
        numbers = [t for t in ax.texts if t.get_text().replace(".", "").isdigit()]
        others = [t for t in ax.texts if t not in numbers]
        assert numbers and others == []                  # no axle name inside the panel
        top = max(c.get_zorder() for c in ax.collections + ax.lines)
        assert all(t.get_zorder() > top and t.get_bbox_patch() is not None for t in numbers)
        boxes = [t.get_window_extent(renderer) for t in numbers]
        for i, a in enumerate(boxes):
            assert not any(a.overlaps(b) for b in boxes[i + 1:])
