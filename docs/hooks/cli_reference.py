"""mkdocs hook: the CLI reference page, generated at build time from the argparse parsers.

`vehcan.cli.build_parser()` and `sim_ecu.cli.build_parser()` are the parsers the commands run,
so `cli.md` is every command's `--help` as the installed code prints it: it cannot go stale.
The page exists only in the build (a generated file, nothing on disk). The hook also serves the
campaign figures of `campaigns/results/` under `figures/`, so the docs show the last run's plots
without a copy in `docs/`.
"""
from __future__ import annotations

import argparse
import importlib
import os
from pathlib import Path

from mkdocs.structure.files import File

PROGRAMS = (("vehcan", "vehcan.cli"), ("sim-ecu", "sim_ecu.cli"))
HELP_WIDTH = "100"          # argparse wraps to $COLUMNS: a fixed width gives the same page anywhere
REPO = Path(__file__).resolve().parents[2]


def _subcommands(parser: argparse.ArgumentParser):
    for action in parser._actions:      # argparse has no public accessor for its subparsers
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.items()


def _sections(parser: argparse.ArgumentParser, path: list[str], level: int):
    anchor = "-".join(path)
    yield f"{'#' * level} `{' '.join(path)}` {{#{anchor}}}\n\n```text\n{parser.format_help().rstrip()}\n```\n"
    for name, sub in _subcommands(parser):
        yield from _sections(sub, path + [name], level + 1)


def cli_markdown() -> str:
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = HELP_WIDTH
    try:
        parts = ["# CLI reference\n",
                 "Generated when the documentation is built, from the parsers the commands run "
                 "(`vehcan.cli.build_parser`, `sim_ecu.cli.build_parser`): each section is the "
                 "command's `--help`.\n"]
        for prog, module in PROGRAMS:
            parser = importlib.import_module(module).build_parser()
            names = [name for name, _ in _subcommands(parser)]
            sections = list(_sections(parser, [prog], 2))
            parts.append(sections[0])
            parts.append("Commands: " + ", ".join(f"[`{prog} {n}`](#{prog}-{n})" for n in names) + ".\n")
            parts.extend(sections[1:])
        return "\n".join(parts)
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old


def on_files(files, config):
    files.append(File.generated(config, "cli.md", content=cli_markdown()))
    for png in sorted((REPO / "campaigns" / "results").glob("*.png")):
        files.append(File.generated(config, f"figures/{png.name}", abs_src_path=str(png)))
    return files
