"""``vehcan``: the estimator service's command line.

  vehcan run [--interface I --channel C] [--bitrate N] [--fd] [--bus-option K=V]
             [--config FILE | --car NAME] [--state-dir DIR]          the 100 Hz daemon
  vehcan interfaces                        every --interface, and the driver each one needs
  vehcan replay FILE.log --out FILE.csv [--config FILE] [--jobs N] [--channel NAME]
                                                           the strategy over a bus log
  vehcan check-config [FILE | --car NAME]         check a configuration as `run` would, do not start
  vehcan cars                                       the shipped car profiles (--car NAME)
  vehcan demo [--manoeuvre NAME] [--out DIR]               zero-setup demo on an in-process bus
  vehcan bench [--json FILE] [--log FILE.log]              CPU per tick, replay speed, daemon RSS
  vehcan monitor [-i I -c C | --log FILE] [--plain]        a live view of what vehcan publishes
  vehcan play FILE [-i I -c C] [--loop] [--speed F]        a recorded log onto a bus
  vehcan plot FILE [--out P.png|.svg]         a replay output (or a log) as report figures
"""
from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time
from pathlib import Path

from . import __version__
from .cli_common import (EXIT_FAILURE, EXIT_STATUS_HELP, EXIT_USAGE, UDP_MULTICAST_HELP,
                         CleanStop, UsageError, argparse_type, atomic_file, check_output_dir,
                         check_output_file, hold_interrupts_if_quiet_child, interrupt_in,
                         interrupts_raise_once, quiet_children, report_interrupt)
from .can.interfaces import INTERFACE_HELP, add_bus_arguments, interface_type
from .errors import VehcanError

hold_interrupts_if_quiet_child()      # a child of `vehcan bench`: see vehcan.cli_common

# One BLAS thread, set before a command imports numpy and scipy (which load OpenBLAS; an explicit
# setting wins): the service's linear algebra is 2x2 to 16x16 matrices at construction, and the
# worker threads that scipy's expm wakes for them then spin ~0.1 s of CPU each time (measured),
# on the core that the other replay process or the daemon needs. The systemd unit sets the same.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


CAR_HELP = ("a car profile instead of --config: a shipped one's name (vehcan cars) or a profile "
            "file's path; its DBC, signal map, drivetrain and spec sheet")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see '{self.prog} --help')\n")
        sys.exit(2)


def _demo_seconds(text: str) -> float:
    """``demo --duration``: seconds, at least 1 (a usage error otherwise, exit 2)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 1.0 <= value < math.inf:
        raise argparse.ArgumentTypeError(f"{text!r} is not a duration of at least 1 s")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="vehcan", description="Vehicle-dynamics estimation (tyre forces, mass, "
                     "velocity) as a CAN-bus service.", epilog=EXIT_STATUS_HELP)
    parser.add_argument("--version", action="version", version=f"vehcan {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    rep = sub.add_parser("replay", help="run the estimators over a recorded CAN log, write the "
                         "estimates",
                         description="Run the strategy over a candump -L log (.log; .asc, .blf, "
                         ".csv, .trc through python-can) as fast as the CPU allows; one row per "
                         "sensor sample (CSV, Parquet or MDF 4 by --out's suffix) with every "
                         "estimate, its 1-sigma and validity, then how many samples "
                         "and how much of each estimate was valid. A sensor gap of more than 2 s "
                         "starts a fresh estimator (a restart of the car). The output appears complete "
                         "or not at all. A log with nothing usable in it is an error (exit 1) that "
                         "says what the log holds.", epilog=EXIT_STATUS_HELP)
    rep.add_argument("log", type=Path, metavar="FILE.log")
    rep.add_argument("--out", "-o", type=argparse_type(check_output_file), required=True,
                     metavar="FILE.csv|.parquet|.mf4", help="the format by the suffix "
                     "(docs/outputs.md): CSV with a row of units, Parquet, ASAM MDF 4")
    rep.add_argument("--channel", metavar="NAME",
                     help="replay only this channel's frames (candump's interface column, e.g. can1 "
                     "in a 'candump -L any' log; python-can's channel in .asc/.blf); needed when "
                     "the sensor frames come from more than one channel")
    rep.add_argument("--config", type=Path, metavar="FILE", help="estimator config (TOML)")
    rep.add_argument("--car", metavar="NAME|FILE", help=CAR_HELP)
    rep.add_argument("--jobs", "-j", type=int, choices=(1, 2), default=None,
                     help="processes: 1, or 2 (a pipeline over two cores, the same CSV); default: "
                     "2 when this machine lets it use two CPUs and the log is over 1 MB (~12-30 s "
                     "of driving)")
    run = sub.add_parser("run", help="the 100 Hz estimator service on a CAN bus",
                         description="Run the estimator service: decode the sensor frames, estimate, "
                         "publish estimates and status every 10 ms. Ctrl-C stops it cleanly (the learned mass "
                         "saved; exit 130), SIGTERM too (systemd's stop: exit 0).")
    run.add_argument("--interface", "-i", type=interface_type,
                     help=INTERFACE_HELP + " (default: the config's [service], socketcan). "
                     + UDP_MULTICAST_HELP)
    run.add_argument("--channel", "-c", help="channel: vcan0 / can0, a multicast group, or the "
                     "interface's own name of it (PCAN_USBBUS1, 0, ...) (default: the config's "
                     "[service], vcan0)")
    add_bus_arguments(run)
    run.add_argument("--config", type=Path, metavar="FILE", help="estimator config (TOML)")
    run.add_argument("--car", metavar="NAME|FILE", help=CAR_HELP)
    run.add_argument("--state-dir", metavar="DIR",
                     help="where the learned mass is kept across restarts (default: the config's "
                     "[service] state_directory, /var/lib/vehcan); 'none' = do not persist")
    run.add_argument("--max-seconds", type=float, help="stop after this long (tests, benchmarks)")
    run.add_argument("--quiet", "-q", action="store_true",
                     help="no status line every 10 s in the log (see docs/monitor.md)")
    sub.add_parser("interfaces", help="list every --interface and what it needs",
                   description="Every CAN interface vehcan opens: its own four, and every one "
                   "python-can knows on this machine (plugins included), with the vendor driver "
                   "or Python package each needs. vehcan installs none of them.")
    chk = sub.add_parser("check-config", help="validate a configuration file without starting",
                         description="Check a vehcan configuration as 'vehcan run' checks it, without "
                         "opening the bus: the file (vehicle, sensors, service, tuning: an unknown "
                         "key, a missing value, a wrong type, a value out of a real vehicle's range "
                         "or inconsistent with the others is named), the estimators built from it, "
                         "the DBC it names and the messages vehcan needs in it, the bus settings. "
                         "The state directory and the bus device are checked on this machine and "
                         "reported as warnings. Exit 1 on an error.")
    chk.add_argument("file", type=Path, metavar="FILE", nargs="?",
                     help="the configuration (default: the one shipped with vehcan)")
    chk.add_argument("--car", metavar="NAME|FILE", help=CAR_HELP)
    sub.add_parser("cars", help="list the shipped car profiles (--car NAME)",
                   description="The production cars vehcan ships a profile for: each one's opendbc "
                   "DBC, drivetrain and missing sensors. A profile is a configuration file; a car "
                   "not listed gets a profile of its own (see docs/cars.md, 'Your own car').")
    demo = sub.add_parser("demo", help="zero-setup demo: plant and vehcan on an in-process virtual bus",
                          description="Run the sim-ECU and the vehcan service on python-can's "
                          "in-process virtual bus (no root, no vcan) for one manoeuvre in real time, "
                          "with a live view; then write the NRMS table, a candump log and plots.")
    demo.add_argument("--manoeuvre", "-m", default="slalom-dry", metavar="NAME")
    demo.add_argument("--out", type=argparse_type(check_output_dir), default=Path("out/demo"),
                      metavar="DIR", help="output directory (made if needed; default out/demo)")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--duration", type=_demo_seconds, metavar="S",
                      help="play only the manoeuvre's first S seconds (default: all of it)")
    bench = sub.add_parser("bench", help="CPU per service tick, replay speed, daemon memory",
                           description="Benchmark the service path: CPU time of one tick on an "
                           "in-process virtual bus (decode + E2E, strategy, encode + send), the same "
                           "per stage and module, a plain-codec reference, replay speed on a 60 s "
                           "log and the daemon's peak RSS. A benchmark, not a test: figures vary "
                           "with the machine's load.")
    bench.add_argument("--json", type=argparse_type(check_output_file), metavar="FILE",
                       help="also write the figures as JSON")
    bench.add_argument("--log", type=Path, metavar="FILE.log",
                       help="candump log to use (default: 60 s generated by the sim_ecu test bench)")
    bench.add_argument("--repeats", type=int, default=3, help="replay runs (best counts)")
    from .plot import add_parser as add_plot_parser

    add_plot_parser(sub)                  # `vehcan plot`: its own module, its own command
    from .monitor.cli import add_parsers as add_monitor_parsers

    add_monitor_parsers(sub)              # `vehcan monitor`, `vehcan play`
    return parser


def _cmd_bench(args) -> None:
    import contextlib
    import json

    from .bench import run, table

    with contextlib.ExitStack() as stack:
        stack.enter_context(quiet_children())    # its replay children leave Ctrl-C's line here
        # opened first: a path that cannot be written fails now, not after the benchmark
        fh = stack.enter_context(atomic_file(args.json)) if args.json else None
        doc = run(args.log, repeats=max(1, args.repeats),
                  progress=lambda msg: print(msg, file=sys.stderr, flush=True))
        print(table(doc))
        if fh is not None:
            fh.write(json.dumps(doc, indent=2) + "\n")


def _cmd_replay(args) -> None:
    from .fileio import check_log_path
    from .outputs import check_output_format

    check_log_path(args.log)                  # before the imports below (seconds): at once
    check_output_format(args.out)
    from .config import load_config
    from .replay import run_replay

    config = load_config(args.config) if args.config else None
    t0 = time.perf_counter()
    r = run_replay(args.log, args.out, config, jobs=args.jobs, channel=args.channel)
    wall = time.perf_counter() - t0
    n, driving_s = r.samples, r.driving_s      # the log's clock (a car's bus: not n x 10 ms)
    speed = (driving_s / wall) if wall > 0 else float("inf")
    restarts = f", {r.restarts} restarts at sensor gaps" if r.restarts else ""
    print(f"{n} samples ({driving_s:.1f} s of driving{restarts}) in {wall:.2f} s = {speed:.0f}x "
          f"real time -> {args.out}")
    print(r.summary())
    if skipped := r.log.skipped():
        print(f"skipped: {skipped}")


def _cmd_demo(args) -> None:
    # The demo needs the plant. vehcan itself never depends on it: the demo lives on the
    # test-bench side (sim_ecu.demo) and is looked up only when asked for.
    import importlib

    try:
        demo = importlib.import_module("sim_ecu.demo")
    except ImportError:
        raise VehcanError("the demo needs the sim_ecu test bench, installed with this "
                          "repository ('make setup')") from None
    try:
        demo.get_manoeuvre(args.manoeuvre)
    except demo.SimEcuError as exc:            # an unknown name: a usage error
        raise UsageError(str(exc)) from None
    try:
        demo.run_demo(args.manoeuvre, args.out, seed=args.seed, duration_s=args.duration)
    except demo.SimEcuError as exc:            # the test bench's own errors, as one line
        raise VehcanError(str(exc)) from None


def _cmd_run(args) -> None:
    import logging

    from .outputs_mf4 import keep_asammdf_out

    keep_asammdf_out()           # before python-can: its optional MF4 support costs ~73 MB
    from .can.bus import open_bus
    from .daemon.loop import Service
    from .daemon.state import StateStore
    from .preflight import preflight

    logging.basicConfig(level=logging.INFO, format="vehcan: %(levelname)s %(message)s")
    plan = preflight(args.config, interface=args.interface, channel=args.channel,
                     state_dir=args.state_dir, bitrate=args.bitrate, fd=args.fd,
                     bus_options=args.bus_options)
    store = None if plan.state_directory is None else StateStore(plan.state_directory)
    b = plan.bus

    def _open():
        return open_bus(b.interface, b.channel, bitrate=b.bitrate, fd=b.fd, options=b.options)

    bus = _open()
    ingest = None
    if plan.signal_map is not None:
        from .can.mapped_ingest import MappedIngest

        ingest = MappedIngest(plan.signal_map)
    service = Service(bus, strategy=plan.strategy, codec=plan.codec, state_store=store,
                      reopen=_open, ingest=ingest)
    if not args.quiet:
        from .daemon.status_line import StatusLine

        StatusLine(service).attach()
    stopping = CleanStop(service.stop)
    try:
        max_ticks = int(args.max_seconds * 100) if args.max_seconds else None
        service.run(max_ticks=max_ticks)
    finally:
        service.bus.shutdown()          # the bus in use (the loop may have reopened it)
    stopping.reraise()


def main(argv: list[str] | None = None) -> int:
    """Exit status: 0, or `EXIT_FAILURE` / `EXIT_USAGE` with one line on stderr, or 130 / 143
    with one line on Ctrl-C / SIGTERM (`vehcan.cli_common`). ``run`` handles SIGINT and SIGTERM
    itself once it is up: a clean stop (the learned mass saved), then exit 130 with one line
    after Ctrl-C, 0 after SIGTERM (systemd's stop, which is no failure)."""
    with interrupts_raise_once("vehcan", signal.SIGINT, signal.SIGTERM):
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if getattr(args, "car", None):
            from .cars import resolve

            own = getattr(args, "config", None) or getattr(args, "file", None)
            if own is not None:
                parser.error(f"--car and a configuration file ({own}) exclude each other: a "
                             "profile is a configuration")
            path = resolve(args.car)
            if args.command == "check-config":
                args.file = path
            else:
                args.config = path
        if args.command == "run":
            # a SIGTERM during the daemon's start-up kills it by the signal, as before, which
            # systemd counts as a clean stop (an exit status 143 would be a failure to it)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
        if args.command == "replay":
            _cmd_replay(args)
        elif args.command == "run":
            _cmd_run(args)
        elif args.command == "bench":
            _cmd_bench(args)
        elif args.command == "cars":
            from .cars import listing

            print(listing())
        elif args.command == "interfaces":
            from .can.interfaces import listing

            print(listing())
        elif args.command == "check-config":
            from .preflight import preflight

            plan = preflight(args.file, for_run=False)   # what `run` checks, bus not opened
            for warning in plan.warnings:
                sys.stderr.write(f"vehcan: warning: {warning}\n")
            print(plan.summary())
            print("(the configuration, estimators, DBC, bus settings and state directory are checked "
                  "as `vehcan run` checks them; the state directory and the bus device only on this "
                  "machine, as warnings: the machine that runs vehcan may differ)")
        elif args.command == "demo":
            _cmd_demo(args)
        elif args.command in ("plot", "monitor", "play"):
            args.run(args)
    except BaseException as exc:       # noqa: BLE001 - sorted below; anything else re-raised
        status = _exit_status(exc)
        if status is None:
            raise
        return status
    return 0


def _exit_status(exc: BaseException) -> int | None:
    """The exit status for an exception, its one line written; None: not ours (SystemExit)."""
    interrupt = interrupt_in(exc)      # also when numba turned it into a SystemError
    if interrupt is not None:
        return report_interrupt("vehcan", interrupt)
    if isinstance(exc, VehcanError):
        sys.stderr.write(f"vehcan: error: {exc}\n")
        return EXIT_USAGE if isinstance(exc, UsageError) else EXIT_FAILURE
    if isinstance(exc, BrokenPipeError):   # `vehcan monitor --plain | head`: the reader left
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())   # no error at exit
        return 128 + 13                    # as a shell reports SIGPIPE
    if isinstance(exc, OSError):       # e.g. the disk filled up while writing the CSV
        where = f"{exc.filename}: " if exc.filename else ""
        sys.stderr.write(f"vehcan: error: {where}{exc.strerror or exc}\n")
        return EXIT_FAILURE
    return None


if __name__ == "__main__":
    sys.exit(main())
