"""The lateral-force split law against the plant's Magic Formula tyres (which it does not know):
dividing the plant's true axle force by `axle_shares` beats dividing it by the load share on a
steady circle and in a step steer (linear range, where cornering stiffness is degressive in
load), and is no worse in the paper's near-limit dry slalom."""
from __future__ import annotations

import numpy as np
import pytest

from sim_ecu.campaign import vocabulary
from sim_ecu.scenario import run_scenario
from vehcan.config import load_config
from vehcan.estimators.lateral_force import LateralForceConfig
from vehcan.estimators.lateral_split import axle_shares

W = ("FL", "FR", "RL", "RR")


def _split_errors(family: str) -> tuple[float, float]:
    """Worst wheel NRMS % of (law, load share) splits of the true axle forces, |Fy| > 500 N."""
    c = run_scenario(vocabulary.FAMILIES[family].build(), seed=0).columns
    cfg = load_config()
    tuning = cfg.tuning_for("lateral_force", LateralForceConfig)
    peak = tuning.split_peak_load_ratio * cfg.vehicle.mass_nominal * 9.81 / 4.0
    fy = np.column_stack([c[f"Fy_{w}"] for w in W])
    fz = np.column_stack([c[f"Fz_{w}"] for w in W])
    fx = np.column_stack([c[f"Fx_{w}"] for w in W])
    front, rear = fy[:, 0] + fy[:, 1], fy[:, 2] + fy[:, 3]
    law = np.array([axle_shares(tuple(fz[k]), tuple(fx[k]), front[k], rear[k], peak,
                                tuning.split_friction) for k in range(len(fy))])
    load = fz / np.repeat(np.column_stack([fz[:, 0] + fz[:, 1], fz[:, 2] + fz[:, 3]]), 2, axis=1)
    axle = np.column_stack([front, front, rear, rear])
    errs = []
    for shares in (law, load):
        worst = 0.0
        for i in range(4):
            excited = np.abs(fy[:, i]) > 500.0
            e = (axle[excited, i] * shares[excited, i] - fy[excited, i])
            worst = max(worst, 100.0 * np.sqrt(np.mean(e * e)) / np.max(np.abs(fy[:, i])))
        errs.append(worst)
    return errs[0], errs[1]


@pytest.mark.parametrize("family", ["steady-circle-iso4138", "step-steer-iso7401"])
def test_the_split_law_beats_the_load_share_in_the_linear_range(family):
    law, load = _split_errors(family)
    assert law < 0.75 * load, (law, load)


def test_the_split_law_holds_near_the_limit():
    law, load = _split_errors("paper-slalom-dry")
    assert law <= load + 0.5, (law, load)
