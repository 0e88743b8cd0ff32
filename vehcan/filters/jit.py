"""Per-sample kernels: plain Python unless the process asks for compiled ones.

The estimators' per-sample arithmetic lives in kernels: module-level functions of floats, bools and
tuples of floats (no arrays, no objects), which is at once the fastest form for CPython (numpy's
per-call overhead dwarfs the flops of 4- and 5-element arrays) and valid numba nopython code.
`kernel` gives an estimator, when it is constructed, either the function itself or, in a process
that has called `use_compiled`, numba's compiled version of it (cached next to the source, or
where `vehcan._numba_cache` finds a writable place: the first process after an install compiles, a
few seconds; later ones load the cache). Helpers that
kernels call are marked with `helper` and become callable from compiled code in `use_compiled`.
Both forms run the same operations in the same order under IEEE arithmetic (``fastmath`` off), so
their results are identical bit for bit (tested); ``error_model="numpy"`` gives inf/NaN where
Python would raise on a division by zero, and the kernels test for non-finite values either way.

Why not always compiled: importing numba and LLVM costs ~130 MB of resident memory and ~0.5 s of
start-up, twice the rest of the daemon (~65 MB), and the daemon's tick needs only ~0.3 ms of its
10 ms. Throughput jobs (replaying long logs, offline validation, benchmarks) call `use_compiled`:
measured here the modules run 1.3-2.5x faster compiled (slip UKFs 24 -> 10 us a sample), the
strategy as a whole ~1.2-1.5x (the numpy arrays at the modules' boundaries and the strategy's own
code stay Python).
"""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from .._numba_cache import prepare

_helpers: list[tuple[Callable, Callable | None]] = []
_compiled: dict[Callable, Callable] = {}     # kernel -> its numba dispatcher
_registered: set[Callable] = set()           # helpers callable from compiled code
_enabled = False
_cache = False                               # numba's on-disk cache usable (`vehcan._numba_cache`)


def helper(func: Callable, compiled: Callable | None = None) -> Callable:
    """Mark a function that kernels call (it stays a plain function). ``compiled``: another
    implementation with the same results for compiled code (where ``func`` uses something numba
    cannot compile, e.g. math.fsum)."""
    _helpers.append((func, compiled))
    return func


def use_compiled(enabled: bool = True) -> bool:
    """From now on give estimators constructed in this process numba-compiled kernels (or, with
    ``enabled=False``, the Python ones again). Returns whether compiled kernels are in use: False
    when numba is not installed (the Python kernels give the same results, slower)."""
    global _enabled, _cache
    if not enabled:
        _enabled = False
        return False
    _cache = prepare(Path(__file__).parent)     # before numba is imported (NUMBA_CACHE_DIR)
    try:
        import numba  # noqa: F401
    except ImportError:            # pragma: no cover - numba is a dependency
        return False
    _enabled = True
    return True


def _register_helpers() -> None:
    """Make every helper marked so far callable from compiled code (once each)."""
    from numba.extending import overload, register_jitable

    for func, impl in _helpers:
        if func in _registered:
            continue
        if impl is None:
            register_jitable(func)
        else:
            overload(func, jit_options={"error_model": "numpy"})(_typer(impl))
        _registered.add(func)


def _typer(impl: Callable) -> Callable:
    """A numba overload's typing function with ``impl``'s parameter names, returning ``impl``."""
    import inspect

    names = ", ".join(inspect.signature(impl).parameters)
    scope: dict = {"_impl": impl}
    exec(f"def typer({names}):\n    return _impl\n", scope)   # noqa: S102 - names from our code
    return scope["typer"]


def compiled_in_use() -> bool:
    """Whether estimators constructed now get compiled kernels."""
    return _enabled


def kernel(func: Callable) -> Callable:
    """``func`` itself, or its compiled version once `use_compiled` was called."""
    if not _enabled:
        return func
    fast = _compiled.get(func)
    if fast is None:
        from numba import njit

        _register_helpers()
        fast = _compiled[func] = njit(cache=_cache, fastmath=False, error_model="numpy",
                                      nogil=True)(func)
    return fast
