"""Reading a configuration file strictly: the bytes, the TOML, and its tables as typed values.

The file must be a regular file of at most `MAX_CONFIG_BYTES`, UTF-8 (a BOM is accepted); a FIFO,
a device or a directory is refused without reading from it. A TOML error is one line that names the
line (and, for a key given twice, the key and where it was first given); a table's unknown key,
missing value or value of the wrong type is one line that names the key. Every refusal is a
`ConfigError`. `vehcan.config` holds what the values mean (the dataclasses, `load_config`) and
re-exports the public names here.
"""
from __future__ import annotations

import math
import re
import sys
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from . import fileio
from .errors import VehcanError


#: bytes; the shipped file is ~8 KiB. A bigger file is not a configuration written by hand.
MAX_CONFIG_BYTES = 1 << 20


class ConfigError(VehcanError):
    """The configuration file is missing, malformed, or has a bad key or value."""


def read_regular_file(path: Path, *, limit: int, what: str) -> bytes:
    """`vehcan.fileio.read_regular_file` with its refusals as one-line `ConfigError`s."""
    try:
        return fileio.read_regular_file(path, limit=limit, what=what)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except fileio.FileRefused as exc:
        raise ConfigError(f"{path}: {exc}") from None


_TOML_AT = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*$")
_TOML_KEY = re.compile(r"""^\s*((?:"[^"]*"|'[^']*'|[A-Za-z0-9_-]+)"""
                       r"""(?:\s*\.\s*(?:"[^"]*"|'[^']*'|[A-Za-z0-9_-]+))*)\s*=""")
_TOML_TABLE = re.compile(r"^\s*\[\[?\s*([^\]]*?)\s*\]\]?")


def _key_text(key: str) -> str:
    return ".".join(part.strip().strip("\"'") for part in key.split("."))


def _toml_error(path: Path, text: str, exc: Exception) -> ConfigError:
    """tomllib's error as one line that names the line and, for a key given twice, the key and
    where it was first given."""
    message = str(exc)
    at = _TOML_AT.search(message)
    if not at:
        return ConfigError(f"{path}: not valid TOML ({_one_line(message)})")
    reason = message[:at.start()]
    number = int(at.group(1))
    lines = text.splitlines()
    line = lines[number - 1] if 0 < number <= len(lines) else ""
    if reason.startswith(("Cannot overwrite a value", "Cannot declare", "Cannot mutate")):
        header = _TOML_TABLE.match(line)
        if header:
            return ConfigError(f"{path}: line {number}: table [{header.group(1)}] is given twice "
                               "(or clashes with a key of that name)")
        key = _TOML_KEY.match(line)
        if key:
            name = _key_text(key.group(1))
            table, first = "", None
            for k in range(number - 2, -1, -1):             # back to this line's table header
                head = _TOML_TABLE.match(lines[k])
                if head:
                    table = head.group(1)
                    break
                other = _TOML_KEY.match(lines[k])
                if other and _key_text(other.group(1)) == name:
                    first = k + 1
            where = f" in [{table}]" if table else ""
            since = f" (first on line {first})" if first else ""
            return ConfigError(f"{path}: line {number}: duplicate key {name!r}{where}{since}; "
                               "give each key once")
    shown = line.strip()
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    return ConfigError(f"{path}: line {number}: not valid TOML ({reason}): {shown}")


def _read_toml(path: Path) -> dict[str, Any]:
    data = read_regular_file(path, limit=MAX_CONFIG_BYTES, what="configuration file")
    if data.startswith(b"\xef\xbb\xbf"):       # a UTF-8 byte-order mark, as some editors write
        data = data[3:]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        number = data[:exc.start].count(b"\n") + 1
        raise ConfigError(f"{path}: line {number}: not UTF-8 text (byte 0x{data[exc.start]:02x}); "
                          "save the file as UTF-8") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _toml_error(path, text, exc) from None
    except RecursionError:        # tomllib parses nested arrays and inline tables recursively
        raise ConfigError(f"{path}: not valid TOML (arrays or tables nested too deep)") from None


def _table(raw: dict[str, Any], section: str, path: Path) -> dict[str, Any]:
    value = raw.get(section, {})
    if not isinstance(value, dict):
        raise ConfigError(f"{path}: {section} must be a table ([{section}] with key = value "
                          f"lines), not {_shown(value)}")
    return value


_POSITIVE_EXCEPT = {"antiroll_front", "antiroll_rear", "roll_centre_height_front",
                    "roll_centre_height_rear", "rolling_resistance_coefficient", "drag_area"}


def _build(cls, table: dict[str, Any], section: str, path: Path):
    names = {f.name for f in fields(cls)}
    for key in table:
        if key not in names:
            raise ConfigError(f"{path}: [{section}] unknown key {key!r} "
                              f"(allowed: {', '.join(sorted(names))})")
    values = {}
    for f in fields(cls):
        if f.name not in table:
            if f.default is not MISSING:
                continue
            raise ConfigError(f"{path}: [{section}] {f.name} is missing")
        value = table[f.name]
        if f.name == "absent":
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise ConfigError(f"{path}: [{section}] absent must be a list of input names, "
                                  f'e.g. ["accel_z", "roll_rate", "pitch_rate"], not {_shown(value)}')
            values[f.name] = tuple(value)
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: [{section}] {f.name} must be a number, not {_shown(value)}")
        value = float(value)
        if not math.isfinite(value) or value < 0 or (value == 0 and f.name not in _POSITIVE_EXCEPT):
            raise ConfigError(f"{path}: [{section}] {f.name} = {value} must be a positive finite number")
        values[f.name] = value
    try:
        return cls(**values)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    except TypeError as exc:
        raise ConfigError(f"{path}: [{section}] {_one_line(exc)}") from None


def _typed(where: str, value: Any, kind: Any) -> Any:
    """``value`` as the type a tuning field declares (``kind``: the annotation, a type or its name
    as a string under ``from __future__ import annotations``)."""
    name = kind if isinstance(kind, str) else getattr(kind, "__name__", str(kind))
    if name == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} must be a number, not {_shown(value)}")
        if math.isnan(value):
            raise ConfigError(f"{where} must be a number, not nan")
        return float(value)
    if name == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} must be an integer, not {_shown(value)}")
        return value
    if name == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, not {_shown(value)}")
        return value
    if name == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, not {_shown(value)}")
        return value
    raise ConfigError(f"{where}: a value of type {name} cannot be set from a configuration file")


def _shown(value: Any) -> str:
    """A TOML value as the user wrote it, shortened to fit a one-line message."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, dict):
        text = "a table"
    elif isinstance(value, list):
        text = "an array"
    else:
        text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _one_line(exc: BaseException | str) -> str:
    return " ".join(str(exc).split())
