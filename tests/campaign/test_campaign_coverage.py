"""The campaign's measure of the published 1-sigmas (issue 13, item 8): coverage within 2 sigma and
the std ratio on synthetic traces whose error is known, what is excluded, a 1-sigma the estimator
does not publish, and the summary's pooled numbers on a hand-computed 2-case table."""
import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from sim_ecu.campaign import summary
from sim_ecu.campaign.coverage import (FY_EXCITED_PEAK, Collector, Published, available, coverage,
                                       coverage_row)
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
        assert row[f"n_cover_{q}"] == N, q
        assert row[f"std_ratio_{q}"] == pytest.approx(1.0, rel=1e-12), q


def test_an_error_of_three_sigma_is_never_covered_and_three_times_overconfident():
    rng = np.random.default_rng(2)
    cols = _truth(rng)
    row = coverage_row(cols, _published(cols, 3.0, rng))
    for q in [f"Fy_{w}" for w in WHEELS] + ["Fy_worst", "mass", "slip_RR"]:
        assert row[f"cover2_{q}"] == 0.0, q
        assert row[f"std_ratio_{q}"] == pytest.approx(3.0, rel=1e-12), q


def test_the_coverage_is_the_fraction_within_two_sigma():
    truth = np.zeros(10)
    std = np.ones(10)
    est = np.array([0.5, -1.9, 2.0, -2.0, 2.1, -3.0, 0.0, 1.0, 4.0, -0.1])   # 7 within +-2
    cov, n, ratio = coverage(est, std, np.ones(10, bool), truth)
    assert (cov, n) == (0.7, 10)
    assert ratio == pytest.approx(math.sqrt(np.mean(est**2)))


def test_invalid_and_non_finite_samples_are_excluded():
    truth = np.zeros(8)
    est = np.array([0.0, 0.0, 0.0, 0.0, 9.0, np.nan, 9.0, 9.0])
    std = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0, np.inf, 0.0])
    valid = np.array([True, True, True, True, False, True, True, True])
    assert coverage(est, std, valid, truth) == (1.0, 4, 0.0)
    # a NaN truth is not a sample either, and nothing valid at all is NaN, 0, NaN
    assert coverage(est[:4], std[:4], valid[:4], np.array([0.0, np.nan, 0.0, 0.0]))[1] == 3
    cov, n, ratio = coverage(est, std, np.zeros(8, bool), truth)
    assert n == 0 and math.isnan(cov) and math.isnan(ratio)


def test_a_wheel_whose_fy_is_not_excited_is_not_scored():
    rng = np.random.default_rng(3)
    cols = _truth(rng)
    cols["Fy_RL"] = np.full(N, 0.9 * FY_EXCITED_PEAK)                 # straight-line: barely moves
    pub = _published(cols, 3.0, rng)
    fy = pub["Fy"]
    better = fy.value.copy()
    better[:, 0] = np.column_stack([cols[f"Fy_{w}"] for w in WHEELS])[:, 0]   # FL exact: covered
    row = coverage_row(cols, {"Fy": fy._replace(value=better)})
    assert row["n_cover_Fy_RL"] == 0 and math.isnan(row["cover2_Fy_RL"])
    assert row["cover2_Fy_FL"] == 1.0 and row["cover2_Fy_FR"] == 0.0
    assert row["cover2_Fy_worst"] == 0.0 and row["n_cover_Fy_worst"] == N   # of the wheels scored
    assert "cover2_mass" not in row                                           # not published


def test_the_floor_is_the_summarys_excitation_floor():
    assert FY_EXCITED_PEAK == summary.EXCITED_PEAK["Fy"]


def test_a_quantity_without_a_published_sigma_is_skipped():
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
        vx: float
        vx_valid: bool

    assert [q.name for q in available(Older)] == ["Fy", "mass"]
    collector = Collector(3)
    for k in range(3):
        collector.add(k, Older(fy=np.full(4, 100.0 * k), fy_std=np.full(4, 10.0), fy_valid=np.ones(4, bool),
                               mass=1700.0, mass_std=20.0, mass_valid=k > 0, slip=np.zeros(4),
                               slip_valid=np.ones(4, bool), vx=20.0, vx_valid=True))
    pub = collector.result()
    assert set(pub) == {"Fy", "mass"}
    assert pub["Fy"].value.shape == (3, 4) and pub["Fy"].value[2, 3] == 200.0
    assert pub["mass"].value.shape == (3,) and list(pub["mass"].valid) == [False, True, True]
    row = coverage_row({"mass": np.full(3, 1720.0)}, pub)       # no Fy truth columns: no Fy cells
    assert row == {"cover2_mass": 1.0, "n_cover_mass": 2, "std_ratio_mass": pytest.approx(1.0)}
    # today's Estimates publishes Fy, mass and slip sigmas
    assert {"Fy", "mass", "slip"} <= {q.name for q in available(Estimates)}


def _fake_table() -> pd.DataFrame:
    """Two scored cases of two families, every column `summary.markdown` reads, and coverage cells
    chosen so that the pooled values differ from the means of the per-case ones."""
    base = {"error": "", "seed": 0, "spin_out": False, "lift_off": False, "abs_tc_active": None,
            "abs_tc_pct": math.nan, "cpu_s": 1.0, "spec_params": ""}
    base.update({q.column: 1.0 for q in summary.QUANTITIES})
    base.update({f"max_{k}_{w}": 1000.0 for k in ("Fx", "Fy", "Fz") for w in WHEELS})
    base.update({"max_Vx": 20.0, **{f"invalid_pct_{q}": 0.0 for q in ("fx", "fy", "fz", "mass", "vx")}})
    a = {**base, "case_id": "a", "label": "fam-a", "family": "slalom",
         "cover2_mass": 0.96, "n_cover_mass": 100, "std_ratio_mass": 0.8}
    b = {**base, "case_id": "b", "label": "fam-b", "family": "slalom",
         "cover2_mass": 0.5, "n_cover_mass": 300, "std_ratio_mass": 2.0}
    for i, w in enumerate(WHEELS):          # a: all 0.9 over 100; b: 0.6 over 200, RR not scored
        a.update({f"cover2_Fy_{w}": 0.9, f"n_cover_Fy_{w}": 100, f"std_ratio_Fy_{w}": 1.0})
        b.update({f"cover2_Fy_{w}": 0.6, f"n_cover_Fy_{w}": 200, f"std_ratio_Fy_{w}": 1.5 + i})
    b.update({"cover2_Fy_RR": math.nan, "n_cover_Fy_RR": 0, "std_ratio_Fy_RR": math.nan})
    a.update({"cover2_Fy_worst": 0.9, "n_cover_Fy_worst": 100, "std_ratio_Fy_worst": 1.0})
    b.update({"cover2_Fy_worst": 0.6, "n_cover_Fy_worst": 200, "std_ratio_Fy_worst": 1.5})
    return pd.DataFrame([a, b])


def _row(text: str, name: str) -> list[str]:
    line = next(x for x in text.splitlines() if x.startswith(f"| {name} |"))
    return [c.strip() for c in line.strip("|").split("|")][1:]


def test_the_summary_pools_over_samples_per_quantity_and_family():
    text = summary.markdown(_fake_table(), {"name": "fake"})
    assert "## Overall" in text and "## The ten worst cases" in text      # the sections before
    section = text.split("## Honest uncertainty")[1]
    # mass: (96 + 150) / 400 = 61.5 %; median of 0.96, 0.5; one case of two at 90 %; ratios 0.8, 2.0
    assert _row(section, "mass") == ["61.5 %", "73.0 %", "50 %", "1.40", "2", "400"]
    # Fy, all wheels: (4 * 90 + 3 * 120) / (400 + 600) = 72 %; seven cells, four of them >= 90 %;
    # median of ratios 1, 1, 1, 1, 1.5, 2.5, 3.5 is 1
    assert _row(section, "Fy (all wheels)") == ["72.0 %", "90.0 %", "57 %", "1.00", "7", "1000"]
    assert _row(section, "Fy RR") == ["90.0 %", "90.0 %", "100 %", "1.00", "1", "100"]
    # (90 + 120) / 300 = 70 %
    assert _row(section, "Fy (worst wheel of each case)") == ["70.0 %", "75.0 %", "50 %", "1.25", "2", "300"]
    fy_family = section.split("### Fy (all wheels) per family")[1].split("###")[0]
    assert _row(fy_family, "fam-a") == ["90.0 %", "90.0 %", "100 %", "1.00", "4", "400"]
    assert _row(fy_family, "fam-b") == ["60.0 %", "60.0 %", "0 %", "2.50", "3", "600"]
    mass_family = section.split("### mass per family")[1]
    assert _row(mass_family, "fam-b") == ["50.0 %", "50.0 %", "0 %", "2.00", "1", "300"]


def test_a_table_without_coverage_columns_has_no_such_section():
    table = _fake_table()
    table = table[[c for c in table.columns if "cover" not in c and not c.startswith("std_ratio")]]
    text = summary.markdown(table, {"name": "old"})
    assert "## The ten worst cases" in text and "Honest uncertainty" not in text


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
