"""numba's ``njit`` when numba is importable, else a no-op decorator (same results, ~100x slower).

Set ``NUMBA_DISABLE_JIT=1`` to run the plant as plain Python (for debugging with pdb). The
compiled code is cached on disk where this account can write (`vehcan._numba_cache`), or not at all.
"""
from __future__ import annotations

from pathlib import Path

from vehcan._numba_cache import prepare

_CACHE = prepare(Path(__file__).parent)    # before numba is imported: it reads NUMBA_CACHE_DIR then

try:  # pragma: no cover - exercised implicitly
    from numba import njit as _njit

    def njit(func):
        return _njit(cache=_CACHE, fastmath=False, error_model="numpy")(func)

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    def njit(func):
        return func

    HAVE_NUMBA = False


def first_call_note(kernel, what: str):
    """A context for a call of ``kernel``: on a terminal, a 'compiling ...' note while its first
    call in this process compiles it (or loads numba's cache); nothing otherwise."""
    import contextlib

    from vehcan.progress import status

    if getattr(kernel, "signatures", True):      # compiled already, or plain Python
        return contextlib.nullcontext()
    return status(f"compiling {what} (a first run; numba caches them)")
