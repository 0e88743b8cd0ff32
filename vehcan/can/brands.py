"""A brand's end-to-end protection and DBC catalogue, through opendbc (the optional ``[cars]`` extra).

Production cars protect their chassis messages with the brand's own alive counter and checksum:
Volkswagen MQB/MEB a CRC-8 over the payload and a per-message magic byte, Toyota a byte sum,
Honda a nibble sum, Hyundai/Kia CAN-FD a CRC-16, and so on. opendbc (commaai's DBC catalogue,
on PyPI) attaches the right function to each checksum signal of its DBCs by the DBC's name, and
marks each counter signal. vehcan depends on it for this, and copies none of it: this module is
the only one that imports opendbc, and only when a signal map asks for ``protection = "opendbc"``
or names a DBC as ``opendbc:NAME``.

A message is checked as opendbc's own parser checks it: the checksum field against the brand's
function over the frame, and the counter field (its own width: 2 to 8 bits) for continuity in
vehcan's `MessageHealth` (a repeated value is a frozen sender, a jump lost frames).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..config import ConfigError

CATALOGUE_PREFIX = "opendbc:"
_ORPHAN_COMMENT = re.compile(r"^CM_ \d+ ")      # a comment with no BO_/SG_/BU_ before the id
_EXTRA = ("opendbc is not installed: a brand's DBC catalogue and checksums come with vehcan's "
          "optional extra, pip install 'vehcan[cars]' (opendbc needs Python 3.11 or 3.12)")


def _opendbc():
    try:
        import opendbc                      # noqa: F401
        from opendbc.can import dbc as odbc
    except ImportError:
        raise ConfigError(_EXTRA) from None
    return odbc


def available() -> bool:
    """Whether opendbc can be imported here."""
    try:
        _opendbc()
    except ConfigError:
        return False
    return True


def load_catalogue(name: str):
    """opendbc's DBC ``name`` (e.g. 'vw_mqb') as a cantools database; ConfigError naming the
    catalogue's nearest entries if there is none by that name."""
    import cantools

    odbc = _opendbc()
    from opendbc import DBC_PATH, get_generated_dbcs

    path = Path(DBC_PATH) / f"{name}.dbc"
    generated = get_generated_dbcs()
    text = None
    if path.is_file():
        text = path.read_text(encoding="utf-8", errors="replace")
    elif name in generated:
        text = generated[name]
    if text is not None:
        try:
            return cantools.database.load_string(text, strict=False)
        except Exception as exc:       # noqa: BLE001 - cantools raises several types
            first = " ".join(str(exc).split())[:160]
        # opendbc's own parser skips a comment it cannot place; cantools refuses the file.
        # hyundai_kia_generic has one: 'CM_ 145 "..."' without its object type (BO_).
        kept = "\n".join(line for line in text.splitlines() if not _ORPHAN_COMMENT.match(line))
        try:
            return cantools.database.load_string(kept, strict=False)
        except Exception:              # noqa: BLE001
            raise ConfigError(f"opendbc's {name}: cantools cannot read it ({first})") from None
    known = sorted({p.stem for p in Path(DBC_PATH).glob("*.dbc")} | set(generated))
    near = [k for k in known if k.split("_")[0] == name.split("_")[0]] or known[:12]
    del odbc
    raise ConfigError(f"opendbc has no DBC {name!r} (e.g. {', '.join(near[:12])})")


@dataclass(frozen=True)
class BrandCheck:
    """One message's checksum and counter as opendbc defines them."""

    address: int
    checksum: object | None        # opendbc Signal with calc_checksum, or None
    counter: object | None         # opendbc Signal of the counter, or None

    @property
    def modulus(self) -> int:
        return 1 << self.counter.size if self.counter is not None else 16

    def verify(self, data: bytes) -> tuple[bool, int | None]:
        """(checksum right, counter value or None) of one frame."""
        from opendbc.can.parser import get_raw_value

        ok = True
        if self.checksum is not None:
            expected = self.checksum.calc_checksum(self.address, self.checksum, bytearray(data))
            ok = get_raw_value(data, self.checksum) == expected
        counter = get_raw_value(data, self.counter) if self.counter is not None else None
        return ok, counter


def brand_check(dbc_name: str, message: str, where: str) -> BrandCheck:
    """The checksum and counter of ``message`` in opendbc's DBC ``dbc_name`` (a catalogue name
    or a DBC file's path: opendbc picks the brand's function by the file's name). ConfigError if
    the message has neither: declare it ``protection = "none"`` then."""
    odbc = _opendbc()
    try:
        db = odbc.DBC(dbc_name)
    except (OSError, FileNotFoundError) as exc:
        raise ConfigError(f"{where}: opendbc cannot read {dbc_name} ({exc})") from None
    msg = db.name_to_msg.get(message)
    if msg is None:
        raise ConfigError(f"{where}: opendbc's {dbc_name} has no message {message}")
    checksum = next((s for s in msg.sigs.values() if s.type > odbc.SignalType.COUNTER
                     and s.calc_checksum is not None), None)
    counter = next((s for s in msg.sigs.values() if s.type == odbc.SignalType.COUNTER), None)
    if checksum is None and counter is None:
        raise ConfigError(f"{where}: {message} has no checksum or counter in opendbc's "
                          f"{Path(dbc_name).stem}: declare its protection = \"none\"")
    return BrandCheck(msg.address, checksum, counter)
