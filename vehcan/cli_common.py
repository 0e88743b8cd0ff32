"""What both command lines (``vehcan`` and ``sim-ecu``) share: exit codes, output paths checked
before any work, files that appear complete or not at all, and Ctrl-C as one line.

Exit codes (both CLIs, documented in their ``--help``):

- 0: done.
- 1 (`EXIT_FAILURE`): a runtime failure — an input file that is missing or cannot be read, a
  log with nothing usable in it, a failed run. One line on stderr.
- 2 (`EXIT_USAGE`): a usage error, found before any work starts — bad arguments, an unknown
  manoeuvre, a bad fault spec, an output path that cannot be written. One line on stderr.
- 130 (`EXIT_INTERRUPTED`, 128 + SIGINT): interrupted by Ctrl-C; 143 (128 + SIGTERM) by SIGTERM.
  One line ("interrupted"), and no output left behind that looks complete.

Outputs are written to a temporary name in the output's own directory and renamed over it at the
end (`atomic_path`, `atomic_file`, `staged_dir`): a rename within one file system is atomic, so a
reader sees either the old file or the complete new one, and a failure or an interrupt leaves
nothing (only SIGKILL can leave a ``.NAME.*.tmp`` behind; the name says what it is).
"""
from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import signal
import stat
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from .errors import VehcanError

EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 128 + signal.SIGINT

#: the epilog of both CLIs' --help
EXIT_STATUS_HELP = ("exit status: 0 done; 1 runtime failure (e.g. an input file that is missing "
                    "or unreadable, a log with nothing usable in it, a failed run); 2 usage "
                    "error, found before any work starts (bad arguments, an unknown manoeuvre, a "
                    "bad fault spec, an output path that cannot be written); 130 interrupted "
                    "by Ctrl-C (143: SIGTERM). Errors are one line on stderr. Output files appear "
                    "complete or not at all: they are written under a temporary name and renamed "
                    "at the end.")

#: what both CLIs' --interface help says about the two udp_multicast variants
#: (`vehcan.can.udp_loopback`)
UDP_MULTICAST_HELP = ("udp_multicast stays on this host: python-can's udp_multicast bound to the "
                      "loopback (multicast TTL 0, sent and joined on 127.0.0.1 only), with a "
                      "warning when this process is not in a private network namespace; "
                      "udp_multicast_lan is python-can's udp_multicast as it is (TTL 1 on the "
                      "default interface: every host on the LAN segment sees the frames and can "
                      "inject its own), with a warning.")


class UsageError(VehcanError):
    """A command line that cannot work as given (exit status 2)."""


class OutputPathError(UsageError):
    """An output path that cannot be written."""


# --------------------------------------------------------------------------- output paths


def check_output_file(path: Path | str) -> Path:
    """``path`` if a file can be written there: not a directory, not an existing non-regular
    file (a device, a FIFO: the rename at the end would replace it), in an existing writable
    directory. Raises `OutputPathError` otherwise (before any work: a long run must not fail at
    its end on its output path)."""
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{path} is a directory, expected a file name")
    if path.exists() and not path.is_file():
        raise OutputPathError(f"{path} exists and is not a regular file")
    _check_writable_dir(path.parent)
    return path


def check_output_dir(path: Path | str) -> Path:
    """``path`` if it is a directory or can be made one (its nearest existing ancestor is a
    writable directory); `OutputPathError` otherwise."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputPathError(f"{path} exists and is not a directory")
    ancestor = path
    while not ancestor.exists():
        if ancestor.parent == ancestor:
            break
        ancestor = ancestor.parent
    if ancestor != path and not ancestor.is_dir():
        raise OutputPathError(f"{ancestor} is not a directory, so {path} cannot be made")
    _check_writable_dir(ancestor)
    return path


def _check_writable_dir(directory: Path) -> None:
    directory = directory if str(directory) else Path(".")
    if not directory.is_dir():
        raise OutputPathError(f"directory {directory} does not exist")
    if not os.access(directory, os.W_OK | os.X_OK):
        raise OutputPathError(f"directory {directory} is not writable")


def argparse_type(check, errors: tuple[type[Exception], ...] = ()):
    """An argparse ``type=`` from a check: its `UsageError` (or one of ``errors``) becomes
    argparse's usage error."""
    import argparse

    caught = (UsageError, *errors)

    def convert(text: str):
        try:
            return check(text)
        except caught as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = check.__name__
    return convert


def file_kind(mode: int) -> str:
    """What a non-regular file is, for messages: 'a directory', 'a FIFO', ..."""
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a file"


# --------------------------------------------------------------------------- atomic outputs


def _temporary_name(final: Path, suffix: str = ".tmp") -> Path:
    return final.parent / f".{final.name}.{os.getpid()}.{secrets.token_hex(3)}{suffix}"


@contextlib.contextmanager
def atomic_path(final: Path | str) -> Iterator[Path]:
    """A temporary path beside ``final`` to write to; renamed to ``final`` when the block ends
    normally, removed when it raises (KeyboardInterrupt included). A symlink ``final`` is
    written through (its target is replaced)."""
    final = Path(final)
    if final.is_symlink():
        final = final.resolve()
    tmp = _temporary_name(final)
    try:
        yield tmp
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


@contextlib.contextmanager
def atomic_file(final: Path | str, mode: str = "w", **open_kwargs) -> Iterator:
    """`atomic_path` as an open file: created at once (so that a path that cannot be written
    fails before the work, not after it), with the permissions a plain ``open`` would give
    (0666 less the umask); flushed and renamed to ``final`` at the end, removed on failure."""
    with atomic_path(final) as tmp:
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0),
                         0o666)
        except OSError as exc:
            raise VehcanError(f"cannot write {final}: {exc.strerror}") from None
        with open(fd, mode, **open_kwargs) as fh:
            yield fh


def write_text_atomic(final: Path | str, text: str) -> None:
    """``final`` holds ``text`` afterwards, or is untouched (`atomic_file`)."""
    with atomic_file(final) as fh:
        fh.write(text)


@contextlib.contextmanager
def staged_dir(final: Path | str) -> Iterator[Path]:
    """A staging directory for the files of an output directory ``final``: when the block ends
    normally each file in it is renamed into ``final`` (made if needed; files already there
    and not written now stay), then the staging directory is removed. When it raises, the
    staging directory goes and ``final`` is as before (removed again if this made it and it is
    empty). The staging directory lives inside ``final`` (same file system: the renames are
    atomic)."""
    final = Path(final)
    if final.exists() and not final.is_dir():
        raise OutputPathError(f"{final} exists and is not a directory")
    made = []
    for d in reversed([final, *final.parents]):
        if not d.exists():
            try:
                d.mkdir()
            except OSError as exc:
                _remove_made(made)
                raise OutputPathError(f"cannot make {d}: {exc.strerror}") from None
            made.append(d)
    stage = final / f".partial.{os.getpid()}.{secrets.token_hex(3)}"
    try:
        stage.mkdir()
        yield stage
        for src in sorted(stage.rglob("*")):
            if src.is_dir():
                continue
            dst = final / src.relative_to(stage)
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        _remove_made(made)
        raise
    shutil.rmtree(stage, ignore_errors=True)


def _remove_made(made: list[Path]) -> None:
    for d in reversed(made):
        with contextlib.suppress(OSError):
            d.rmdir()                      # only if still empty


# --------------------------------------------------------------------------- Ctrl-C


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM, raised in the main thread by `interrupts_raise_once`."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class CleanStop:
    """SIGINT and SIGTERM stop a long-running loop cleanly (``stop()``: it finishes its round and
    saves what it keeps); afterwards `reraise` reports a Ctrl-C as the interrupt it was (one line,
    130), while a SIGTERM, systemd's stop, ends normally (0). Installs its handlers at once."""

    def __init__(self, stop) -> None:
        self.signum: int | None = None

        def handler(signum, frame):
            if self.signum is None:
                self.signum = signum
            stop()

        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)

    def reraise(self) -> None:
        if self.signum == signal.SIGINT:
            raise Interrupted(signal.SIGINT)


#: s: after the first interrupt, the clean-up it starts has this long before a further one
#: ends the process at once (a clean-up that hangs, or an interrupt some library swallowed,
#: must not leave Ctrl-C dead)
CLEANUP_GRACE_S = 10.0


@contextlib.contextmanager
def interrupts_raise_once(prog: str, *signums: int) -> Iterator[None]:
    """Within the block the first of ``signums`` (Ctrl-C's SIGINT, SIGTERM) raises
    `Interrupted`; later ones are ignored for `CLEANUP_GRACE_S`, so that the clean-up the first
    one starts (stopping child processes, removing temporary files) is not cut short and cannot
    print a traceback of its own; after that a further one exits at once (one line, 128 +
    signal). The previous handlers are back when the block ends (``main`` may be called
    in-process, by tests)."""
    previous = {s: signal.getsignal(s) for s in signums}
    first: list[float] = []

    def handler(signum, frame):
        if not first:
            first.append(time.monotonic())
            raise Interrupted(signum)
        if time.monotonic() - first[0] > CLEANUP_GRACE_S:
            os.write(2, f"{prog}: interrupted again: exit without clean-up\n".encode())
            os._exit(128 + signum)

    for s in signums:
        signal.signal(s, handler)
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def interrupt_in(exc: BaseException | None) -> KeyboardInterrupt | None:
    """The interrupt an exception is, or came from (its chain of causes and contexts): numba
    turns a KeyboardInterrupt raised in a Python callback of compiled code into a SystemError
    ("returned a result with an exception set"); a clean-up that fails because of the
    interrupt raises from within its handling."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


#: Set by a parent process that reports an interrupt itself (`child_env`): its children that
#: share the terminal stay silent on Ctrl-C (a terminal's Ctrl-C reaches the whole process
#: group), so the user reads one line, not one per process.
_PARENT_REPORTS = "VEHCAN_PARENT_REPORTS_INTERRUPT"


def child_env(env: dict | None = None) -> dict:
    """An environment for a child process whose Ctrl-C this process reports."""
    return dict(os.environ if env is None else env, **{_PARENT_REPORTS: str(os.getpid())})


@contextlib.contextmanager
def quiet_children() -> Iterator[None]:
    """Children started within the block (with the inherited environment) leave the
    interrupt's one line to this process (`child_env`); the environment is restored after."""
    before = os.environ.get(_PARENT_REPORTS)
    os.environ[_PARENT_REPORTS] = str(os.getpid())
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(_PARENT_REPORTS, None)
        else:
            os.environ[_PARENT_REPORTS] = before


def _is_quiet_child() -> bool:
    return os.environ.get(_PARENT_REPORTS) == str(os.getppid())


def hold_interrupts_if_quiet_child() -> None:
    """In a child whose parent reports Ctrl-C (`child_env`): ignore SIGINT until
    `interrupts_raise_once` takes over, so that a Ctrl-C during this interpreter's imports is no
    traceback (the parent stops this process). Called at the top of the CLI modules."""
    if _is_quiet_child():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def report_interrupt(prog: str, exc: BaseException, *, pending_line: bool = False) -> int:
    """The one line for an interrupt (unless the parent reports it), and its exit status.
    ``pending_line``: a progress line without its newline is on stderr."""
    signum = getattr(exc, "signum", signal.SIGINT)
    if not _is_quiet_child():
        what = "interrupted" if signum == signal.SIGINT else "terminated"
        sys.stderr.write(("\n" if pending_line else "") + f"{prog}: {what}\n")
        sys.stderr.flush()
    return 128 + signum
