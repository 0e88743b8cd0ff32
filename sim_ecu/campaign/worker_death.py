"""A worker process of the embedded cluster dies with the campaign's process, whatever it is doing.

Dask's own watch (a thread in the worker that exits when a pipe from its parent closes) needs the
worker's interpreter lock: a case deep in compiled code holds it, and its worker outlived a killed
campaign until the case ended. Here the kernel does it instead: the worker asks for SIGKILL when
its parent dies (Linux ``prctl(PR_SET_PDEATHSIG)``), as a dask preload run when it starts. The
campaign's pid (`PARENT_ENV`, in the worker's environment) closes the race of a parent that died
before the worker asked. Elsewhere than Linux this does nothing and Dask's watch is all there is.
"""
from __future__ import annotations

import ctypes
import os
import signal
import sys

PARENT_ENV = "SIM_ECU_CAMPAIGN_PARENT_PID"
_PR_SET_PDEATHSIG = 1          # linux/prctl.h


def die_with_parent() -> bool:
    """SIGKILL this process when its parent dies; exit now if the parent named by `PARENT_ENV`
    is already gone. False where the kernel offers no such signal."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) != 0:
            return False
    except (OSError, AttributeError):
        return False
    expected = os.environ.get(PARENT_ENV, "")
    if expected.isdigit() and os.getppid() != int(expected):
        os._exit(1)            # orphaned before the request took effect
    return True


def dask_setup(worker) -> None:       # noqa: ARG001 - dask's preload hook
    die_with_parent()
