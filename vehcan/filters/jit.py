"""numba's ``njit`` for the estimators' per-sample kernels, or a no-op when numba is missing.

The kernels are written as plain scalar code (loops over 4 wheels or 5 states, ``math`` only), so
the fallback runs the very same code as Python, ~50x slower. Compiled functions are cached next to
the source (``cache=True``): the first process after an install compiles them (a few seconds, once),
later ones load the cache. ``fastmath`` stays off so the floating-point results are IEEE's, the same
operation by operation as the Python they replace; ``error_model="numpy"`` makes a division by zero
give inf/NaN, which every kernel checks for, instead of raising. ``NUMBA_DISABLE_JIT=1`` runs the
Python (for pdb).
"""
from __future__ import annotations

try:  # pragma: no cover - exercised implicitly
    from numba import njit as _njit

    def njit(func):
        return _njit(cache=True, fastmath=False, error_model="numpy", nogil=True)(func)

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    def njit(func):
        return func

    HAVE_NUMBA = False
