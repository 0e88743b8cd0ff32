"""The campaign's road-friction scoring (sim_ecu.campaign.friction_score) on hand-made runs."""
import numpy as np

from sim_ecu.campaign.coverage import Published
from sim_ecu.campaign.friction_score import first_excited, friction_row

WHEELS = ("FL", "FR", "RL", "RR")


def _columns(n=100, mu=0.4, used_from=60):
    c = {"t": np.arange(n) * 0.01, "mu": np.full(n, mu)}
    for w in WHEELS:
        c[f"Fz_{w}"] = np.full(n, 4000.0)
        c[f"Fx_{w}"] = np.where(np.arange(n) >= used_from, 0.7 * mu * 4000.0, 0.1 * mu * 4000.0)
        c[f"Fy_{w}"] = np.zeros(n)
    return c


def test_excitation_starts_where_a_wheel_first_uses_60_percent_of_its_road():
    c = _columns()
    assert first_excited(c) == 60
    c["Fz_RR"][10] = 100.0       # barely on the ground: not counted, whatever its ratio
    c["Fx_RR"][10] = 90.0
    assert first_excited(c) == 60
    assert first_excited(_columns(used_from=1000)) is None


def test_valid_samples_are_counted_within_and_after_the_excitation():
    c = _columns()
    value = np.full(100, 0.45)
    value[80:] = 0.6             # 0.2 off: valid but not within 0.1
    valid = np.zeros(100, bool)
    valid[50:] = True
    row = friction_row(c, {"mu": Published(value, np.full(100, 0.04), valid)})
    assert row == {"n_mu_valid": 50, "n_mu_within": 30, "n_mu_excited": 40, "n_mu_excited_valid": 40}
    assert friction_row(c, {}) == dict.fromkeys(row, 0)
