"""What `vehcan plot` draws from: a replay output read back (`vehcan.outputs_read`) or a bus
log replayed into a temporary CSV first, as a `Table` of named columns."""
from __future__ import annotations

import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import VehcanError

#: column names a ground-truth speed may have in a file (m/s), drawn beside V_x when present
GROUND_SPEED = ("Vx_ground", "ground_speed", "u")


@dataclass(frozen=True)
class Table:
    """Columns of a replay output: name -> (n,) array (flags as bool), name -> SI unit."""

    columns: dict
    units: dict

    def __len__(self) -> int:
        return len(self.columns["t"])

    def has(self, *names: str) -> bool:
        return all(n in self.columns for n in names)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def t(self) -> np.ndarray:
        return self.columns["t"]

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self) else 0.0

    def ground_speed(self) -> str | None:
        """The name of a ground-truth speed column, if the file has one."""
        return next((n for n in GROUND_SPEED if n in self.columns), None)


def load(path: Path, *, config: Path | None = None, channel: str | None = None) -> Table:
    """The `Table` of ``path``: a replay output as it is; a bus log replayed first (with
    ``config``/``channel`` as `vehcan replay` takes them)."""
    from ..fileio import check_log_path
    from ..outputs_read import is_output_csv, read_output

    path = Path(path)
    suffix = path.suffix.lower()
    if not path.is_file():
        raise VehcanError(f"{path}: no such file")
    if suffix == ".parquet" or (suffix == ".csv" and is_output_csv(path)):
        return _table(path, *read_output(path))
    if suffix == ".mf4" and _is_output_mf4(path):
        return _table(path, *read_output(path))
    check_log_path(path)                     # a log of a format vehcan reads, or one line
    return _replayed(path, config, channel)


def _is_output_mf4(path: Path) -> bool:
    from ..outputs_mf4 import read_mf4
    from ..outputs import OutputFormatError

    try:
        read_mf4(path)
    except OutputFormatError as exc:
        if "vehcan's estimate channels" in str(exc):
            return False                      # a bus log in MDF: replayed
        raise
    return True


def _replayed(log: Path, config: Path | None, channel: str | None) -> Table:
    from ..config import load_config
    from ..outputs_read import read_output
    from ..replay import run_replay

    with tempfile.TemporaryDirectory(prefix="vehcan-plot-") as tmp:
        out = Path(tmp) / "estimates.csv"
        r = run_replay(log, out, load_config(config) if config else None, channel=channel)
        print(f"replayed {log}: {r.samples} samples; {r.summary()}", file=sys.stderr)
        return _table(out, *read_output(out))


def _table(path: Path, columns: dict, units: dict) -> Table:
    if "t" not in columns or not len(columns["t"]):
        raise VehcanError(f"{path}: no samples to plot")
    return Table(columns, units)
