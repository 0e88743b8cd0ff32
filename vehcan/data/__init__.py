"""Files shipped inside the vehcan package: the bus contract and the default configuration.

The repository's ``dbc/vehcan.dbc`` and ``config/vehicle_midsize.toml`` stay the source of truth:
the entries beside this module are symlinks to them. setuptools follows the symlinks when it
builds the wheel, so the wheel holds the files' contents (``tests/test_packaging.py`` checks it,
``.ci/run`` runs an installed wheel from outside the checkout). A build step that copies the
files would work too, but could go stale; a symlink cannot.

The files are found with ``importlib.resources``, so an installed vehcan finds them wherever it
was installed, and a checkout (editable install) finds the repository's own files.
"""
from __future__ import annotations

import atexit
from contextlib import ExitStack
from importlib.resources import as_file, files
from pathlib import Path

_extracted = ExitStack()        # only for a zipped install: files extracted for this process
atexit.register(_extracted.close)


def data_file(name: str) -> Path:
    """The path of the shipped file ``name``. A normal install (an unpacked wheel, a checkout)
    gives the file in place; from a zip archive it is extracted once, for the process's life."""
    resource = files(__name__) / name
    if isinstance(resource, Path):
        return resource
    return _extracted.enter_context(as_file(resource))


DBC = data_file("vehcan.dbc")                          # the bus contract (dbc/vehcan.dbc)
DEFAULT_CONFIG = data_file("vehicle_midsize.toml")     # config/vehicle_midsize.toml
NATIVE_INPUTS = data_file("vehcan_inputs.toml")        # vehcan's bus as a signal map (dbc/)
