from pathlib import Path

import pytest

from sim_ecu.errors import ParameterError
from sim_ecu.params import DEFAULT_VEHICLE, Payload, load_tyre, load_vehicle, plant_params
from sim_ecu.simulate import static_corner_loads


def test_static_corner_loads_sum_to_weight():
    spec = load_vehicle()
    tyre = load_tyre()
    for payload in (Payload(), Payload(mass=200.0), Payload(mass=350.0, x=-1.2, z=0.9)):
        p = plant_params(spec, tyre, payload=payload)
        loads = static_corner_loads(p)
        assert loads.sum() == pytest.approx(p.mass * p.g, rel=1e-12)
        assert p.mass == pytest.approx(spec.sprung_mass + 4 * spec.unsprung_mass + payload.mass)
    # a payload behind the CG loads the rear axle
    p0 = plant_params(spec, tyre)
    p1 = plant_params(spec, tyre, payload=Payload(mass=300.0, x=-1.2))
    assert static_corner_loads(p1)[2] - static_corner_loads(p0)[2] > 0.5 * 150 * 9.81


def test_vehicle_file_values_have_their_expected_units():
    spec = load_vehicle()
    assert spec.sprung_mass == 1400.0 and spec.steering_ratio == 15.0


def _write_modified(tmp_path: Path, old: str, new: str) -> Path:
    text = DEFAULT_VEHICLE.read_text()
    assert old in text
    path = tmp_path / "vehicle.toml"
    path.write_text(text.replace(old, new))
    return path


def test_wrong_unit_is_named(tmp_path):
    path = _write_modified(tmp_path, 'value = 1400.0, unit = "kg"', 'value = 1400.0, unit = "lb"')
    with pytest.raises(ParameterError, match=r"\[mass\] sprung has unit 'lb'; expected 'kg'"):
        load_vehicle(path)


def test_unknown_key_is_named(tmp_path):
    path = _write_modified(tmp_path, "spring_front  =", "sprnig_front  =")
    with pytest.raises(ParameterError, match="sprnig_front"):
        load_vehicle(path)


def test_negative_value_rejected(tmp_path):
    path = _write_modified(tmp_path, "value = 35000.0", "value = -35000.0")
    with pytest.raises(ParameterError, match="spring_front"):
        load_vehicle(path)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ParameterError, match="no such file"):
        load_vehicle(tmp_path / "absent.toml")


def test_road_friction_range_checked():
    with pytest.raises(ParameterError, match="mu"):
        plant_params(load_vehicle(), load_tyre(), mu=3.0)
