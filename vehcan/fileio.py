"""Reading a small file that a user or the daemon itself gave, without letting it hang or bloat
the process: the configuration, the DBC, the learned-state file; and the checks of a bus log's
path that a command makes before its imports (`check_log_path`, `log_span_s`)."""
from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import VehcanError


class FileRefused(Exception):
    """The file cannot be read as asked; the message says why (without the path)."""


def read_regular_file(path: Path | str, *, limit: int, what: str,
                      follow_symlinks: bool = True) -> bytes:
    """The bytes of ``path`` if it is a regular file of at most ``limit`` bytes; `FileRefused`
    (``what`` names the file in the reason) otherwise, FileNotFoundError if there is none. A
    FIFO, device, socket or directory is refused from its metadata, before a byte is read (a FIFO
    would block, a device could be endless); with ``follow_symlinks`` False a symbolic link is
    refused too (the daemon's own files are never links)."""
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
    if not follow_symlinks:
        flags |= getattr(os, "O_NOFOLLOW", 0)
    try:
        # O_NONBLOCK: opening a FIFO with no writer returns at once instead of hanging
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise
    except PermissionError:
        raise FileRefused(f"not readable (permission denied); make the {what} readable by this "
                          "user") from None
    except OSError as exc:
        if not follow_symlinks and Path(path).is_symlink():
            raise FileRefused(f"a symbolic link; the {what} must be a regular file") from None
        raise FileRefused(f"cannot open the {what} ({exc.strerror or exc})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise FileRefused(f"is a directory; give the {what} itself")
        if not stat.S_ISREG(info.st_mode):
            raise FileRefused(f"not a regular file (a FIFO, device or socket); give the {what} "
                              "as a file")
        if info.st_size > limit:
            raise FileRefused(_too_large(limit, what))
        with os.fdopen(os.dup(fd), "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise FileRefused(f"cannot read the {what} ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if len(data) > limit:
        raise FileRefused(_too_large(limit, what))
    return data


def _too_large(limit: int, what: str) -> str:
    size = f"{limit // 1024} KiB" if limit >= 1024 else f"{limit} bytes"
    return f"larger than {size}; that is not a {what}"


# -- a bus log given to a command, checked before the command loads anything heavy ---------------

#: the suffixes of the logs vehcan reads: candump -L (.log) directly, the others through
#: python-can's readers (`vehcan.can.logs.read_log`)
LOG_SUFFIXES = (".log", ".asc", ".blf", ".csv", ".trc", ".db", ".mf4")
LOG_KINDS = "candump -L .log, .asc, .blf, .csv, .trc, ..."


class LogPathError(VehcanError):
    """A log path that names no readable log file of a format vehcan reads."""


def readable_file(path: Path, error: type[VehcanError] = VehcanError) -> int:
    """The size of ``path`` if it is a readable regular file (not a directory, nor a FIFO that
    would block the reader, nor a device); ``error`` with one line otherwise."""
    from .cli_common import file_kind

    try:
        st = path.stat()
    except FileNotFoundError:
        raise error(f"{path}: no such log file") from None
    except OSError as exc:
        raise error(f"cannot read {path}: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{path} is not a regular file ({file_kind(st.st_mode)})")
    if not os.access(path, os.R_OK):
        raise error(f"cannot read {path}: permission denied")
    return st.st_size


def check_log_path(path: Path | str) -> int:
    """The size of ``path`` if it is a readable regular file whose suffix names a log format
    vehcan reads (`LOG_SUFFIXES`); `LogPathError` otherwise. Only the file's metadata: a command
    calls it before its imports (~1-5 s on a loaded machine), so that a mistyped name is an
    error at once."""
    path = Path(path)
    size = readable_file(path, LogPathError)
    if path.suffix.lower() not in LOG_SUFFIXES:
        raise LogPathError(f"{path}: not a CAN log vehcan reads ({LOG_KINDS})")
    return size


_EDGE = 65536          # bytes read at each end of a log for its time span


def log_span_s(path: Path | str) -> float | None:
    """s from the first to the last frame of a candump -L log, from its first and last lines
    (for a progress bar; 2 x 64 kB read); None for another format or when it cannot tell."""
    path = Path(path)
    if path.suffix.lower() != ".log":
        return None
    try:
        with open(path, "rb") as fh:
            head = fh.read(_EDGE)
            fh.seek(max(0, os.fstat(fh.fileno()).st_size - _EDGE))
            tail = fh.read(_EDGE)
    except OSError:
        return None
    first, last = _stamp(head.splitlines()), _stamp(reversed(tail.splitlines()))
    if first is None or last is None or not last > first:
        return None
    return last - first


def _stamp(lines) -> float | None:
    """The timestamp of the first candump line among ``lines`` (bytes), or None."""
    for line in lines:
        if line.startswith(b"(") and b")" in line:
            try:
                return float(line[1:line.index(b")")])
            except ValueError:
                continue
    return None
