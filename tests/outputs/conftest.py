"""A short log of vehcan's own bus (the plant's paper manoeuvres) replayed once into each
output format, and the real Kona log where this machine has it."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

REAL = Path("/work/shared/real-can-data")
KONA = REAL / "kona_ev_projectgus" / "kona_230112-7.log"


@pytest.fixture(scope="session")
def own_log(tmp_path_factory) -> Path:
    from sim_ecu.bench import write_bench_log

    path = tmp_path_factory.mktemp("outputs") / "own.log"
    write_bench_log(path, seconds=4.0)
    return path


@pytest.fixture(scope="session")
def outputs(own_log, tmp_path_factory) -> dict:
    """suffix -> (path, `ReplayResult`) of the own-bus log replayed into .csv, .parquet, .mf4."""
    from vehcan.replay import run_replay

    out = tmp_path_factory.mktemp("replayed")
    done = {}
    for suffix in (".csv", ".parquet", ".mf4"):
        if suffix == ".mf4" and importlib.util.find_spec("asammdf") is None:
            continue                      # the mf4 tests skip, saying why
        path = out / f"e{suffix}"
        done[suffix] = (path, run_replay(own_log, path, jobs=1))
    return done


@pytest.fixture(scope="session")
def kona_log() -> Path:
    if not KONA.is_file():
        pytest.skip(f"the real CAN logs are not on this machine ({KONA} missing)")
    return KONA
