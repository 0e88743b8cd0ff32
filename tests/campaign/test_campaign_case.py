"""One case: deterministic, the paper's manoeuvres reproduce `sim-ecu validate` exactly, the bus
path costs little, the key tells cases apart, and the flags mean what they say."""
import math

import numpy as np
import pytest

from sim_ecu.campaign.case import build_case, run_case
from sim_ecu.campaign.scoring import flags, mass_flags
from sim_ecu.params import WHEELS
from sim_ecu.validate import validate

TIMING = {"cpu_s", "wall_s", "worker"}


def _case(family="paper-dlc-dry", seed=0, bus=False, **params):
    return build_case(label=family, family=family, params=params, seed=seed, bus=bus, config_text=None)


def _same(a: dict, b: dict) -> bool:
    keys = (set(a) | set(b)) - TIMING
    return all(a.get(k) == b.get(k) or (isinstance(a.get(k), float) and math.isnan(a[k])
                                        and math.isnan(b[k])) for k in keys)


def test_a_case_is_deterministic():
    case = _case("slalom", seed=3, mu=0.7, payload_kg=250.0, payload_x=-1.0, noise_scale=2.0)
    first, second = run_case(case), run_case(case)
    assert first["error"] == "" and _same(first, second)
    assert first["mass_true_kg"] == pytest.approx(1720.0 + 250.0)


@pytest.mark.parametrize("name", ["slalom-dry", "slalom-wet", "dlc-dry"])
def test_the_paper_manoeuvres_as_cases_reproduce_validate_exactly(name):
    doc = validate([name], [1])["manoeuvres"][name]        # one seed: its mean is that run
    row = run_case(_case(f"paper-{name}", seed=1))
    assert row["error"] == ""
    for label in ("Fx", "Fy", "Fz"):
        for w in WHEELS:
            assert row[f"nrms_{label}_{w}"] == doc["nrms_percent"][label][w]
    assert row["nrms_Vx"] == doc["nrms_percent"]["Vx"]
    assert row["nrms_Vx_baseline"] == doc["nrms_percent"]["Vx_baseline"]
    assert row["mass_error_percent"] == doc["mass_error_percent"]
    assert row["mass_converge_s"] == doc["mass_converge_s"]


def test_through_the_bus_codec_the_scores_move_by_quantisation_only():
    direct = run_case(_case("paper-slalom-dry"))
    bus = run_case(_case("paper-slalom-dry", bus=True))
    assert bus["error"] == "" and bus["case_id"] != direct["case_id"]
    diffs = {k: abs(bus[k] - direct[k]) for k in direct if k.startswith("nrms_")}
    assert max(diffs.values()) < 0.3, diffs          # design §5: quantisation < 0.3 pp of NRMS
    assert max(diffs.values()) > 0.0                 # it did go through the codec


def test_the_key_tells_cases_apart():
    base = _case("slalom", mu=0.5)
    assert base.case_id == _case("slalom", mu=0.5).case_id
    others = [_case("slalom", mu=0.51), _case("slalom", mu=0.5, seed=1), _case("paper-dlc-dry", mu=0.5),
              _case("slalom", mu=0.5, bus=True),
              build_case(label="x", family="slalom", params={"mu": 0.5}, seed=0, bus=False,
                         config_text="# another config\n"),
              build_case(label="x", family="slalom", params={"mu": 0.5}, seed=0, bus=False,
                         config_text=None, code="0" * 16)]
    assert len({base.case_id} | {c.case_id for c in others}) == 1 + len(others)
    # the default value spelt out is the same case
    assert _case("slalom", mu=0.5, speed_kmh=55.0).case_id == base.case_id


def test_a_case_that_raises_is_a_row_with_its_error():
    case = _case("slalom", mu=0.5)
    bad = build_case(label="x", family="slalom", params={"mu": 0.5}, seed=0, bus=False,
                     config_text="[vehicle]\nmass_nominal = 'heavy'\n")
    row = run_case(bad)
    assert row["error"] and "\n" not in row["error"] and row["case_id"] == bad.case_id
    assert "nrms_Vx" not in row and row["cpu_s"] >= 0.0
    assert case.case_id != bad.case_id


def _columns(n=200, u=20.0, v=0.0, r=0.0, fz=4000.0, mu=1.0, limited=None):
    c = {"t": np.arange(n) * 0.01, "u": np.full(n, u), "v": np.asarray(v, float) * np.ones(n),
         "r": np.asarray(r, float) * np.ones(n), "ay": np.zeros(n), "mass": np.full(n, 1520.0),
         "mu": np.full(n, mu)}
    for w in WHEELS:
        c[f"Fz_{w}"] = np.asarray(fz, float) * np.ones(n)
        if limited is not None:
            c[f"slip_limited_{w}"] = np.asarray(limited, float) * np.ones(n)
    return c


VALID = {q: np.ones(200, bool) for q in ("mass", "vx", "vx_baseline")} | \
        {q: np.ones((200, 4), bool) for q in ("fx", "fy", "fz", "slip")}


def test_the_flags():
    calm = flags(_columns(), VALID)
    assert not calm["spin_out"] and not calm["lift_off"] and math.isnan(calm["abs_tc_pct"])
    assert calm["abs_tc_active"] is None and calm["invalid_pct_fx"] == 0.0
    # 12 deg of body slip
    assert flags(_columns(v=20.0 * math.tan(math.radians(12))), VALID)["spin_out"]
    # yaw rate at twice what mu g / u allows, for 0.6 s (60 samples) and for 0.3 s
    r_spin = 2.0 * 9.81 / 20.0
    held = np.where(np.arange(200) < 60, r_spin, 0.0)
    brief = np.where(np.arange(200) < 30, r_spin, 0.0)
    assert flags(_columns(r=held), VALID)["spin_out"]
    assert not flags(_columns(r=brief), VALID)["spin_out"]
    # on ice the same yaw rate is a spin
    assert flags(_columns(r=np.where(np.arange(200) < 60, 0.3 * r_spin, 0.0), mu=0.2), VALID)["spin_out"]
    lifted = flags(_columns(fz=np.where(np.arange(200) == 50, 20.0, 4000.0)), VALID)
    assert lifted["lift_off"] and lifted["min_Fz_N"] == 20.0
    abs_tc = flags(_columns(limited=np.arange(200) < 50), VALID)
    assert abs_tc["abs_tc_active"] and abs_tc["abs_tc_pct"] == 25.0
    half = dict(VALID, fy=np.column_stack([np.arange(200) < 100] + [np.ones(200, bool)] * 3))
    assert flags(_columns(), half)["invalid_pct_fy"] == 12.5


def _trace_mass(values):
    return type("T", (), {"mass": np.asarray(values, float)})()


def test_the_mass_flags():
    """The mass bars: the straight phase that excites the mass, the mass over a spin-out
    (and 2 s after it), the final converged flag."""
    n = 400
    ax = np.where((np.arange(n) >= 100) & (np.arange(n) < 250), 2.0, 0.0)    # 1.5 s at 2 m/s^2
    cols = _columns(n) | {"ax": ax}
    converged = dict(VALID, mass_converged=np.arange(n) > 300)
    row = mass_flags(cols, _trace_mass(np.full(n, 1520.0)), converged, spun=False)
    assert row["straight_ax_phase_s"] == pytest.approx(1.5) and row["mass_converged_final"] is True
    assert math.isnan(row["spin_mass_shift_pct"])
    # turning (a_y 1 m/s^2) or a slip limiter acting: no straight phase
    turning = mass_flags(cols | {"ay": np.ones(n)}, _trace_mass(np.full(n, 1520.0)), VALID, spun=False)
    assert turning["straight_ax_phase_s"] == 0.0 and turning["mass_converged_final"] is None
    limited = _columns(n, limited=np.ones(n)) | {"ax": ax}
    assert mass_flags(limited, _trace_mass(np.full(n, 1520.0)), VALID, spun=False)["straight_ax_phase_s"] == 0.0
    # 12 deg of body slip over samples 100..149; the mass learns 15.2 kg (1 %) inside the
    # episode and 15.2 kg more 1 s after it
    v = np.where((np.arange(n) >= 100) & (np.arange(n) < 150), 20.0 * math.tan(math.radians(12)), 0.0)
    mass = 1520.0 + 15.2 * (np.arange(n) >= 120) + 15.2 * (np.arange(n) >= 250)
    spun = mass_flags(_columns(n, v=v) | {"ax": np.zeros(n)}, _trace_mass(mass), VALID, spun=True)
    assert spun["spin_mass_shift_pct"] == pytest.approx(1.0)
    assert spun["spin_mass_shift_after_pct"] == pytest.approx(2.0)


def test_the_spin_episodes_leave_out_what_is_learnt_between_them():
    """Two slides (samples 50-59 and 300-309) with 1 % learnt between them, 0.3 % inside the
    second; a brief yaw excess (0.2 s, below the hold time) is no episode."""
    n = 500
    k = np.arange(n)
    v = np.where(((k >= 50) & (k < 60)) | ((k >= 300) & (k < 310)), 20.0 * math.tan(math.radians(12)), 0.0)
    mass = 1520.0 + 15.2 * (k >= 150) + 4.56 * (k >= 305)
    r = np.where((k >= 400) & (k < 420), 2.0 * 9.81 / 20.0, 0.0)
    row = mass_flags(_columns(n, v=v, r=r) | {"ax": np.zeros(n)}, _trace_mass(mass), VALID, spun=True)
    assert row["spin_mass_shift_pct"] == pytest.approx(0.3)


def test_the_vx_bound_is_the_aided_filters_default():
    from sim_ecu.campaign.scoring import VX_BOUND_ABS, VX_BOUND_REL
    from vehcan.estimators.velocity_aided import AidedVelocityConfig

    c = AidedVelocityConfig()
    assert (VX_BOUND_ABS, VX_BOUND_REL) == (c.std_abs, c.std_rel)


def test_valid_but_wrong_vx_is_counted_against_its_bound():
    from sim_ecu.campaign.scoring import vx_flags

    n = 200
    cols = _columns(n)                                          # u = 20 m/s: bound 2 x 0.4 m/s
    est = np.full(n, 20.0)
    est[:50] = 21.0                                             # 1 m/s off: outside
    est[50:100] = 20.7                                          # inside
    vx_valid = np.ones(n, bool)
    vx_valid[150:] = False                                      # invalid: not counted
    row = vx_flags(cols, type("T", (), {"vx": est})(), dict(VALID, vx=vx_valid))
    assert row["n_vx_valid"] == 150 and row["vx_outside_pct"] == pytest.approx(100.0 / 3.0)
    none = vx_flags(cols, type("T", (), {"vx": est})(), dict(VALID, vx=np.zeros(n, bool)))
    assert none["n_vx_valid"] == 0 and math.isnan(none["vx_outside_pct"])


def test_the_robustness_bars_count_what_misses_its_bar():
    import pandas as pd

    from sim_ecu.campaign.acceptance import acceptance_lines
    from sim_ecu.campaign.summary import PAPER_WORST

    rows = []
    for i, (fx, mass, conv, spun, straight) in enumerate(
            [(1.0, 0.5, True, False, 3.0), (6.0, 2.5, True, False, 3.0), (2.0, 1.6, False, False, 0.0),
             (1.5, 3.0, False, True, 0.0)]):
        row = {"spin_out": spun, "straight_ax_phase_s": straight, "mass_error_percent": mass,
               "mass_converged_final": conv, "nrms_Vx": 1.0, "max_Vx": 20.0,
               "spin_mass_shift_pct": 0.5 if spun else math.nan,
               "spin_mass_shift_after_pct": 0.5 if spun else math.nan}
        for kind in ("Fx", "Fy", "Fz"):
            for w in WHEELS:
                row[f"nrms_{kind}_{w}"], row[f"max_{kind}_{w}"] = (fx if kind == "Fx" else 1.0), 1000.0
        rows.append(row)
    text = "\n".join(acceptance_lines(pd.DataFrame(rows), PAPER_WORST))
    assert "| every case: Fx worst wheel | 5.2 | cases over 1 of 3, worst 6.00 | no |" in text
    assert "| every case: Fy worst wheel | 13.63 | cases over 0 of 3, worst 1.00 | yes |" in text
    # the case without a straight phase does not count for the mass bar, the spun one not at all
    assert "friction limit | 1.49 | cases over 1 of 2, worst 2.50 | no |" in text
    assert "| 0 | 1 of 2 cases more than 2 % off; converged at the end in 2 of 4 | no |" in text
    assert "| spun: |mass change| over the episode, points | 0.3 | cases over 1 of 1, worst 0.50 | no |" in text
    assert "not estimated by vehcan" in text


def test_the_benchmark_cases_build():
    from sim_ecu.campaign.bench import bench_cases

    cases = bench_cases(3)
    assert len({c.case_id for c in cases}) == 3 and all(c.family == "slalom" for c in cases)
