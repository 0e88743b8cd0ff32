import re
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
            if isinstance(f.default, bool):
                assert m.group(1) == str(f.default).lower(), (module, f.name)
            else:
                assert float(m.group(1)) == pytest.approx(float(f.default)), (module, f.name)
    # and the [tolerances] table, the same way
    from vehcan.estimators.tolerances import ToleranceConfig

    block = text.split("# [tolerances]", 1)[1].split("# [tuning.", 1)[0]
    for f in dataclasses.fields(ToleranceConfig):
        m = re.search(rf"^# {f.name} = (\S+)", block, re.M)
        assert m, f"[tolerances] {f.name} is not listed in {DEFAULT_CONFIG.name}"
        assert float(m.group(1)) == pytest.approx(float(f.default)), f.name


def test_a_tolerances_table_is_read_checked_and_zero_means_known_exactly(tmp_path):
    path = tmp_path / "car.toml"
    path.write_text(DEFAULT_CONFIG.read_text() + "\n[tolerances]\nrolling_radius = 0.003\ncg_x = 0\n")
    cfg = load_config(path)
    assert cfg.tolerance_config.rolling_radius == 0.003 and cfg.tolerance_config.cg_x == 0.0
    assert load_config(DEFAULT_CONFIG).tolerance_config.rolling_radius == 0.029
    for body, says in (("rolling_radius = -0.01", "[tolerances] rolling_radius = -0.01 must be"),
                       ("cg_xx = 0.1", "[tolerances] unknown key 'cg_xx'"),
                       ('cg_x = "5 cm"', "[tolerances] cg_x must be a number"),
                       ("payload_height_min = 1.5\npayload_height_max = 1.0",
                        "payload_height_max must not be below payload_height_min")):
        path.write_text(DEFAULT_CONFIG.read_text() + f"\n[tolerances]\n{body}\n")
        with pytest.raises(ConfigError, match=re.escape(says)):
            load_config(path)


def test_the_mass_radius_tolerance_says_where_it_went(tmp_path):
    path = tmp_path / "car.toml"
    path.write_text(DEFAULT_CONFIG.read_text() + "\n[tuning.mass]\nradius_tolerance = 0.003\n")
    with pytest.raises(ConfigError, match=re.escape("[tuning.mass] radius_tolerance has moved: "
                                                    "set [tolerances] rolling_radius")):
        load_config(path)


# --- issue 11 item 10: every bad file a one-line ConfigError, and check-config = run's checks ---

import os
import shutil
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[2]
DBC = ROOT / "dbc" / "vehcan.dbc"


def _cli(*args, cwd=None, user=None, timeout=60) -> subprocess.CompletedProcess:
    prefix = []
    if user is not None:
        prefix = ["setpriv", f"--reuid={user}", f"--regid={user}", "--clear-groups"]
    return subprocess.run([*prefix, sys.executable, "-m", "vehcan.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd or ROOT)


def _one_line_error(res: subprocess.CompletedProcess, needle: str) -> str:
    assert res.returncode == 1, (res.returncode, res.stdout[-500:], res.stderr[-2000:])
    assert "Traceback" not in res.stderr, res.stderr[-2000:]
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("vehcan: error: ") and needle in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("kind, needle", [
    ("not-utf8", "line 1: not UTF-8 text (byte 0xff)"),
    ("directory", "is a directory"),
    ("fifo", "not a regular file"),
    ("device", "not a regular file"),
    ("huge", "larger than 1024 KiB"),
])
def test_a_file_that_is_no_config_file_is_a_one_line_error(tmp_path, kind, needle):
    """Not a hang (FIFO, /dev/zero), not a traceback (bytes that are not UTF-8, a directory), not a
    huge read: the file's type and size are checked before anything is read."""
    path = tmp_path / "c.toml"
    if kind == "not-utf8":
        path.write_bytes(b"\xff\xfe" + DEFAULT_CONFIG.read_bytes())
    elif kind == "directory":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "device":
        path.symlink_to("/dev/zero")
    else:
        path.write_bytes(DEFAULT_CONFIG.read_bytes() + b"#" * (1 << 20) + b"\n")
    _one_line_error(_cli("check-config", str(path), timeout=30), needle)


#: the CLI with every open of one path refused as the kernel refuses a file without read
#: permission (root reads any file, and another user may not reach the checkout to import vehcan)
_DENIED = """
import errno, os, runpy, sys
real_open, target = os.open, os.path.realpath(sys.argv[1])
def denied_open(path, *args, **kwargs):
    if os.path.realpath(path) == target:
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), path)
    return real_open(path, *args, **kwargs)
os.open = denied_open
sys.argv = ["vehcan", "check-config", sys.argv[1]]
runpy.run_module("vehcan.cli", run_name="__main__")
"""


def test_an_unreadable_file_is_a_one_line_error(tmp_path):
    """A file without read permission (chmod 000); as root, which reads it anyway, the CLI in a
    process where opening it fails as it does for another user: wherever the checkout is."""
    path = tmp_path / "c.toml"
    shutil.copy(DEFAULT_CONFIG, path)
    path.chmod(0o000)
    if os.geteuid() != 0:
        res = _cli("check-config", str(path))
    else:
        res = subprocess.run([sys.executable, "-c", _DENIED, str(path)], capture_output=True,
                             text=True, timeout=60, cwd=ROOT)
    path.chmod(0o600)
    _one_line_error(res, "not readable (permission denied)")


@pytest.mark.parametrize("section, value, needle", [
    ("mass", "max_extra = 1e308", "[tuning.mass] max_extra = 1e+308 kg is outside 0..7500 kg"),
    ("mass", "prior_std = -5", "[tuning.mass] prior_std = -5 kg is outside 0..7500 kg"),
    ("mass", "highpass_hz = 400", "[tuning.mass] highpass_hz = 400 Hz is outside 0.001..50 Hz"),
    ("mass", "start_delay_s = 1e9", "[tuning.mass] start_delay_s = 1e+09 s is outside 0..3600 s"),
    ("mass", "max_extra = inf", "[tuning.mass] max_extra = inf must be a finite number"),
    ("friction", "prior = 40", "[tuning.friction] prior = 40 is outside 0..3"),
    ("slip", "trust_ratio = 1e6", "[tuning.slip] trust_ratio = 1e+06 is outside 0..50"),
])
def test_tuning_values_out_of_their_physical_range_are_one_line_naming_the_key(
        tmp_path, section, value, needle):
    path = tmp_path / "c.toml"
    path.write_text(DEFAULT_CONFIG.read_text() + f"\n[tuning.{section}]\n{value}\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert "\n" not in str(info.value) and needle in str(info.value), str(info.value)


def test_every_tuning_default_is_inside_its_range_and_memory_may_be_endless(tmp_path):
    from dataclasses import fields

    from vehcan.config_checks import tuning_problem
    from vehcan.estimators.tuning import TUNING_SECTIONS

    for module, cls in TUNING_SECTIONS.items():
        for f in fields(cls):
            assert tuning_problem(module, f.name, f.default, f.default) == "", (module, f.name)
    path = tmp_path / "c.toml"
    path.write_text(DEFAULT_CONFIG.read_text() + "\n[tuning.mass]\nmemory_s = inf\nmax_extra = 1500\n")
    assert load_config(path).tuning_for("mass", MassConfig).max_extra == 1500.0


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + DEFAULT_CONFIG.read_bytes())
    assert load_config(path).vehicle.mass_nominal == 1720.0


def test_a_duplicate_key_is_named_with_both_lines(tmp_path):
    text = DEFAULT_CONFIG.read_text()
    first = text.splitlines().index(next(l for l in text.splitlines() if l.startswith("cg_height =")))
    path = _variant(tmp_path, "cg_height = 0.6650", "cg_height = 0.6650\ncg_height = 0.60")
    with pytest.raises(ConfigError, match=rf"line {first + 2}: duplicate key 'cg_height' in "
                                          rf"\[vehicle\] \(first on line {first + 1}\)"):
        load_config(path)
    path.write_text(text + "\n[vehicle]\nmass_nominal = 1700.0\n")
    with pytest.raises(ConfigError, match=r"table \[vehicle\] is given twice"):
        load_config(path)


def test_a_section_that_is_not_a_table_is_named(tmp_path):
    text = DEFAULT_CONFIG.read_text()
    service = text[text.index("\n[service]\n"):text.index("\n[sensors]\n")]
    path = tmp_path / "c.toml"
    path.write_text('service = "x"\n' + text.replace(service, ""))
    with pytest.raises(ConfigError, match=r"service must be a table .*not 'x'"):
        load_config(path)
    path.write_text(text + "\n[tuning]\nmass = 3\n")
    with pytest.raises(ConfigError, match=r"\[tuning\] must hold one table per module"):
        load_config(path)


@pytest.mark.parametrize("value, needle", [
    ('"0.2"', "[tuning.mass] highpass_hz must be a number, not '0.2'"),
    ("true", "[tuning.mass] highpass_hz must be a number, not true"),
    ("nan", "[tuning.mass] highpass_hz must be a number, not nan"),
    ("[0.2]", "[tuning.mass] highpass_hz must be a number, not an array"),
])
def test_tuning_values_are_type_checked(tmp_path, value, needle):
    path = tmp_path / "c.toml"
    path.write_text(DEFAULT_CONFIG.read_text() + f"\n[tuning.mass]\nhighpass_hz = {value}\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert needle in str(err.value)
    path.write_text(DEFAULT_CONFIG.read_text() + "\n[tuning.mass]\nprior_std = true\n")
    with pytest.raises(ConfigError, match=r"\[tuning\.mass\] prior_std must be a number, not true"):
        load_config(path)
    path.write_text(DEFAULT_CONFIG.read_text() + "\n[tuning.mass]\nprior_std = 300\n")   # int: fine
    assert load_config(path).tuning_for("mass", MassConfig).prior_std == 300.0


@pytest.mark.parametrize("old, new, needle", [
    ("mass_nominal = 1720.0", "mass_nominal = 1e300", "mass_nominal = 1e+300 kg is outside 300..7500 kg"),
    ("mass_nominal = 1720.0", "mass_nominal = 1e-300", "mass_nominal = 1e-300 kg is outside"),
    ("cg_height = 0.6650", "cg_height = 665", "cg_height = 665 m is outside 0.25..1.6 m"),
    ("track_front = 1.50", "track_front = 1500", "track_front = 1500 m is outside"),
    ("steering_ratio = 15.0", "steering_ratio = 1500.0", "steering_ratio = 1500 1 is outside 5..30"),
    ("gyro_var = 0.01 ", "gyro_var = 5e-324 ", "[sensors] gyro_var = 4.94066e-324 (rad/s)^2 is outside"),
    ("accel_var = 0.0003475", "accel_var = 1e308", "[sensors] accel_var = 1e+308 (m/s^2)^2 is outside"),
])
def test_values_outside_a_real_vehicles_range_are_named(tmp_path, old, new, needle):
    with pytest.raises(ConfigError) as err:
        load_config(_variant(tmp_path, old, new))
    assert needle in str(err.value)
    assert len(str(err.value).splitlines()) == 1


def test_mm_typed_as_m_says_so(tmp_path):
    with pytest.raises(ConfigError, match=r"665 mm would be 0\.665 m"):
        load_config(_variant(tmp_path, "cg_height = 0.6650", "cg_height = 665"))


@pytest.mark.parametrize("changes, needle", [
    ({"sprung_mass_nominal = 1400.0": "sprung_mass_nominal = 5000.0"},
     "sprung_mass_nominal = 5000 kg must be less than mass_nominal = 1720 kg"),
    ({"unsprung_mass = 80.0": "unsprung_mass = 200.0"},
     "sprung_mass_nominal + 4 x unsprung_mass = 2200 kg, but mass_nominal = 1720 kg"),
    ({"cg_to_front_axle = 1.1642": "cg_to_front_axle = 0.30"}, "of the weight on the front axle"),
    ({"cg_height = 0.6650": "cg_height = 1.3", "sprung_cg_height = 0.75": "sprung_cg_height = 1.5",
      "track_front = 1.50": "track_front = 1.0"}, "would tip over at 0.38 g"),
    ({"cg_height = 0.6650": "cg_height = 0.80"}, "cg_height = 0.8 m is above sprung_cg_height"),
    ({"cg_height = 0.6650": "cg_height = 0.55"}, "put the CG at 0.665 m"),
    ({"roll_centre_height_front = 0.10": "roll_centre_height_front = 0.80"},
     "roll_centre_height_front = 0.8 m must be below sprung_cg_height = 0.75 m"),
    ({"wheel_radius_dynamic = 0.3043": "wheel_radius_dynamic = 0.35"},
     "wheel_radius_dynamic = 0.35 m exceeds tyre_unloaded_radius = 0.3135 m"),
    ({"wheel_radius_loaded = 0.2944": "wheel_radius_loaded = 0.315"},
     "wheel_radius_loaded = 0.315 m must be below tyre_unloaded_radius"),
    ({"yaw_inertia = 3121.0": "yaw_inertia = 300.0"}, "yaw_inertia = 300 kg m^2 with mass_nominal"),
    ({"roll_inertia = 900.0": "roll_inertia = 9000.0"}, "roll_inertia = 9000 kg m^2"),
    ({"pitch_inertia = 2000.0": "pitch_inertia = 200.0"}, "pitch_inertia = 200 kg m^2"),
    ({"wheel_inertia = 1.0": "wheel_inertia = 10.0"}, "wheel_inertia = 10 kg m^2 exceeds"),
    ({"spring_front = 35000.0": "spring_front = 3000.0"}, "ride frequency of 0.44 Hz"),
    ({"damper_rear = 2000.0": "damper_rear = 40000.0"}, "damper_rear = 40000 N s/m"),
])
def test_physically_inconsistent_values_are_named(tmp_path, changes, needle):
    """Each value alone in range, together impossible (the old loader accepted every one)."""
    text = DEFAULT_CONFIG.read_text()
    for old, new in changes.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert needle in str(err.value), str(err.value)


def test_service_channel_must_fit_the_interface(tmp_path):
    with pytest.raises(ConfigError, match=r"\[service\] channel 'vcan0' is not a multicast group"):
        load_config(_variant(tmp_path, 'interface = "socketcan"', 'interface = "udp_multicast"'))
    with pytest.raises(ConfigError, match=r"\[service\] channel .* not a network interface name"):
        load_config(_variant(tmp_path, 'channel = "vcan0"', 'channel = "vcan0/../x"'))


def _dbc_variant(tmp_path: Path, kind: str) -> Path:
    import re

    text = DBC.read_text()
    if kind == "no-steering":
        text = re.sub(r"\nBO_ \d+ Steering:.*?\n\n", "\n\n", text, flags=re.S)
        text = re.sub(r"^(CM_|BA_|VAL_) [^\n]*\b304\b[^\n]*\n", "", text, flags=re.M)
    elif kind == "misordered":      # AccelX and AccelZ swap places in the ImuAccel payload
        text = (text.replace("SG_ AccelZ : 40|14", "SG_ AccelZ : @@|14")
                .replace("SG_ AccelX : 12|14", "SG_ AccelX : 40|14").replace("@@|14", "12|14"))
    path = tmp_path / f"{kind}.dbc"
    path.write_text(text)
    return path


@pytest.mark.parametrize("case, needle", [
    ("dbc-missing", "no such file"),
    ("dbc-not-a-dbc", "cannot load the DBC"),
    ("dbc-no-steering", "no Steering message"),
    ("dbc-misordered", "ImuAccel"),
    ("gyro-5e-324", "gyro_var"),
    ("accel-1e308", "accel_var"),
    ("cg-665", "cg_height"),
    ("sprung-5000", "sprung_mass_nominal"),
])
def test_check_config_fails_exactly_where_run_fails(tmp_path, case, needle):
    """check-config and run share their checks (vehcan.preflight): the same one-line error, exit
    1, for a file `run` cannot start from (the old check-config said OK to the first six)."""
    edits = {"dbc-missing": ('dbc = ""', f'dbc = "{tmp_path / "none.dbc"}"'),
             "dbc-not-a-dbc": ('dbc = ""', f'dbc = "{DEFAULT_CONFIG}"'),
             "dbc-no-steering": ('dbc = ""', f'dbc = "{_dbc_variant(tmp_path, "no-steering")}"'),
             "dbc-misordered": ('dbc = ""', f'dbc = "{_dbc_variant(tmp_path, "misordered")}"'),
             "gyro-5e-324": ("gyro_var = 0.01 ", "gyro_var = 5e-324 "),
             "accel-1e308": ("accel_var = 0.0003475", "accel_var = 1e308"),
             "cg-665": ("cg_height = 0.6650", "cg_height = 665"),
             "sprung-5000": ("sprung_mass_nominal = 1400.0", "sprung_mass_nominal = 5000.0")}
    path = _variant(tmp_path, *edits[case])
    check = _one_line_error(_cli("check-config", str(path)), needle)
    run = _one_line_error(_cli("run", "--config", str(path), "--interface", "virtual", "--channel",
                               f"pre-{case}", "--state-dir", "none", "--max-seconds", "0.2"), needle)
    assert check == run


def test_check_config_and_run_accept_the_shipped_config(tmp_path):
    check = _cli("check-config", str(DEFAULT_CONFIG))
    assert check.returncode == 0 and "OK" in check.stdout and "every input and output" in check.stdout
    run = _cli("run", "--config", str(DEFAULT_CONFIG), "--interface", "virtual", "--channel",
               "pre-ok", "--state-dir", "none", "--max-seconds", "0.2")
    assert run.returncode == 0, run.stderr[-2000:]


def test_a_relative_dbc_path_is_relative_to_the_config_file(tmp_path):
    (tmp_path / "bus").mkdir()
    shutil.copy(DBC, tmp_path / "bus" / "car.dbc")
    path = _variant(tmp_path, 'dbc = ""', 'dbc = "bus/car.dbc"')
    assert load_config(path).service.dbc == str(tmp_path / "bus" / "car.dbc")
    res = _cli("check-config", str(path), cwd="/")
    assert res.returncode == 0 and str(tmp_path / "bus" / "car.dbc") in res.stdout, res.stderr


def test_the_state_directory_is_a_warning_for_check_config_and_an_error_for_run(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    path = _variant(tmp_path, 'state_directory = "/var/lib/vehcan"',
                    f'state_directory = "{blocker / "state"}"')
    check = _cli("check-config", str(path))
    assert check.returncode == 0 and "OK" in check.stdout
    assert "warning: state directory" in check.stderr and "this machine only" in check.stderr
    assert "the machine that runs vehcan may differ" in check.stdout
    _one_line_error(_cli("run", "--config", str(path), "--interface", "virtual", "--channel",
                         "pre-state", "--max-seconds", "0.2"), "state directory")


def test_check_config_rejects_the_acceptance_cases_naming_the_key(tmp_path):
    """The issue's acceptance: cg_height = 665 and a sprung mass above the total."""
    _one_line_error(_cli("check-config", str(_variant(tmp_path, "cg_height = 0.6650", "cg_height = 665"))),
                    "[vehicle] cg_height = 665 m")
    _one_line_error(_cli("check-config", str(_variant(tmp_path, "sprung_mass_nominal = 1400.0",
                                                      "sprung_mass_nominal = 5000.0"))),
                    "[vehicle] sprung_mass_nominal = 5000 kg must be less than mass_nominal")
