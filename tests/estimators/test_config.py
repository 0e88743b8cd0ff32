from pathlib import Path

import pytest

from vehcan.config import DEFAULT_CONFIG, ConfigError, load_config
from vehcan.estimators.mass import MassConfig


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    text = DEFAULT_CONFIG.read_text()
    assert old in text
    path = tmp_path / "c.toml"
    path.write_text(text.replace(old, new))
    return path


def test_shipped_config_loads_and_has_no_tyre_or_road_data():
    import re
    import tomllib

    cfg = load_config()
    raw = tomllib.loads(DEFAULT_CONFIG.read_text())
    keys = [k for table in raw.values() for k in table]
    for key in keys:
        assert not re.match(r"^[PQR][A-Z]{2}\d", key), key          # MF coefficients
        assert "mu" not in key.split("_") and "friction" not in key, key
    assert cfg.vehicle.mass_nominal == 1720.0


def test_misspelt_key_is_named(tmp_path):
    with pytest.raises(ConfigError, match="cg_heigth"):
        load_config(_variant(tmp_path, "cg_height = ", "cg_heigth = "))


def test_missing_and_bad_values_are_named(tmp_path):
    with pytest.raises(ConfigError, match="wheel_inertia is missing"):
        load_config(_variant(tmp_path, "wheel_inertia = 1.0", "# gone"))
    with pytest.raises(ConfigError, match="track_front"):
        load_config(_variant(tmp_path, "track_front = 1.50", "track_front = -1.5"))
    with pytest.raises(ConfigError, match="must be a number"):
        load_config(_variant(tmp_path, "track_rear = 1.50", 'track_rear = "wide"'))


def test_tuning_overrides_are_checked(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(DEFAULT_CONFIG.read_text() + "\n[tuning.mass]\nhighpass_hz = 0.25\n")
    cfg = load_config(path)
    assert cfg.tuning_for("mass", MassConfig).highpass_hz == 0.25
    path.write_text(DEFAULT_CONFIG.read_text() + "\n[tuning.mass]\nhighpas_hz = 0.25\n")
    with pytest.raises(ConfigError, match="highpas_hz"):
        load_config(path).tuning_for("mass", MassConfig)


def test_check_config_cli_names_a_misspelt_key(tmp_path):
    import subprocess
    import sys

    good = subprocess.run([sys.executable, "-m", "vehcan.cli", "check-config", str(DEFAULT_CONFIG)],
                          capture_output=True, text=True, timeout=60)
    assert good.returncode == 0 and "OK" in good.stdout
    bad_file = _variant(tmp_path, 'interface = "socketcan"', 'interfce = "socketcan"')
    bad = subprocess.run([sys.executable, "-m", "vehcan.cli", "check-config", str(bad_file)],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode != 0
    assert "interfce" in bad.stderr and "Traceback" not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


def test_service_and_tuning_sections_are_checked(tmp_path):
    with pytest.raises(ConfigError, match="interface"):
        load_config(_variant(tmp_path, 'interface = "socketcan"', 'interface = "ethercat"'))
    path = tmp_path / "t.toml"
    path.write_text(DEFAULT_CONFIG.read_text() + "\n[tuning.mas]\nhighpass_hz = 0.3\n")
    with pytest.raises(ConfigError, match=r"tuning\.mas"):
        load_config(path)


def test_the_shipped_config_lists_every_tuning_key_with_its_default():
    """config/vehicle_midsize.toml is the fully commented example: each module's tuning keys are
    listed (commented out) with their current defaults."""
    import dataclasses
    import re

    from vehcan.estimators.strategy import TUNING_SECTIONS

    text = DEFAULT_CONFIG.read_text()
    for module, cls in TUNING_SECTIONS.items():
        assert f"# [tuning.{module}]" in text, module
        block = text.split(f"# [tuning.{module}]", 1)[1].split("# [tuning.", 1)[0]
        for f in dataclasses.fields(cls):
            m = re.search(rf"^# {f.name} = (\S+)", block, re.M)
            assert m, f"[tuning.{module}] {f.name} is not listed in {DEFAULT_CONFIG.name}"
            assert float(m.group(1)) == pytest.approx(float(f.default)), (module, f.name)
