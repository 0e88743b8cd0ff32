"""The architecture's separations, checked on the source (design.md section 1)."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _imports(folder: str):
    for path in (ROOT / folder).rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    yield path, alias.name
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                yield path, node.module


def test_vehcan_never_imports_the_plant():
    bad = [(str(p), m) for p, m in _imports("vehcan") if m.split(".")[0] == "sim_ecu"]
    assert not bad


def test_only_vehcan_can_touches_python_can_and_cantools():
    bad = [(str(p), m) for p, m in _imports("vehcan")
           if m.split(".")[0] in ("can", "cantools") and "vehcan/can/" not in str(p).replace("\\", "/")]
    assert not bad


def test_the_plant_never_uses_the_estimators():
    plant = ("model", "tyre", "sensors.py", "manoeuvres.py", "params.py", "simulate.py")
    bad = []
    for p, m in _imports("sim_ecu"):
        rel = p.relative_to(ROOT / "sim_ecu").parts[0]
        if rel in plant and m.startswith("vehcan"):
            bad.append((str(p), m))
    assert not bad
