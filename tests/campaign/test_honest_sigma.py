"""The cases the honest-uncertainty work was filed on, each scored as the campaign scores it: a value published
valid lies within its published 1-sigma (``cover2_Q``: the share of its valid samples within 2
sigma; ``over3_Q``: the share more than 3 sigma off). Before the budget these were valid and
wrong: a tyre 4 % off its spec (mass 5 % off, V_x 4 % off), a low-mu launch (V_x 26 % high), a
heavy load behind the rear axle (Fz 14-17 % off with no 1-sigma at all)."""
import pytest

from sim_ecu.campaign.case import build_case, run_case
from sim_ecu.params import WHEELS


def _row(family, **params):
    case = build_case(label=family, family=family, params=params, seed=0, bus=False,
                      config_text=None)
    row = run_case(case)
    assert row["error"] == ""
    return row


def _honest(row, q, *, cover=0.9, over=0.01):
    assert row[f"n_valid_{q}"] > 0, f"{q} never valid: nothing to check"
    assert row[f"cover2_{q}"] >= cover, (q, row[f"cover2_{q}"])
    assert row[f"over3_{q}"] <= over, (q, row[f"over3_{q}"])


@pytest.mark.parametrize("scale", [0.96, 1.04])
def test_a_tyre_4_percent_off_its_spec_sheet_is_inside_the_mass_and_speed_bounds(scale):
    row = _row("paper-dlc-dry", tyre_radius_scale=scale)
    _honest(row, "mass")
    _honest(row, "Vx")
    for w in WHEELS:
        _honest(row, f"Fx_{w}")


def test_a_heavy_load_behind_the_rear_axle_widens_the_loads_bounds():
    # 450 kg 2 m behind the CG, near the end of the payload envelope ([tolerances.payload]): its
    # CG shift is ~1.7 sigma of a load anywhere in the envelope, so the rear loads sit between 2
    # and 3 sigma for part of the run (measured: 81 % within 2, none beyond 3); no longer 14-17 %
    # off and valid with no 1-sigma at all
    row = _row("paper-dlc-dry", payload_kg=450.0, payload_x=-2.0, payload_z=1.0)
    for w in WHEELS:
        _honest(row, f"Fz_{w}", cover=0.8)
        _honest(row, f"Fy_{w}", cover=0.8, over=0.05)
    _honest(row, "mass")


def test_a_low_mu_launch_under_traction_control_is_never_valid_and_wrong():
    row = _row("accel-brake", mu=0.3, payload_kg=450.0, speed_kmh=60.0, accel_ms2=4.0,
               decel_ms2=2.0)
    assert row["abs_tc_active"]                      # the wheels did slip under the controller
    # V_x may go invalid (dead reckoning beyond its bound) but never valid and far off
    assert row["over3_Vx"] <= 0.01, row["over3_Vx"]
    if row["n_valid_Vx"]:
        assert row["cover2_Vx"] >= 0.9
