"""``vehcan plot FILE``: a replay output (.csv, .parquet, .mf4) or a bus log (replayed on the
fly) as the figures of a report, one per topic (`vehcan.plot.figures`): ``--out p.png`` writes
p.png (the overview) and p-forces.png, p-speed.png, p-mass.png, p-inputs.png beside it (.svg
likewise). Reading the file: `vehcan.plot.data`. The figures are described in docs/outputs.md.

This module is what `vehcan.cli` imports to register the command: nothing heavy at its top."""
from __future__ import annotations

import argparse
from pathlib import Path

#: the figures written, by the suffix added to the output's stem ('' : the overview)
PAGES = ("", "-forces", "-speed", "-mass", "-inputs")
IMAGE_SUFFIXES = (".png", ".svg")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``plot`` on the CLI's subparsers; its handler is ``args.run``."""
    from ..cli_common import EXIT_STATUS_HELP, argparse_type, check_output_file

    p = subparsers.add_parser(
        "plot", help="a replay output or a log as report figures (PNG/SVG)",
        description="Draw a replay output (.csv, .parquet, .mf4) or a bus log (replayed on the "
        "fly, as 'vehcan replay' would) as report figures: the per-wheel forces Fx/Fy/Fz with "
        "their 1-sigma bands, V_x against the wheel speeds, the mass with its band and "
        "convergence, mu-hat, and the inputs' health over time; invalid spans shaded. --out "
        "P.png writes P.png (overview) and P-forces, P-speed, P-mass, P-inputs beside it.",
        epilog=EXIT_STATUS_HELP)
    p.add_argument("source", type=Path, metavar="FILE",
                   help="replay output (.csv/.parquet/.mf4) or bus log (.log/.asc/.blf/...)")
    p.add_argument("--out", "-o", type=argparse_type(check_output_file), metavar="P.png|P.svg",
                   help="the overview figure; the topic figures beside it (default: FILE's "
                   "name with .png, in the current directory)")
    p.add_argument("--title", help="the figures' title (default: the file's name)")
    p.add_argument("--channel", metavar="NAME", help="a log's channel to replay (see replay)")
    p.add_argument("--config", type=Path, metavar="FILE", help="estimator config for a log")
    p.add_argument("--car", metavar="NAME|FILE", help="a car profile for a log (vehcan cars)")
    p.set_defaults(run=run)
    return p


def pages(out: Path) -> list[Path]:
    """The files ``--out`` writes: the overview, then a figure per topic (`PAGES`)."""
    return [out.with_name(out.stem + page + out.suffix) for page in PAGES]


def run(args) -> None:
    """The ``plot`` command: check, load, draw, say what was written."""
    from ..errors import VehcanError
    from ..outputs import missing_package

    out = args.out if args.out is not None else Path(args.source.stem + ".png")
    if out.suffix.lower() not in IMAGE_SUFFIXES:
        raise VehcanError(f"{out}: vehcan plot writes .png or .svg, not "
                          f"{out.suffix or 'a name without a suffix'!r}")
    import importlib.util

    if importlib.util.find_spec("matplotlib") is None:
        raise missing_package("matplotlib", "plot", "vehcan plot")
    from .data import load
    from .figures import draw

    table = load(args.source, config=args.config, channel=args.channel)
    written = draw(table, pages(out), title=args.title or args.source.name)
    print(f"{len(table)} samples over {table.duration_s:.1f} s from {args.source} -> "
          + ", ".join(str(p) for p in written))
