"""Read bus logs (`read_log`): candump -L .log lines parsed here directly, any other log
python-can reads (.asc, .blf, .csv, .trc) through its readers, as (timestamp s, `frame_key`,
data, is_error), with what was found in a `LogInfo`. Whatever the file holds, what cannot be
used is one `LogError` line, and lines are read with a length cap (`MAX_LINE`). Opening a live
bus is `vehcan.can.bus`, which re-exports this module's public names (python-can, likewise,
keeps its log readers in `can.io`, apart from `can.bus`)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import VehcanError
from ..fileio import readable_file
from .codec import frame_key

CAN_ERR_FLAG = 0x20000000          # SocketCAN: an error frame's identifier field


class LogError(VehcanError):
    """A log file that cannot be read, or whose frames cannot be used as they are."""


class MixedChannelsError(LogError):
    """Wanted frames from more than one channel (bus) of a multi-channel log."""

    def __init__(self, path: Path, first: str, second: str) -> None:
        super().__init__(f"{path}: vehcan sensor frames come from more than one channel "
                         f"({first!r}, then {second!r}): the log holds several buses; choose one "
                         "with --channel NAME")
        self.channels = (first, second)


#: characters: a longer line is not a frame (a candump -L line of a CAN FD frame with a 29-bit
#: ID on a 15-character interface is under 200). Longer lines are skipped unread and counted,
#: so that a file without newlines (a 1 GB sparse file) is never held in memory whole.
MAX_LINE = 4096
_CHUNK = 1 << 20            # bytes read at a time
_MAX_KEPT = 4096            # distinct IDs / channels remembered (the report names a few)


@dataclass
class LogInfo:
    """What `read_log` found, filled in as it reads (complete once it has ended)."""

    size: int = 0             # bytes
    lines: int = 0            # text lines (candump, .asc, .csv, .trc) or records (.blf)
    frames: int = 0           # of those, CAN frames (any ID)
    malformed: int = 0        # lines that are not a frame (candump; python-can skips its own)
    overlong: int = 0         # lines longer than MAX_LINE, skipped
    nonfinite: int = 0        # frames with a NaN or infinite timestamp, skipped
    passed: int = 0           # frames passed on (wanted IDs, the chosen channel)
    other_channel: int = 0    # wanted frames skipped: on another channel than the chosen one
    ids: set = field(default_factory=set)         # frame keys seen, error frames as 0x20000000
    channels: set = field(default_factory=set)    # channels the wanted frames were on
    channel: str | None = None                    # the channel passed on, where one was chosen

    def skipped(self) -> str:
        """What was skipped, e.g. '3 malformed lines, 1 over-long line'; '' if nothing."""
        return ", ".join(_count(n, one, many) for n, one, many in (
            (self.malformed, "malformed line", "malformed lines"),
            (self.overlong, "over-long line", "over-long lines"),
            (self.nonfinite, "frame with a NaN/infinite timestamp",
             "frames with a NaN/infinite timestamp"),
            (self.other_channel, "sensor frame on another channel",
             "sensor frames on other channels")) if n)

    def describe(self) -> str:
        """e.g. '15010 lines, 15010 frames, IDs seen: 0x100 0x101 ... (12 distinct)'."""
        if self.size == 0:
            return "the file is empty"
        parts = [_count(self.lines, "line", "lines"), _count(self.frames, "frame", "frames")]
        if self.overlong:
            parts.append(_count(self.overlong, "over-long line", "over-long lines") + " skipped")
        if self.nonfinite:
            parts.append(f"{self.nonfinite} with a NaN/infinite timestamp skipped")
        if self.ids:
            shown = sorted(self.ids)
            text = " ".join(_id_text(k) for k in shown[:12])
            more = f" ... ({len(shown)}{'+' if len(shown) >= _MAX_KEPT else ''} distinct)" \
                if len(shown) > 12 else ""
            parts.append(f"IDs seen: {text}{more}")
        if self.channels:
            parts.append("sensor frames on channel(s): " + ", ".join(sorted(self.channels)[:8]))
        return ", ".join(parts)


def _count(n: int, one: str, many: str) -> str:
    return f"1 {one}" if n == 1 else f"{n} {many}"


def _id_text(key: int) -> str:
    if key == CAN_ERR_FLAG:
        return "error-frames"
    if key & 0x80000000:
        return f"0x{key & 0x1FFFFFFF:08X}(ext)"
    return f"0x{key:03X}"


def _text_chunks(fh, info: LogInfo):
    """The lines of a binary file as lists of text lines (latin-1: any byte is a character, so
    a binary file is lines that are not frames, never a decoding error; no newline), read
    `_CHUNK` bytes at a time; a line longer than `MAX_LINE` is skipped and counted in
    ``info.overlong``. Memory: one chunk and one line."""
    tail = ""
    skipping = False                    # inside an over-long line
    while chunk := fh.read(_CHUNK):
        lines = chunk.decode("latin-1").split("\n")
        if skipping:
            if len(lines) == 1:
                continue
            del lines[0]                 # the over-long line's end
            skipping = False
        else:
            lines[0] = tail + lines[0]
        tail = lines.pop()
        if len(tail) > MAX_LINE:
            info.overlong += 1
            info.lines += 1
            skipping, tail = True, ""
        n = len(lines)
        if n and max(map(len, lines)) > MAX_LINE:
            lines = [line for line in lines if len(line) <= MAX_LINE]
            info.overlong += n - len(lines)
        info.lines += n
        yield lines
    if tail:
        info.lines += 1
        yield [tail]


def _read_candump(path, fh, ids, channel, one_channel, info: LogInfo):
    """candump -L lines '(1700000000.000010) vcan0 101#DF00000000000000 [R|T]', parsed directly:
    python-can's generic reader costs ~10 us a line, this ~1 us. The ID's width gives the frame
    format, as candump writes it: 3 hex digits a standard frame, 8 an extended one (yielded with
    its `frame_key`, i.e. `EFF_FLAG` set) or, with CAN_ERR_FLAG, an error frame (passed on
    flagged). Remote frames, malformed lines and non-finite timestamps are skipped. The ID
    field's text is parsed once per distinct ID (a log has a few dozen), so a frame with an ID
    not in ``ids`` (`frame_key`s) costs only the split. Channels: see `read_log`."""
    id_of: dict[str, tuple[int, bool] | None] = {}     # ID text -> (frame key, is error) or None: skip
    fromhex = bytes.fromhex
    isfinite = math.isfinite
    chosen = channel is not None
    malformed = passed = other = nonfinite = 0
    try:
        for lines in _text_chunks(fh, info):
            for line in lines:
                try:
                    stamp, chan, frame = line.split(maxsplit=3)[:3]
                    ident, sep, data = frame.partition("#")
                    if not sep or stamp[0] != "(":
                        raise ValueError(line)
                    known = id_of.get(ident, False)
                    if known is False:
                        frame_id = int(ident, 16)
                        extended = len(ident) == 8
                        if not (extended or (len(ident) == 3 and frame_id <= 0x7FF)):
                            raise ValueError(ident)
                        is_error = extended and bool(frame_id & CAN_ERR_FLAG)
                        key = frame_key(frame_id & 0x1FFFFFFF, extended and not is_error)
                        if len(info.ids) < _MAX_KEPT:
                            info.ids.add(CAN_ERR_FLAG if is_error else key)
                        wanted = is_error or ids is None or key in ids
                        known = (key, is_error) if wanted else None
                        if len(id_of) < _MAX_KEPT:
                            id_of[ident] = known
                    if known is None or data.startswith("R"):
                        continue
                    t = float(stamp[1:-1])
                    payload = fromhex(data.replace(".", ""))
                except ValueError:
                    malformed += 1
                    continue
                if not isfinite(t):
                    nonfinite += 1
                    continue
                if chan != channel:
                    if channel is None:
                        if one_channel and not known[1]:
                            channel = chan          # the first sensor frame's channel
                            info.channels.add(chan)
                    elif chosen or known[1]:
                        other += 1
                        if len(info.channels) < _MAX_KEPT:
                            info.channels.add(chan)
                        continue
                    else:
                        raise MixedChannelsError(path, channel, chan)
                passed += 1
                yield t, known[0], payload, known[1]
    finally:
        info.frames = info.lines - info.overlong - malformed
        info.malformed = malformed
        info.nonfinite, info.passed, info.other_channel = nonfinite, passed, other
        info.channel = channel


#: python-can's readers of the text formats, which take any iterable of lines (`_CappedText`)
_TEXT_READERS = {".asc": "ASCReader", ".csv": "CSVReader", ".trc": "TRCReader"}
#: the header of python-can's CSV format (its first line)
CSV_HEADER = "timestamp,arbitration_id,extended,remote,error,dlc,data"


class _CappedText:
    """A binary file as the text file python-can's line readers iterate over: lines of at most
    `MAX_LINE` characters (`_text_chunks`; python-can reads a line whole, however long)."""

    def __init__(self, fh, info: LogInfo) -> None:
        self._fh = fh
        self._lines = (line + "\n" for lines in _text_chunks(fh, info) for line in lines)

    def __iter__(self):
        return self

    def __next__(self) -> str:
        return next(self._lines)

    def close(self) -> None:
        self._fh.close()


def _read_python_can(path: Path, fh, ids, channel, one_channel, info: LogInfo):
    """Any other log python-can reads (.asc, .blf, .csv, .trc; others by `can.LogReader`). Its
    readers stop at the first line they cannot parse: that is a `LogError` naming the line."""
    import can

    suffix = path.suffix.lower()
    if suffix == ".csv":
        first = fh.readline(MAX_LINE + 1).decode("latin-1").strip()
        fh.seek(0)
        if first != CSV_HEADER:
            hint = (" (it looks like a 'sim-ecu simulate' table of the plant's truth; record a bus "
                    "log with 'sim-ecu record')" if first.startswith("t,X,Y,") else "")
            raise LogError(f"{path}: not a python-can CSV log: its first line is {first[:48]!r}, "
                           f"expected {CSV_HEADER!r}{hint}")
    kind = suffix.lstrip(".").upper() or "this"
    chosen = channel is not None
    records = 0
    try:
        if suffix in _TEXT_READERS:
            reader = getattr(can, _TEXT_READERS[suffix])(_CappedText(fh, info))
        elif suffix == ".blf":
            reader = can.BLFReader(fh)
        else:
            reader = can.LogReader(str(path))
        for msg in reader:
            records += 1
            info.frames += 1
            if suffix not in _TEXT_READERS:
                info.lines += 1
            key = frame_key(msg.arbitration_id, msg.is_extended_id)
            is_error = bool(msg.is_error_frame)
            if len(info.ids) < _MAX_KEPT:
                info.ids.add(CAN_ERR_FLAG if is_error else key)
            if msg.is_remote_frame or (ids is not None and not is_error and key not in ids):
                continue
            t = float(msg.timestamp)
            if not math.isfinite(t):
                info.nonfinite += 1
                continue
            chan = "" if msg.channel is None else str(msg.channel)
            if chan != channel:
                if channel is None:
                    if one_channel and not is_error:
                        channel = info.channel = chan
                        info.channels.add(chan)
                elif chosen or is_error:
                    info.other_channel += 1
                    if len(info.channels) < _MAX_KEPT:
                        info.channels.add(chan)
                    continue
                else:
                    raise MixedChannelsError(path, channel, chan)
            info.passed += 1
            yield t, key, bytes(msg.data), is_error
    except LogError:
        raise
    except Exception as exc:      # noqa: BLE001 - a third-party parser on any input: one line
        where = f"line {info.lines}" if suffix in _TEXT_READERS else f"record {records + 1}"
        detail = " ".join(str(exc).split())[:160]
        raise LogError(f"{path}: not a readable {kind} log (at {where}: {type(exc).__name__}"
                       f"{': ' + detail if detail else ''})") from None


def check_log_file(path: Path) -> int:
    """The size of ``path`` if it is a readable regular file (not a directory, nor a FIFO that
    would block the reader, nor a device); `LogError` otherwise."""
    return readable_file(Path(path), LogError)


def read_log(path, ids=None, *, channel: str | None = None, one_channel: bool = False,
             info: LogInfo | None = None):
    """Yield (timestamp s, `frame_key`, data, is_error) from a candump -L .log (parsed directly)
    or any other log python-can reads (.asc, .blf, .csv, .trc). With ``ids`` (`frame_key`s),
    frames with other keys are skipped (error frames always pass). Channels (candump's
    interface column, python-can's ``msg.channel``): with ``channel``, only that channel's
    frames pass; with ``one_channel``, the first wanted non-error frame's channel is the
    log's, and a wanted frame on another channel is a `MixedChannelsError` (a ``candump -L any``
    log of two buses with the same IDs). ``info`` (`LogInfo`) is filled in with what was found.
    Anything that is not a readable log of the format is a `LogError` (never another
    exception), lines are read with a length cap (`MAX_LINE`), and NaN or infinite timestamps
    are skipped."""
    path = Path(path)
    info = LogInfo() if info is None else info
    info.size = check_log_file(path)
    if info.size == 0:
        return
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise LogError(f"cannot read {path}: {exc.strerror}") from None
    try:
        read = _read_candump if path.suffix.lower() == ".log" else _read_python_can
        yield from read(path, fh, ids, channel, one_channel, info)
    except OSError as exc:
        raise LogError(f"cannot read {path}: {exc.strerror or exc}") from None
    finally:
        fh.close()
