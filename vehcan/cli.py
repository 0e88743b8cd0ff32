"""``vehcan``: the estimator service's command line.

  vehcan replay FILE.log --out FILE.csv [--config FILE]   run the strategy over a recorded bus log

The 100 Hz daemon (``vehcan run``) and the zero-setup demo (``vehcan demo``) are still to come
(issue 4).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from . import __version__
from .errors import VehcanError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see '{self.prog} --help')\n")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="vehcan", description="Vehicle-dynamics estimation (tyre forces, mass, "
                     "velocity) as a CAN-bus service.")
    parser.add_argument("--version", action="version", version=f"vehcan {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    rep = sub.add_parser("replay", help="run the estimators over a recorded CAN log, write a CSV",
                         description="Run the strategy over a candump -L log (.log; .asc/.blf if "
                         "python-can reads them) as fast as the CPU allows; one CSV row per sensor "
                         "sample with every estimate and its validity.")
    rep.add_argument("log", type=Path, metavar="FILE.log")
    rep.add_argument("--out", "-o", type=Path, required=True, metavar="FILE.csv")
    rep.add_argument("--config", type=Path, metavar="FILE", help="estimator config (TOML)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.command == "replay":
            from .config import load_config
            from .replay import replay

            config = load_config(args.config) if args.config else None
            t0 = time.perf_counter()
            n = replay(args.log, args.out, config)
            wall = time.perf_counter() - t0
            speed = (n * 0.01 / wall) if wall > 0 else float("inf")
            print(f"{n} samples ({n * 0.01:.1f} s of driving) in {wall:.2f} s = {speed:.0f}x real time "
                  f"-> {args.out}")
    except VehcanError as exc:
        sys.stderr.write(f"vehcan: error: {exc}\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
