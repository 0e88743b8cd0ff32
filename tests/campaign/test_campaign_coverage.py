"""The campaign's measure of the published 1-sigmas: coverage within 2 sigma, the share beyond 3,
the share of the run valid and the std ratio on synthetic traces whose error is known, what is
excluded, a 1-sigma the estimator does not publish (no bound: never covered), and the summary's
pooled numbers on a hand-computed 2-case table."""
import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from sim_ecu.campaign import summary
from sim_ecu.campaign import honesty as honesty_summary
from sim_ecu.campaign.coverage import Collector, Published, available, coverage_row, honesty
from sim_ecu.params import WHEELS
from vehcan.estimators.types import Estimates

N = 400


def _truth(rng) -> dict[str, np.ndarray]:
    """Plant columns: Fy per wheel a few kN, the mass, the slip ratios."""
    t = np.arange(N) * 0.01
    cols = {"t": t, "mass": np.full(N, 1720.0)}
    for i, w in enumerate(WHEELS):
        cols[f"Fy_{w}"] = 3000.0 * np.sin(2 * np.pi * 0.5 * t + i) + rng.normal(0, 50, N)
        cols[f"kappa_{w}"] = 0.02 * np.cos(t + i)
    return cols


def _published(cols, k_sigma: float, rng) -> dict[str, Published]:
    """Estimates off their truth by exactly ``k_sigma`` published sigmas (random sign), all valid."""
    out = {}
    for name, truth, shape in (("Fy", "Fy", (N, 4)), ("mass", "mass", (N,)), ("slip", "kappa", (N, 4))):
        tr = (np.column_stack([cols[f"{truth}_{w}"] for w in WHEELS]) if len(shape) == 2
              else cols[truth])
        std = rng.uniform(0.5, 2.0, shape) * (np.abs(tr).max() * 0.05)
        sign = rng.choice([-1.0, 1.0], shape)
        out[name] = Published(tr + sign * k_sigma * std, std, np.ones(shape, bool))
    return out


def test_an_error_of_one_sigma_is_covered_and_honest():
    rng = np.random.default_rng(1)
    cols = _truth(rng)
    row = coverage_row(cols, _published(cols, 1.0, rng))
    for q in [f"Fy_{w}" for w in WHEELS] + ["Fy_worst", "mass"] + [f"slip_{w}" for w in WHEELS]:
        assert row[f"cover2_{q}"] == 1.0, q
        assert row[f"over3_{q}"] == 0.0, q
        assert row[f"n_valid_{q}"] == N and row[f"valid_pct_{q}"] == 100.0, q
        assert row[f"std_ratio_{q}"] == pytest.approx(1.0, rel=1e-12), q


def test_an_error_of_three_sigma_is_never_covered_and_three_times_overconfident():
    rng = np.random.default_rng(2)
    cols = _truth(rng)
    row = coverage_row(cols, _published(cols, 3.0, rng))
    for q in [f"Fy_{w}" for w in WHEELS] + ["Fy_worst", "mass", "slip_RR"]:
        assert row[f"cover2_{q}"] == 0.0, q
        assert row[f"std_ratio_{q}"] == pytest.approx(3.0, rel=1e-12), q
    row = coverage_row(cols, _published(cols, 2.9, rng))
    assert row["over3_mass"] == 0.0 and row["over3_Fy_FL"] == 0.0 and row["cover2_mass"] == 0.0
    row = coverage_row(cols, _published(cols, 3.1, rng))
    assert row["over3_mass"] == 1.0 and row["over3_Fy_FL"] == 1.0


def test_the_coverage_is_the_fraction_within_two_sigma():
    truth = np.zeros(10)
    std = np.ones(10)
    est = np.array([0.5, -1.9, 2.0, -2.0, 2.1, -3.0, 0.0, 1.0, 4.0, -0.1])   # 7 within +-2
    h = honesty(est, std, np.ones(10, bool), truth)
    assert (h.cover2, h.n_valid, h.over3, h.valid_pct) == (0.7, 10, 0.1, 100.0)   # 4.0: beyond 3
    assert h.std_ratio == pytest.approx(math.sqrt(np.mean(est**2)))


def test_invalid_and_non_finite_samples_are_excluded_and_a_valid_one_without_a_bound_is_never_covered():
    truth = np.zeros(8)
    est = np.array([0.0, 0.0, 0.0, 0.0, 9.0, np.nan, 9.0, 0.0])
    std = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0, np.inf, np.nan])
    valid = np.array([True, True, True, True, False, True, True, True])
    h = honesty(est, std, valid, truth)
    # counted: 0-3 (covered), 6 (infinite sigma: no bound), 7 (no sigma, even though exact)
    assert h.n_valid == 6 and h.cover2 == pytest.approx(4 / 6) and h.over3 == pytest.approx(2 / 6)
    assert h.valid_pct == pytest.approx(100 * 6 / 8)       # the NaN estimate is not out valid
    assert h.std_ratio == 0.0                              # over the bounded samples only
    # a NaN truth is not a sample either, and nothing valid at all is 0 samples, NaN fractions
    assert honesty(est[:4], std[:4], valid[:4], np.array([0.0, np.nan, 0.0, 0.0])).n_valid == 3
    h = honesty(est, std, np.zeros(8, bool), truth)
    assert h.n_valid == 0 and h.valid_pct == 0.0 and math.isnan(h.cover2) and math.isnan(h.over3)


def test_a_quantity_without_a_published_sigma_is_scored_as_unbounded():
    @dataclasses.dataclass(kw_only=True)
    class Older:                     # an Estimates without slip_std and with no mu at all
        fy: np.ndarray
        fy_std: np.ndarray
        fy_valid: np.ndarray
        mass: float
        mass_std: float
        mass_valid: bool
        slip: np.ndarray
        slip_valid: np.ndarray

    assert [q.name for q in available(Older)] == ["Fy", "mass", "slip"]
    collector = Collector(3)
    for k in range(3):
        collector.add(k, Older(fy=np.full(4, 100.0 * k), fy_std=np.full(4, 10.0), fy_valid=np.ones(4, bool),
                               mass=1700.0, mass_std=20.0, mass_valid=k > 0, slip=np.zeros(4),
                               slip_valid=np.ones(4, bool)))
    pub = collector.result()
    assert set(pub) == {"Fy", "mass", "slip"}
    assert pub["Fy"].value.shape == (3, 4) and pub["Fy"].value[2, 3] == 200.0
    assert pub["mass"].value.shape == (3,) and list(pub["mass"].valid) == [False, True, True]
    assert np.isnan(pub["slip"].std).all()
    row = coverage_row({"mass": np.full(3, 1720.0), **{f"kappa_{w}": np.zeros(3) for w in WHEELS}}, pub)
    assert row["cover2_mass"] == 1.0 and row["n_valid_mass"] == 2
    assert row["valid_pct_mass"] == pytest.approx(200 / 3)
    assert row["std_ratio_mass"] == pytest.approx(1.0)
    assert row["cover2_slip_FL"] == 0.0 and row["over3_slip_FL"] == 1.0        # exact, but unbounded
    assert not any(k.endswith("_Fy_FL") for k in row)                          # no Fy truth columns
    # today's Estimates publishes a 1-sigma field beside every scored value
    from sim_ecu.campaign.coverage import PUBLISHED
    assert {q.name for q in available(Estimates)} == {q.name for q in PUBLISHED}
    names = {f.name for f in dataclasses.fields(Estimates)}
    assert all(q.std in names for q in PUBLISHED)


def _fake_table() -> pd.DataFrame:
    """Two scored cases of two families, every column `summary.markdown` reads, and honesty cells
    chosen so that the pooled values differ from the means of the per-case ones."""
    base = {"error": "", "seed": 0, "spin_out": False, "lift_off": False, "abs_tc_active": None,
            "abs_tc_pct": math.nan, "cpu_s": 1.0, "spec_params": ""}
    base.update({q.column: 1.0 for q in summary.QUANTITIES})
    base.update({f"max_{k}_{w}": 1000.0 for k in ("Fx", "Fy", "Fz") for w in WHEELS})
    base.update({"max_Vx": 20.0, **{f"invalid_pct_{q}": 0.0 for q in ("fx", "fy", "fz", "mass", "vx")}})

    def cell(name, n, cover, over3, valid_pct, ratio):
        return {f"n_valid_{name}": n, f"cover2_{name}": cover, f"over3_{name}": over3,
                f"valid_pct_{name}": valid_pct, f"std_ratio_{name}": ratio}

    a = {**base, "case_id": "a", "label": "fam-a", "family": "slalom",
         **cell("mass", 100, 0.96, 0.0, 100.0, 0.8)}
    b = {**base, "case_id": "b", "label": "fam-b", "family": "slalom",
         **cell("mass", 300, 0.5, 0.1, 60.0, 2.0)}
    for i, w in enumerate(WHEELS):          # a: all 0.9 over 100; b: 0.6 over 200, RR none valid
        a.update(cell(f"Fy_{w}", 100, 0.9, 0.01, 50.0, 1.0))
        b.update(cell(f"Fy_{w}", 200, 0.6, 0.02, 40.0, 1.5 + i))
    b.update(cell("Fy_RR", 0, math.nan, math.nan, 0.0, math.nan))
    a.update(cell("Fy_worst", 100, 0.9, 0.01, 50.0, 1.0))
    b.update(cell("Fy_worst", 200, 0.6, 0.02, 40.0, 1.5))
    return pd.DataFrame([a, b])


def _row(text: str, name: str) -> list[str]:
    line = next(x for x in text.splitlines() if x.startswith(f"| {name} |"))
    return [c.strip() for c in line.strip("|").split("|")][1:]


def test_the_summary_pools_over_samples_per_quantity_and_family():
    text = summary.markdown(_fake_table(), {"name": "fake"})
    assert "## Overall" in text and "## The ten worst cases" in text      # the sections before
    section = text.split("## Honest uncertainty")[1]
    # mass: (96 + 150) / 400 = 61.5 %; beyond 3: 30 / 400 = 7.5 %; median valid 80 %; median of
    # 0.96, 0.5; one case of two at 90 %; ratios 0.8, 2.0
    assert _row(section, "mass") == ["61.5 %", "7.50 %", "80.0 %", "73.0 %", "50 %", "1.40", "2", "400"]
    # Fy, all wheels: (4 * 90 + 3 * 120) / (400 + 600) = 72 %; beyond: (4 + 12) / 1000; valid %
    # median of 50 x 4, 40 x 3, 0: 45; seven cells, four of them >= 90 %; ratios' median 1
    assert _row(section, "Fy (all wheels)") == ["72.0 %", "1.60 %", "45.0 %", "90.0 %", "57 %", "1.00", "7", "1000"]
    assert _row(section, "Fy RR") == ["90.0 %", "1.00 %", "25.0 %", "90.0 %", "100 %", "1.00", "1", "100"]
    # (90 + 120) / 300 = 70 %
    assert _row(section, "Fy (worst wheel of each case)")[:2] == ["70.0 %", "1.67 %"]
    cover = section.split("### Per family: within 2 sigma")[1].split("###")[0]
    assert _row(cover, "fam-a") == ["90.0 %", "96.0 %"]          # columns Fy, mass
    assert _row(cover, "fam-b") == ["60.0 %", "50.0 %"]
    valid = section.split("### Per family: % of the run valid")[1].split("###")[0]
    assert _row(valid, "fam-b") == ["40.0 %", "60.0 %"]
    bars = section.split("### Bars")[1]
    assert _row(bars, "mass")[0] == "61.5 % (mass)" and _row(bars, "mass")[-1] == "no"
    # Fy: pooled FL, FR, RL (90 + 120) / 300 = 70 % (RR, only case a counts: 90 %); the worst
    # family fam-b's first wheel
    fy = _row(bars, "Fy")
    assert fy[0] == "70.0 % (FL)" and fy[1] == "60.0 % (fam-b FL)" and fy[-1] == "no"


def test_a_table_without_honesty_columns_has_no_such_section():
    table = _fake_table()
    table = table[[c for c in table.columns if not c.split("_")[0] in
                   ("cover2", "n", "over3", "valid", "std")]]
    text = summary.markdown(table, {"name": "old"})
    assert "## The ten worst cases" in text and "Honest uncertainty" not in text


def test_the_bars_are_the_documented_ones():
    assert honesty_summary.COVER_BAR == 0.9 and honesty_summary.OVER3_BAR == 0.01
    assert honesty_summary.VALID_PCT_BAR == {"Fx": 90.0, "Fz": 90.0, "Vx": 90.0, "mass": 90.0,
                                             "Fy": 80.0}


def test_the_final_mass_is_reported_signed_with_its_published_1_sigma():
    from sim_ecu.campaign.scoring import final_mass

    n = 5
    truth = {"mass": np.full(n, 2000.0)}
    mass = Published(value=np.linspace(1720.0, 2040.0, n), std=np.full(n, 15.0),
                     valid=np.ones(n, bool))
    out = final_mass(truth, {"mass": mass})
    assert out["mass_error_final_signed_pct"] == pytest.approx(2.0)
    assert out["mass_std_final_pct"] == pytest.approx(0.75)
    nothing = final_mass(truth, {})
    assert all(np.isnan(v) for v in nothing.values())
