"""What `vehcan replay` writes, chosen by the output's suffix: the columns, their SI units and
kinds (`COLUMNS`, `UNITS`, `KIND`), and the sinks that write them (`open_sink`): ``.csv`` (a
header row of names, then a row of units), ``.parquet`` (pyarrow; units in the schema's
metadata) and ``.mf4`` (ASAM MDF 4 through asammdf, `vehcan.outputs_mf4`). Reading them back
is `vehcan.outputs_read`. The columns and the plot are described in docs/outputs.md.

This module imports nothing heavy at its top: the CLI checks an output's suffix with it
(`check_output_format`) before it loads the estimator."""
from __future__ import annotations

import contextlib
from pathlib import Path

from .errors import VehcanError

WHEELS = ("FL", "FR", "RL", "RR")
_Q = ("Fx", "Fy", "Fz", "slip")
#: Every column, in file order: the estimates (the first values of `Strategy.step_values`,
#: `VALUE_FIELDS`, in the same order), their validity flags, the sample counter, the inputs the
#: sample was made of (wheel circumferential speeds and each input's validity), the 1-sigma of
#: each estimate (``X_std``, X's unit), the mass's converged flag and the road friction mu-hat.
#: V_x's baseline (wheel speeds only) has no 1-sigma.
ESTIMATES = (["t"] + [f"{q}_{w}" for q in _Q for w in WHEELS]
             + ["mass", "Vx", "Vx_baseline", "roll", "pitch"])
FLAGS = ([f"{q}_{w}_valid" for q in _Q for w in WHEELS]
         + ["mass_valid", "Vx_valid", "Vx_baseline_valid", "roll_valid", "pitch_valid"])
INPUTS = ([f"v_wheel_{w}" for w in WHEELS] + [f"torque_{w}_valid" for w in WHEELS]
          + [f"omega_{w}_valid" for w in WHEELS] + ["steer_valid", "accel_valid", "gyro_valid"])
STDS = ([f"{q}_{w}_std" for q in _Q for w in WHEELS]
        + ["mass_std", "Vx_std", "roll_std", "pitch_std"])
COLUMNS = (ESTIMATES + FLAGS + ["sample_counter"] + INPUTS + STDS
           + ["mass_converged", "mu", "mu_valid", "mu_std"])

_UNIT_OF = {"t": "s", "Fx": "N", "Fy": "N", "Fz": "N", "slip": "1", "mass": "kg", "Vx": "m/s",
            "Vx_baseline": "m/s", "roll": "rad", "pitch": "rad", "v_wheel": "m/s", "mu": "1"}


def _unit(name: str) -> str:
    if name.endswith("_valid") or name == "mass_converged":
        return "bool"
    if name == "sample_counter":
        return "1"
    base = name[:-4] if name.endswith("_std") else name
    for w in WHEELS:
        base = base.removesuffix(f"_{w}")
    return _UNIT_OF[base]


#: column -> SI unit ("1": dimensionless; "bool": a flag, 1 = valid/true)
UNITS = {name: _unit(name) for name in COLUMNS}
#: column -> "f" (float64), "b" (flag) or "i" (integer)
KIND = {name: "b" if UNITS[name] == "bool" else "i" if name == "sample_counter" else "f"
        for name in COLUMNS}

_CSV_FORMAT = {"t": "%.2f", "f": "%.6g", "b": "%d", "i": "%d"}
#: one CSV row; NaN is written as nan. 1-sigmas and mu with 4 significant digits.
ROW_FORMAT = ",".join(
    "%.4g" if (n.endswith("_std") or n == "mu") else _CSV_FORMAT["t" if n == "t" else KIND[n]]
    for n in COLUMNS) + "\n"

#: output suffix -> (format, the package it needs, the extra that installs it)
FORMATS = {".csv": ("CSV", None, None), ".parquet": ("Parquet", "pyarrow", None),
           ".mf4": ("ASAM MDF 4", "asammdf", "mf4")}


class OutputFormatError(VehcanError):
    """An output whose suffix names no format vehcan writes, or whose package is missing."""


def missing_package(package: str, extra: str | None, what: str) -> OutputFormatError:
    """The one line for a missing optional package: what needs it, and the pip command."""
    command = f"pip install 'vehcan[{extra}]'" if extra else f"pip install {package}"
    return OutputFormatError(f"{what} needs {package}, which is not installed: {command}")


def check_output_format(path: Path | str) -> str:
    """The output suffix of ``path`` ('.csv', '.parquet', '.mf4') if vehcan writes it here (its
    package importable); `OutputFormatError` otherwise, before any work is done."""
    import importlib.util

    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise OutputFormatError(f"{path}: vehcan writes estimates as .csv, .parquet or .mf4, "
                                f"not {suffix or 'a file without a suffix'!r}")
    name, package, extra = FORMATS[suffix]
    if package is not None and importlib.util.find_spec(package) is None:
        raise missing_package(package, extra, f"a {suffix} output ({name})")
    return suffix


@contextlib.contextmanager
def open_sink(path: Path, *, meta: dict | None = None):
    """A sink for rows of `COLUMNS` (tuples, `ROW_FORMAT`'s order and types), chosen by the
    suffix of ``path``: ``.write(row)`` each row; the file appears complete when the block ends,
    or not at all (`atomic_file`). ``meta``: text to keep in the file (the log, the car)."""
    from .cli_common import atomic_file, atomic_path

    suffix = check_output_format(path)
    if suffix == ".csv":
        with atomic_file(path, "w", newline="") as fh:
            yield CsvSink(fh)
        return
    # opened by name: asammdf takes a file object's ``name`` for a path
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        sink = ParquetSink(fh, meta or {}) if suffix == ".parquet" else _mf4_sink(fh, meta or {})
        yield sink
        sink.close()


def _mf4_sink(fh, meta: dict):
    from .outputs_mf4 import Mf4Sink

    return Mf4Sink(fh, meta)


class CsvSink:
    """CSV: the names, the units, then one line a row."""

    def __init__(self, fh) -> None:
        self.fh = fh
        fh.write(",".join(COLUMNS) + "\n" + ",".join(UNITS[c] for c in COLUMNS) + "\n")
        self._write = fh.write

    def write(self, row: tuple) -> None:
        self._write(ROW_FORMAT % row)


class ColumnSink:
    """Rows gathered `CHUNK` at a time into column arrays (`flush_columns`, for the formats that
    store columns): memory one chunk of rows, ~0.7 kB a row."""

    CHUNK = 65536

    def __init__(self) -> None:
        self._rows: list[tuple] = []

    def write(self, row: tuple) -> None:
        self._rows.append(row)
        if len(self._rows) >= self.CHUNK:
            self._flush()

    def _flush(self) -> None:
        if not self._rows:
            return
        import numpy as np

        block = np.array(self._rows, dtype=float)
        self._rows = []
        self.flush_columns({name: _as_kind(block[:, i], KIND[name])
                            for i, name in enumerate(COLUMNS)})

    def flush_columns(self, columns: dict) -> None:      # pragma: no cover - each format's own
        raise NotImplementedError

    def close(self) -> None:
        self._flush()


def _as_kind(values, kind: str):
    import numpy as np

    if kind == "b":
        return values.astype(np.bool_)
    if kind == "i":
        return values.astype(np.int64)
    return values


class ParquetSink(ColumnSink):
    """Parquet (pyarrow), a row group per chunk; each field's unit in its metadata (``unit``)
    and all of them as JSON in the schema's (``vehcan.units``)."""

    def __init__(self, fh, meta: dict) -> None:
        super().__init__()
        import json

        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise missing_package("pyarrow", None, "a .parquet output") from None
        types = {"f": pa.float64(), "b": pa.bool_(), "i": pa.int64()}
        fields = [pa.field(n, types[KIND[n]], metadata={"unit": UNITS[n]}) for n in COLUMNS]
        schema_meta = {"vehcan.units": json.dumps(UNITS), **{f"vehcan.{k}": str(v)
                                                             for k, v in meta.items()}}
        self._pa = pa
        self.schema = pa.schema(fields, metadata=schema_meta)
        self._writer = pq.ParquetWriter(fh, self.schema)
        self._written = False

    def flush_columns(self, columns: dict) -> None:
        self._writer.write_table(self._pa.table(columns, schema=self.schema))
        self._written = True

    def close(self) -> None:
        super().close()
        if not self._written:                 # no rows: an empty table, with its schema
            self._writer.write_table(self.schema.empty_table())
        self._writer.close()
