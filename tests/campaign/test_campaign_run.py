"""A campaign on Dask (here an in-process LocalCluster, so that a stub family can be patched in):
a raising case is recorded, not fatal; --resume does no work for what DIR already holds."""
import dataclasses
import json
from types import SimpleNamespace

import pandas as pd
import pytest

from sim_ecu.campaign import vocabulary
from sim_ecu.campaign.command import run_campaign
from sim_ecu.campaign.errors import UsageError
from sim_ecu.manoeuvres import get_manoeuvre
from sim_ecu.simulate import simulate

SPEC = '[[family]]\nname = "stub"\nlevels = {{ x = [{levels}] }}\n'


@dataclasses.dataclass(frozen=True)
class _StubScenario:
    x: float
    family: str = "stub"

    def describe(self) -> dict:
        return {"x": self.x}


class _StubFamily:
    """A family as the campaign sees one (name, description, params, build), whichever
    vocabulary is in use."""

    name = "stub"
    description = "a test family"
    params = {"x": SimpleNamespace(unit="1", default=0.0, lo=0.0, hi=1.0, doc="x")}

    def build(self, **values) -> _StubScenario:
        return _StubScenario(float(values.get("x", 0.0)))


@pytest.fixture
def stub(monkeypatch):
    """A family 'stub' with one parameter x: a 2 s double lane change, or an error for x > 0.5.
    Counts the runs."""
    calls = []
    real = vocabulary.run_scenario

    def run_scenario(scenario, *, seed):
        if not isinstance(scenario, _StubScenario):
            return real(scenario, seed=seed)
        calls.append(scenario.x)
        if scenario.x > 0.5:
            raise ValueError(f"x = {scenario.x} is too large\nfor this stub")
        return simulate(dataclasses.replace(get_manoeuvre("dlc-dry"), duration=2.0), seed=seed)

    monkeypatch.setitem(vocabulary.FAMILIES, "stub", _StubFamily())
    monkeypatch.setattr(vocabulary, "run_scenario", run_scenario)
    return calls


def _run(tmp_path, levels: str, **kw) -> int:
    spec = tmp_path / "stub.toml"
    spec.write_text(SPEC.format(levels=levels))
    return run_campaign(spec, tmp_path / "out", workers=1, processes=False, plots=False, quiet=True, **kw)


def test_a_raising_case_is_recorded_and_the_others_scored(tmp_path, stub):
    assert _run(tmp_path, "0.1, 0.9, 0.2") == 0
    df = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert list(df["p_x"]) == [0.1, 0.9, 0.2]          # the SPEC's order, not completion order
    bad = df[df["p_x"] == 0.9].iloc[0]
    assert bad["error"].startswith("ValueError: x = 0.9 is too large for this stub")
    assert "\n" not in bad["error"]
    good = df[df["p_x"] != 0.9]
    assert (good["error"] == "").all() and good["nrms_Vx"].notna().all()
    assert "0.9" in (tmp_path / "out" / "summary.md").read_text().split("## Failed cases")[1]
    assert sorted(stub) == [0.1, 0.2, 0.9]


def test_resume_does_no_work_for_what_dir_holds(tmp_path, stub):
    assert _run(tmp_path, "0.1, 0.2") == 0
    cases = sorted((tmp_path / "out" / "cases").glob("*.json"))
    stamps = [p.stat().st_mtime_ns for p in cases]
    before = pd.read_csv(tmp_path / "out" / "results.csv")
    stub.clear()
    with pytest.raises(UsageError, match="--resume"):
        _run(tmp_path, "0.1, 0.2")
    assert _run(tmp_path, "0.1, 0.2", resume=True) == 0
    assert stub == []                                   # nothing ran
    assert [p.stat().st_mtime_ns for p in cases] == stamps
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "out" / "results.csv"), before)
    assert _run(tmp_path, "0.1, 0.2, 0.3", resume=True) == 0
    assert stub == [0.3]                                # only the new case
    assert len(pd.read_parquet(tmp_path / "out" / "results.parquet")) == 3


def test_the_embedded_cluster_listens_on_loopback_with_one_blas_thread_per_worker():
    import os

    from sim_ecu.campaign.cluster import client

    with client(workers=2, warm=False) as c:
        info = c.scheduler_info()
        env = c.run(lambda: (os.environ.get("OPENBLAS_NUM_THREADS"), os.environ.get("OMP_NUM_THREADS")))
        threads = {w["nthreads"] for w in info["workers"].values()}
    assert info["address"].startswith("tcp://127.0.0.1:")
    assert len(info["workers"]) == 2 and all(a.startswith("tcp://127.0.0.1:") for a in info["workers"])
    assert threads == {1}
    assert set(env.values()) == {("1", "1")}


def test_resume_runs_again_the_cases_whose_file_is_empty_corrupt_or_unscored(tmp_path, stub, capsys):
    """A power cut can leave a renamed case file empty; such a file, one that is not JSON, and a
    JSON without the scored fields hold no result: --resume runs those cases again, and says so."""
    assert _run(tmp_path, "0.1, 0.2, 0.3, 0.4") == 0
    cases = {p.stem: p for p in (tmp_path / "out" / "cases").glob("*.json")}
    by_x = {json.loads(p.read_text())["case"]["params"]["x"]: p for p in cases.values()}
    by_x[0.1].write_text("")
    by_x[0.2].write_text('{"case": {"case_id": "x", "label"')
    by_x[0.3].write_text("{}")
    kept = by_x[0.4].stat().st_mtime_ns
    stub.clear()
    capsys.readouterr()
    assert _run(tmp_path, "0.1, 0.2, 0.3, 0.4", resume=True) == 0
    assert sorted(stub) == [0.1, 0.2, 0.3]
    assert by_x[0.4].stat().st_mtime_ns == kept
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "3 case file(s)" in lines[0] and "running those cases again" in lines[0]
    df = pd.read_parquet(tmp_path / "out" / "results.parquet")
    assert len(df) == 4 and (df["error"] == "").all() and df["nrms_Vx"].notna().all()
    stub.clear()
    assert _run(tmp_path, "0.1, 0.2, 0.3, 0.4", resume=True) == 0 and stub == []
