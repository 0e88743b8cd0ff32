"""The ASAM MDF 4 output (``vehcan replay --out e.mf4``, through asammdf, the optional extra
``mf4``) and the one place that keeps asammdf out of the daemon (`keep_asammdf_out`).

One channel group: its master channel is the sample time ``t`` (s); every other column of
`vehcan.outputs.COLUMNS` is a channel of its own with its unit, a validity flag too (uint8,
1 = valid), so that a tool that knows nothing of vehcan shows them. Columns: docs/outputs.md."""
from __future__ import annotations

import sys

from .outputs import COLUMNS, KIND, UNITS, ColumnSink, missing_package

#: MDF comment of the file
COMMENT = "vehcan replay: estimates, 1-sigma and validity (units SI; docs/outputs.md)"


def keep_asammdf_out() -> None:
    """Make ``import asammdf`` fail (ImportError) in this process, unless it is imported
    already. For the daemon: python-can imports asammdf at ``import can`` whenever it is
    installed (can.io.mf4, for its optional MF4 reader and writer, which it then leaves off
    on ImportError), and that cost ~73 MB of resident memory (71 -> 144 MB measured) for a
    format the daemon never reads or writes. Call it before python-can is imported."""
    sys.modules.setdefault("asammdf", None)      # a None entry: the import raises ImportError


def _asammdf():
    try:
        import asammdf
    except ImportError:
        raise missing_package("asammdf", "mf4", "a .mf4 output (ASAM MDF 4)") from None
    return asammdf


class Mf4Sink(ColumnSink):
    """`vehcan.outputs.ColumnSink` into an MDF 4 file written to ``fh`` at `close`."""

    def __init__(self, fh, meta: dict) -> None:
        super().__init__()
        self._asammdf = _asammdf()
        self._fh = fh
        self._mdf = self._asammdf.MDF(version="4.10")
        self._mdf.header.comment = COMMENT + "".join(f"; {k}: {v}" for k, v in meta.items())
        self._started = False

    def flush_columns(self, columns: dict) -> None:
        import numpy as np

        t = columns["t"]
        values = [(columns[n].astype(np.uint8) if KIND[n] == "b" else columns[n])
                  for n in COLUMNS if n != "t"]
        if not self._started:
            signals = [self._asammdf.Signal(v, t, name=n, unit=UNITS[n])
                       for n, v in zip((c for c in COLUMNS if c != "t"), values)]
            self._mdf.append(signals, comment="vehcan estimates", common_timebase=True)
            self._started = True
        else:
            self._mdf.extend(0, [(t, None)] + [(v, None) for v in values])

    def close(self) -> None:
        super().close()
        self._mdf.save(self._fh, overwrite=True)
        self._mdf.close()


def read_mf4(path) -> tuple[dict, dict]:
    """(column -> array, column -> unit) of a vehcan .mf4 output (flags as bool arrays)."""
    import numpy as np

    asammdf = _asammdf()
    with asammdf.MDF(str(path)) as mdf:
        names = [n for n in mdf.channels_db if n in UNITS and n != "t"]
        if not names:
            from .outputs import OutputFormatError

            raise OutputFormatError(f"{path}: an MDF file without vehcan's estimate channels "
                                    "(a bus log? 'vehcan plot' replays .log/.asc/.blf logs)")
        columns, units = {}, {"t": "s"}
        for name in names:
            sig = mdf.get(name)
            if "t" not in columns:
                columns["t"] = np.asarray(sig.timestamps, float)
            columns[name] = (np.asarray(sig.samples) != 0 if KIND[name] == "b"
                             else np.asarray(sig.samples, float))
            units[name] = sig.unit or UNITS[name]
    return columns, units
