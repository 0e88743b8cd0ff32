"""What a case is keyed by: its scenario's parameters, its noise seed, the bus flag, the estimator
config and the code version. A case's result is a pure function of these, so a stored result with
the same key is the result (``--resume``), wherever it was computed.

The code version is a hash of the source and data files of ``vehcan`` and ``sim_ecu`` (as imported,
so a worker hashes the code it runs) and of the versions of the numerical libraries and Python.
Modules that only present results (tables, plots, progress, the Dask plumbing) are left out, so
changing a plot does not invalidate a finished campaign.
"""
from __future__ import annotations

import functools
import hashlib
import json
import platform
from importlib import metadata
from pathlib import Path

#: files (relative to their package) that do not change any case's result
PRESENTATION = frozenset({
    "sim_ecu/cli.py", "sim_ecu/plots.py",
    "sim_ecu/campaign/summary.py", "sim_ecu/campaign/acceptance.py", "sim_ecu/campaign/plots.py",
    "sim_ecu/campaign/store.py",
    "sim_ecu/campaign/cluster.py", "sim_ecu/campaign/command.py", "sim_ecu/campaign/bench.py",
})
LIBRARIES = ("numpy", "scipy", "numba", "filterpy", "cantools")


def _package_files(name: str) -> list[tuple[str, Path]]:
    import importlib

    root = Path(importlib.import_module(name).__file__).resolve().parent
    out = []
    for path in sorted(root.rglob("*")):
        if "__pycache__" in path.parts or not path.is_file():
            continue
        if path.suffix not in (".py", ".toml", ".dbc"):
            continue
        rel = f"{name}/{path.relative_to(root).as_posix()}"
        if rel not in PRESENTATION:
            out.append((rel, path))
    return out


@functools.lru_cache(maxsize=None)
def code_version() -> str:
    """16 hex digits; the same on every machine that runs the same code with the same libraries."""
    h = hashlib.sha256()
    for package in ("vehcan", "sim_ecu"):
        for rel, path in _package_files(package):
            h.update(rel.encode() + b"\0" + path.read_bytes() + b"\0")   # a symlink's target
    for lib in LIBRARIES:
        try:
            version = metadata.version(lib)
        except metadata.PackageNotFoundError:
            version = "-"
        h.update(f"{lib}={version}\0".encode())
    h.update(f"python={platform.python_version()}".encode())
    return h.hexdigest()[:16]


def text_hash(text: str | None) -> str:
    return "default" if text is None else hashlib.sha256(text.encode()).hexdigest()[:16]


def case_id(family: str, values: dict, seed: int, bus: bool, config_hash: str, code: str) -> str:
    """16 hex digits naming one case: the file name of its stored result."""
    doc = {"family": family, "values": sorted(values.items()), "seed": seed, "bus": bus,
           "config": config_hash, "code": code}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]
