"""Where numba keeps its compiled kernels on disk, decided once per process before numba is imported.

numba's ``cache=True`` writes next to the source (``__pycache__``) or in ``~/.cache/numba``, and
raises ``RuntimeError: cannot cache function ...: no locator available`` when neither is writable:
a root-owned install run by a service account (systemd's DynamicUser= with ProtectHome=, or
``runuser -u nobody`` with ``HOME=/nonexistent``). `prepare` finds a place numba can use, in order:
an explicit ``NUMBA_CACHE_DIR``; numba's own places; ``$CACHE_DIRECTORY/numba`` (systemd's
CacheDirectory=), ``$XDG_CACHE_HOME/vehcan/numba``, ``~/.cache/vehcan/numba`` (the first writable
one becomes ``NUMBA_CACHE_DIR``). With none, kernels compile without a cache (the same results,
compiled anew in every process) and one warning says so. Never a shared directory such as /tmp:
another account could plant compiled code there. docs/service.md describes the units' cache.
"""
from __future__ import annotations

import logging
import os
import sys
import tempfile
from collections.abc import MutableMapping
from pathlib import Path

_log = logging.getLogger(__name__)
_decision: bool | None = None


def writable(path: Path) -> bool:
    """Whether ``path`` exists or can be made and takes a new file (numba's own test of a place)."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def candidates(env: MutableMapping[str, str]) -> list[Path]:
    """The per-user places for the cache, best first (see the module's docstring)."""
    out = []
    cache_directory = env.get("CACHE_DIRECTORY", "").split(":")[0]   # systemd: a ':' list
    if cache_directory:
        out.append(Path(cache_directory) / "numba")
    if env.get("XDG_CACHE_HOME"):
        out.append(Path(env["XDG_CACHE_HOME"]) / "vehcan" / "numba")
    home = _home(env)
    if home is not None:
        out.append(home / ".cache" / "vehcan" / "numba")
    return out


def _home(env: MutableMapping[str, str]) -> Path | None:
    home = env.get("HOME") or os.path.expanduser("~")
    return None if home.startswith("~") else Path(home)


def decide(source_dir: Path, env: MutableMapping[str, str]) -> tuple[bool, str | None]:
    """(whether ``cache=True`` works, the reason when not) for kernels under ``source_dir``;
    sets ``env["NUMBA_CACHE_DIR"]`` when that is what makes it work."""
    explicit = env.get("NUMBA_CACHE_DIR", "")
    if explicit and writable(Path(explicit)):
        return True, None
    if writable(source_dir / "__pycache__"):                      # numba's in-tree cache
        return True, None
    home = _home(env)
    user_wide = (Path(env["XDG_CACHE_HOME"]) if env.get("XDG_CACHE_HOME") else
                 None if home is None else home / ".cache")
    if user_wide is not None and writable(user_wide / "numba"):
        return True, None                                         # numba's user-wide cache
    if explicit:    # the place asked for is not writable: say so, never redirect it elsewhere
        return False, f"NUMBA_CACHE_DIR={explicit} is not writable"
    for place in candidates(env):
        if writable(place):
            env["NUMBA_CACHE_DIR"] = str(place)
            return True, None
    places = [source_dir / "__pycache__", *([] if user_wide is None else [user_wide / "numba"]),
              *candidates(env)]
    tried = ", ".join(str(p) for p in places)
    return False, f"no writable place for it (tried {tried})"


def prepare(source_dir: Path) -> bool:
    """Whether kernels under ``source_dir`` may be declared with ``cache=True``; the first call
    in a process decides (and may set ``NUMBA_CACHE_DIR``), later calls return that answer."""
    global _decision
    if _decision is not None:
        return _decision
    before = os.environ.get("NUMBA_CACHE_DIR", "")
    _decision, reason = decide(source_dir, os.environ)
    if reason is not None:
        _log.warning("vehcan: numba's on-disk cache is off, %s; kernels compile anew in each "
                     "process (set NUMBA_CACHE_DIR, or CacheDirectory= in a unit)", reason)
    if "numba" in sys.modules and os.environ.get("NUMBA_CACHE_DIR", "") != before:
        from numba.core import config                             # imported earlier: re-read

        config.reload_config()
    return _decision
