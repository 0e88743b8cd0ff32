"""summary.md's adversarial bars (`sim_ecu.campaign.adversarial`): on the fault cases only, not
spun, the pooled beyond-3-sigma share of each quantity, the failed cases and the persisted mass."""
import pandas as pd

from sim_ecu.campaign import adversarial


def _row(label, faults, over3, n, shift, *, error="", spin=False):
    return {"case_id": f"{label}-{over3}", "label": label, "faults": faults, "error": error,
            "spin_out": spin, "n_valid_Vx": n, "cover2_Vx": 0.95, "over3_Vx": over3,
            "valid_pct_Vx": 90.0, "std_ratio_Vx": 1.0, "persist_shift_sigma": shift}


def test_the_bars_count_fault_cases_without_a_spin_out():
    df = pd.DataFrame([_row("truthful", "", 0.5, 1000, 0.0),            # no faults: not counted
                       _row("a", "zero:ImuAccel@6+2", 0.002, 1000, 0.5),
                       _row("b", "zero:ImuAccel@6+2", 0.006, 1000, 2.5),
                       _row("c", "zero:ImuAccel@6+2", 0.9, 1000, 9.0, spin=True),
                       _row("d", "zero:ImuAccel@6+2", 0.0, 0, 0.0, error="boom")])
    b = adversarial.bars(df)
    assert b["cases"] == 4 and b["failed"] == 1 and b["spun"] == 1
    value, where, samples = b["over3"]["Vx"]
    assert (value, where, samples) == (0.004, "Vx", 2000)
    assert b["shift_max"] == 2.5 and b["shift_over"] == 1
    text = "\n".join(adversarial.section(df))
    assert "| Vx: beyond 3 sigma, pooled (worst column) | <= 0.5 % | 0.40 % (Vx; 2000 valid samples) | yes |" in text
    assert "| cases that failed (the estimator raised) | 0 | 1 of 4 | no |" in text
    assert "2.50 sigma" in text and "1 cases at the bar | no |" in text


def test_a_campaign_without_faults_has_no_such_section():
    assert adversarial.section(pd.DataFrame([_row("truthful", "", 0.1, 10, 0.0)])) == []
