"""The strategy's glue stays short and no module grows past ~400 lines (the
modules are the boxes of Figure 1; a file that outgrows this wants splitting, not unrolling)."""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "vehcan"
GLUE_LINES = 250
MODULE_LINES = 400


def _lines(path: Path) -> int:
    return len(path.read_text().splitlines())


def test_the_strategy_glue_is_at_most_250_lines():
    assert _lines(ROOT / "estimators" / "strategy.py") <= GLUE_LINES


def test_no_vehcan_module_is_over_400_lines():
    long = {str(p.relative_to(ROOT)): _lines(p) for p in ROOT.rglob("*.py") if _lines(p) > MODULE_LINES}
    assert not long, f"split these: {long}"
