"""numba's ``njit`` when numba is importable, else a no-op decorator (same results, ~100x slower).

Set ``NUMBA_DISABLE_JIT=1`` to run the plant as plain Python (for debugging with pdb).
"""
from __future__ import annotations

try:  # pragma: no cover - exercised implicitly
    from numba import njit as _njit

    def njit(func):
        return _njit(cache=True, fastmath=False, error_model="numpy")(func)

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    def njit(func):
        return func

    HAVE_NUMBA = False
