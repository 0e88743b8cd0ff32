"""The campaign SPEC: strict parsing, one-line errors that name the key, exit status 2."""
import subprocess
import sys
from pathlib import Path

import pytest

from sim_ecu.campaign.errors import SpecError
from sim_ecu.campaign.spec import parse_spec

REPO = Path(__file__).resolve().parents[2]
GOOD_FAMILY = '[[family]]\nname = "slalom"\ncases = 3\nranges = { mu = [0.3, 1.0] }\n'


def _spec(tmp_path, text: str) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, names", [
    ('nmae = "x"\n' + GOOD_FAMILY, ["unknown key 'nmae'"]),
    ("seeds = 1\n", ["at least one [[family]]"]),
    ('[[family]]\nname = "slalomm"\n', ["family[0].name", "unknown family 'slalomm'", "slalom"]),
    ('[[family]]\nlabel = "x"\n', ["family[0]", "missing key 'name'"]),
    ('[[family]]\nname = "slalom"\ncases = 2\nranges = { muu = [0.3, 1.0] }\n',
     ["family[0] (slalom).ranges", "no parameter 'muu'"]),
    ('[[family]]\nname = "slalom"\ncases = 2\nranges = { mu = [1.0, 0.3] }\n',
     ["ranges.mu", "lo < hi"]),
    ('[[family]]\nname = "slalom"\ncases = 2\nranges = { mu = [0.3, 9.0] }\n',
     ["ranges.mu hi", "outside the parameter's range"]),
    ('[[family]]\nname = "slalom"\ncases = 2\nranges = { mu = [0.3] }\n', ["ranges.mu", "[lo, hi]"]),
    ('[[family]]\nname = "slalom"\ncases = 2\nranges = { mu = { lo = 0.3, hi = 1, scale = "exp" } }\n',
     ["ranges.mu.scale", "'exp'"]),
    ('[[family]]\nname = "slalom"\nranges = { mu = [0.3, 1.0] }\n', ["missing key 'cases'"]),
    ('[[family]]\nname = "slalom"\ncases = 0\nranges = { mu = [0.3, 1.0] }\n', ["cases", ">= 1"]),
    ('[[family]]\nname = "slalom"\ncases = 2.5\nranges = { mu = [0.3, 1.0] }\n', ["cases", "integer"]),
    ('[[family]]\nname = "slalom"\ncases = 4\nlevels = { mu = [0.3, 1.0] }\n', ["cases", "only with `ranges`"]),
    ('[[family]]\nname = "slalom"\ncases = 2\nranges = { mu = [0.3, 1.0] }\nlevels = { payload_kg = [0, 1] }\n',
     ["not both"]),
    ('[[family]]\nname = "slalom"\nlevels = { mu = [0.3, 0.3] }\n', ["levels.mu", "twice"]),
    ('[[family]]\nname = "slalom"\nfixed = { mu = "wet" }\n', ["fixed.mu", "finite number"]),
    ('[[family]]\nname = "slalom"\ncases = 2\nranges = { mu = [0.3, 1.0] }\nfixed = { mu = 0.5 }\n',
     ["fixed.mu", "also sampled"]),
    ('[[family]]\nname = "slalom"\nseeds = [1, 1]\n', ["seeds", "twice"]),
    ('[[family]]\nname = "slalom"\nseeds = -1\n', ["seeds", ">= 1"]),
    ('[[family]]\nname = "slalom"\nwhat = 1\n', ["family[0]", "unknown key 'what'"]),
    ('bus = "yes"\n' + GOOD_FAMILY, ["bus", "true or false"]),
    ('config = "nope.toml"\n' + GOOD_FAMILY, ["config", "no such file"]),
    ('[[family]]\nname = "slalom"\n[[family]]\nname = "slalom"\n', ["label 'slalom'", "two families"]),
    ('[[family]\nname = "slalom"\n', ["not valid TOML"]),
    ('[[family]]\nname = "slalom"\nfaults = "random:Gps@6+2"\n', ["family[0] (slalom).faults", "'Gps'"]),
    ('[[family]]\nname = "slalom"\nfaults = 3\n', ["faults", "fault schedule string"]),
])
def test_a_bad_spec_is_one_line_naming_the_key(tmp_path, text, names):
    with pytest.raises(SpecError) as info:
        parse_spec(_spec(tmp_path, text))
    message = str(info.value)
    assert "\n" not in message and str(tmp_path / "c.toml") in message
    for name in names:
        assert name in message


def test_a_good_spec_parses_into_the_model(tmp_path):
    spec = parse_spec(_spec(tmp_path, (
        'name = "t"\nsample_seed = 3\nseeds = 2\n'
        '[[family]]\nname = "slalom"\ncases = 5\n'
        'ranges = { mu = [0.3, 1.0], noise_scale = { lo = 0.3, hi = 10, scale = "log" } }\n'
        'fixed = { speed_kmh = 80 }\n'
        '[[family]]\nname = "paper-dlc-dry"\nlabel = "dlc-grid"\nseeds = [4]\n'
        'levels = { mu = [0.3, 0.6, 1.0], payload_kg = [0, 300] }\n'
        '[[family]]\nname = "paper-dlc-dry"\n')))
    assert [f.label for f in spec.families] == ["slalom", "dlc-grid", "paper-dlc-dry"]
    lhs, grid, paper = spec.families
    assert lhs.cases == 5 and lhs.seeds == (0, 1) and dict(lhs.ranges)["noise_scale"].log
    assert grid.cases == 6 and grid.seeds == (4,)
    assert paper.cases == 1 and paper.seeds == (0, 1)
    assert spec.runs == 5 * 2 + 6 + 2 and spec.sample_seed == 3 and not spec.bus


def test_the_cli_exits_2_with_one_line_on_a_bad_spec(tmp_path):
    bad = _spec(tmp_path, '[[family]]\nname = "slalom"\ncases = 2\nranges = { muu = [0.3, 1.0] }\n')
    proc = subprocess.run([sys.executable, "-m", "sim_ecu", "campaign", str(bad), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "ranges" in lines[0] and "'muu'" in lines[0]
    assert not (tmp_path / "out").exists()


def test_the_shipped_campaigns_parse():
    smoke = parse_spec(REPO / "campaigns" / "smoke.toml")
    robust = parse_spec(REPO / "campaigns" / "robustness.toml")
    assert 6 <= smoke.runs <= 10
    assert robust.runs >= 200 and all(len(f.seeds) >= 2 for f in robust.families)


def test_common_ranges_go_to_every_sampling_family_and_its_own_keys_win(tmp_path):
    spec = parse_spec(_spec(tmp_path, (
        '[common]\nranges = { mu = [0.3, 1.0], payload_kg = [0, 500] }\nfixed = { noise_scale = 2 }\n'
        '[[family]]\nname = "slalom"\ncases = 4\nranges = { mu = [0.5, 0.9] }\n'
        '[[family]]\nname = "paper-dlc-dry"\n'
        '[[family]]\nname = "paper-slalom-dry"\nlabel = "grid"\nlevels = { payload_kg = [0, 100] }\n')))
    lhs, point, grid = spec.families
    assert dict(lhs.ranges)["mu"].lo == 0.5 and dict(lhs.ranges)["payload_kg"].hi == 500
    assert dict(lhs.fixed) == {"noise_scale": 2.0}
    assert point.ranges == () and dict(point.fixed) == {"noise_scale": 2.0}      # stays a point
    assert grid.ranges == () and dict(grid.fixed) == {"noise_scale": 2.0}
    with pytest.raises(SpecError, match="common: unknown key 'levels'"):
        parse_spec(_spec(tmp_path, '[common]\nlevels = { mu = [1] }\n' + GOOD_FAMILY))
    with pytest.raises(SpecError, match=r"common.ranges: no family of the campaign has a parameter 'muu'"):
        parse_spec(_spec(tmp_path, '[common]\nranges = { muu = [0.3, 1.0] }\n' + GOOD_FAMILY))


def test_the_production_sensor_campaign_and_its_baseline_differ_only_in_the_config():
    """campaigns/production_sensors.toml against its full-IMU twin: the same cases, only the
    estimator configuration differs (and that only in [sensors] absent)."""
    prod = parse_spec(REPO / "campaigns" / "production_sensors.toml")
    base = parse_spec(REPO / "campaigns" / "production_sensors_baseline.toml")
    assert prod.families == base.families and prod.runs == base.runs
    assert prod.config_path.name == "production_sensors.toml"
    assert base.config_path.name == "vehicle_midsize.toml"
    full = (REPO / "config" / "vehicle_midsize.toml").read_text().splitlines()
    lines = prod.config_path.read_text().splitlines()
    body = [line for line in lines if not line.startswith("absent = ")]
    assert body[-len(full):] == full                  # the same file but the header and one line
    assert [line for line in lines if line.startswith("absent = ")] == [
        'absent = ["accel_z", "roll_rate", "pitch_rate"]   # the production sensor set']


def test_the_adversarial_campaign_lies_in_every_family_but_its_truthful_reference():
    from sim_ecu.campaign.case import make_cases
    from sim_ecu.faults import parse_spec as parse_faults

    spec = parse_spec(REPO / "campaigns" / "adversarial.toml")
    lying = [f for f in spec.families if f.faults]
    assert [f.label for f in spec.families if not f.faults] == ["truthful"]
    kinds = {fault.kind for f in lying for fault in parse_faults(f.faults)}
    assert {"random", "freeze", "zero", "ones", "step", "scale", "set"} <= kinds
    cases = make_cases(spec)
    assert all(c.bus for c in cases if c.faults), "a fault schedule is frames: on the bus"
    assert len({c.case_id for c in cases}) == len(cases), "the schedule is part of a case's id"
