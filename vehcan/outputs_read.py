"""Reading a replay output back (`read_output`): the .csv (with or without its row of units),
.parquet or .mf4 that `vehcan.outputs` writes, as column arrays and their units."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .outputs import KIND, UNITS, OutputFormatError, missing_package

#: the first two columns of a vehcan CSV's header (a python-can CSV log starts 'timestamp,')
CSV_START = "t,Fx_FL,"


def is_output_csv(path: Path) -> bool:
    """Whether the .csv ``path`` is a vehcan replay output (not a python-can log)."""
    with open(path, "rb") as fh:
        return fh.readline(4096).decode("latin-1").startswith(CSV_START)


def read_output(path: Path | str) -> tuple[dict, dict]:
    """(column -> array, column -> unit) of a vehcan replay output; flags as bool arrays.
    `OutputFormatError` if the file is not one."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return _read_csv(path)
    if suffix == ".parquet":
        return _read_parquet(path)
    if suffix == ".mf4":
        from .outputs_mf4 import read_mf4

        return read_mf4(path)
    raise OutputFormatError(f"{path}: not a replay output (.csv, .parquet, .mf4)")


def _read_csv(path: Path) -> tuple[dict, dict]:
    with open(path, encoding="latin-1") as fh:
        names = fh.readline().strip().split(",")
        second = fh.readline().strip().split(",")
    if names[:2] != CSV_START.split(",")[:2]:
        raise OutputFormatError(f"{path}: not a vehcan replay CSV (its header starts "
                                f"{','.join(names[:3])[:40]!r})")
    has_units = bool(second) and not _is_number(second[0])
    units = dict(zip(names, second)) if has_units else {n: UNITS.get(n, "") for n in names}
    data = np.loadtxt(path, delimiter=",", skiprows=2 if has_units else 1, ndmin=2)
    if data.shape[1] != len(names):
        raise OutputFormatError(f"{path}: {data.shape[1]} values a row, {len(names)} names")
    return {n: _typed(n, data[:, i]) for i, n in enumerate(names)}, units


def _read_parquet(path: Path) -> tuple[dict, dict]:
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise missing_package("pyarrow", None, "reading a .parquet output") from None
    table = pq.read_table(path)
    meta = table.schema.metadata or {}
    if b"vehcan.units" not in meta:
        raise OutputFormatError(f"{path}: a Parquet file without vehcan's units (not a replay "
                                "output)")
    units = json.loads(meta[b"vehcan.units"])
    columns = {n: _typed(n, table.column(n).to_numpy(zero_copy_only=False))
               for n in table.column_names}
    return columns, {n: units.get(n, "") for n in columns}


def _typed(name: str, values) -> np.ndarray:
    if KIND.get(name, "f") == "b" or name.endswith("_valid"):
        return np.asarray(values, float) != 0
    return np.asarray(values, float)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
