"""Progress bars for the commands that run longer than a few seconds (replay of a long log,
validate, campaign, bench, the first compile of the numerical kernels).

A bar is drawn on standard error only when standard error is a terminal; into a pipe, a file or
the journal nothing is written, so logs and captured output stay clean. ``VEHCAN_PROGRESS=0``
switches the bars off on a terminal too, ``=1`` forces them on (for a terminal multiplexer that
does not look like one).
"""
from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")


def enabled(stream=None) -> bool:
    """Whether a bar would be drawn on ``stream`` (default: standard error)."""
    forced = os.environ.get("VEHCAN_PROGRESS", "").strip()
    if forced in ("0", "1"):
        return forced == "1"
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):      # closed or not a file
        return False


class _Quiet:
    """What `bar` hands out when no bar is drawn: the same calls, doing nothing."""

    def update(self, n: float = 1) -> None:
        pass

    def set_postfix_str(self, text: str) -> None:
        pass

    def set_description_str(self, text: str) -> None:
        pass


@contextlib.contextmanager
def bar(total: float | None, desc: str, *, unit: str = "it", scale: float = 1.0) -> Iterator:
    """A bar of ``total`` units (None: a counter with no end), described by ``desc``; use
    ``.update(n)`` on what it yields. ``scale`` multiplies the counts shown (e.g. samples to s)."""
    if not enabled():
        yield _Quiet()
        return
    from tqdm import tqdm

    with tqdm(total=total, desc=desc, unit=unit, unit_scale=scale if scale != 1.0 else False,
              file=sys.stderr, dynamic_ncols=True, leave=False, mininterval=0.25) as t:
        yield t


def track(items: Iterable[T], desc: str, *, total: int | None = None, unit: str = "it") -> Iterator[T]:
    """``items`` one by one, with a bar while they are consumed."""
    if total is None:
        try:
            total = len(items)            # type: ignore[arg-type]
        except TypeError:
            total = None
    with bar(total, desc, unit=unit) as b:
        for item in items:
            yield item
            b.update(1)


@contextlib.contextmanager
def status(desc: str) -> Iterator[None]:
    """A one-line 'working...' note for a step of unknown length (the first compile), erased
    when it is done; nothing when standard error is not a terminal."""
    if not enabled():
        yield
        return
    sys.stderr.write(f"{desc} ...")
    sys.stderr.flush()
    try:
        yield
    finally:
        sys.stderr.write("\r\x1b[2K")
        sys.stderr.flush()
