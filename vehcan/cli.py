"""``vehcan``: the estimator service's command line.

The estimation strategy (issue 3) and the CAN daemon (issue 4) are not built yet; until then this
entry point only reports its version, so that the console script exists and is tested.
"""
from __future__ import annotations

import argparse
import sys

from . import __version__


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="vehcan",
        description="Vehicle-dynamics estimation as a CAN-bus service. Not yet available: "
                    "the estimators and the daemon are still being built; use 'sim-ecu' for the plant.")
    parser.add_argument("--version", action="version", version=f"vehcan {__version__}")
    parser.parse_args(argv)
    parser.print_help()
    return 0


if __name__ == "__main__":
    sys.exit(main())
