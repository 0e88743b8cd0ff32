"""``vehcan monitor`` and ``vehcan play``: their arguments (`add_parsers`) and how they run.

  vehcan monitor [--interface I --channel C | --log FILE [--speed F]] [--plain]
  vehcan play FILE [--interface I --channel C] [--loop] [--speed F]

Both stop on Ctrl-C (one line, exit 130) and SIGTERM (exit 0) after a clean stop
(`vehcan.cli_common.CleanStop`); ``monitor --log`` ends with its log (exit 0).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..cli_common import UDP_MULTICAST_HELP, CleanStop, UsageError
from ..can.interfaces import INTERFACE_HELP, add_bus_arguments, interface_type

DEFAULT_INTERFACE = "socketcan"        # as `vehcan run`'s default configuration: vcan0


def _speed(text: str) -> float:
    from .session import speed_factor

    try:
        return speed_factor(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _bus_arguments(parser, what: str) -> None:
    parser.add_argument("--interface", "-i", type=interface_type,
                        help=INTERFACE_HELP + f" (default: {DEFAULT_INTERFACE}, as 'vehcan run'). "
                        + UDP_MULTICAST_HELP)
    parser.add_argument("--channel", "-c", help=f"the channel {what}: vcan0 / can0, a multicast "
                        "group, a virtual bus's name, or the interface's own name of it "
                        "(default: the interface's, vcan0 for socketcan)")
    add_bus_arguments(parser)


def add_parsers(sub) -> None:
    """Register ``monitor`` and ``play`` on the ``vehcan`` command's subparsers."""
    mon = sub.add_parser("monitor", help="a live, decoded view of what vehcan publishes",
                         description="Show vehcan's estimates as they come off the bus, decoded "
                         "and E2E-checked (CRC, alive counter): per wheel Fx, Fy, Fz and slip "
                         "with validity and 1-sigma, V_x, mass and its convergence, mu, input "
                         "and module health, loop timing, frame rates. From a live bus, or from "
                         "a log played at real time (--log: any log 'vehcan replay' reads; it "
                         "ends with the log). A terminal view that fits 80x24; --plain (and "
                         "whenever stdout is not a terminal): one line of at most 80 columns a "
                         "second, for pipes and the journal.")
    _bus_arguments(mon, "to listen on")
    mon.add_argument("--log", type=Path, metavar="FILE",
                     help="show a recorded log instead of a live bus, at real time "
                     "(candump -L .log, .asc, .blf, .trc, .csv)")
    mon.add_argument("--speed", type=_speed, default=1.0, metavar="FACTOR",
                     help="with --log: play it this many times faster (default 1: real time)")
    mon.add_argument("--log-channel", metavar="NAME",
                     help="with --log: only this channel's frames of a log of several buses")
    mon.add_argument("--plain", action="store_true",
                     help="one plain line a second (automatic when stdout is not a terminal)")
    mon.set_defaults(run=run_monitor)

    play = sub.add_parser("play", help="play a recorded log onto a bus at real time",
                          description="Send a recorded log's frames (candump -L .log, .asc, .blf, "
                          ".trc, .csv) onto a bus with the spacing of their timestamps: a "
                          "recorded drive for 'vehcan run' and 'vehcan monitor'. Standard "
                          "(11-bit) data frames are sent; 29-bit and error frames are counted, "
                          "not sent. A timestamp that steps back continues without a wait.")
    play.add_argument("log", type=Path, metavar="FILE")
    _bus_arguments(play, "to send on")
    play.add_argument("--loop", action="store_true",
                      help="start again at the end, until Ctrl-C (the alive counters jump there)")
    play.add_argument("--speed", type=_speed, default=1.0, metavar="FACTOR",
                      help="this many times faster than the log's time (default 1: real time)")
    play.add_argument("--log-channel", metavar="NAME",
                      help="only this channel's frames of a log of several buses")
    play.set_defaults(run=run_play)


def _open(args):
    from ..can.bus import open_bus

    return open_bus(args.interface or DEFAULT_INTERFACE, args.channel, bitrate=args.bitrate,
                    fd=args.fd, options=args.bus_options)


def _bus_text(args) -> str:
    return f"{args.interface or DEFAULT_INTERFACE} {args.channel or '(default channel)'}"


def _source(args) -> str:
    """What the monitor shows, for its view's header."""
    if args.log is not None:
        return f"{args.log.name}" + (f" x{args.speed:g}" if args.speed != 1 else "")
    return _bus_text(args)


def run_monitor(args) -> None:
    from .session import PlainView, watch_bus, watch_log
    from .state import MonitorState

    if args.log is not None and (args.interface or args.channel or args.bitrate or args.fd
                                 or args.bus_options):
        raise UsageError("monitor: --log and the bus's arguments (--interface, --channel, "
                         "--bitrate, --fd, --bus-option) exclude each other")
    if args.log is None and (args.speed != 1.0 or args.log_channel):
        raise UsageError("monitor: --speed and --log-channel go with --log")
    plain = args.plain or not _is_terminal(sys.stdout)
    if args.log is not None:
        from ..can.logs import check_log_file

        check_log_file(args.log)                  # a missing file: one line, before any view
    state = MonitorState()
    bus = None if args.log is not None else _open(args)
    stop = []
    stopping = CleanStop(lambda: stop.append(True))
    try:
        view = PlainView() if plain else _tui_view(_source(args))
        with view:
            if bus is None:
                watch_log(args.log, state, view, speed=args.speed, channel=args.log_channel,
                          stopped=lambda: bool(stop))
            else:
                watch_bus(bus, state, view, stopped=lambda: bool(stop))
    finally:
        if bus is not None:
            bus.shutdown()
    stopping.reraise()


def run_play(args) -> None:
    from ..can.logs import check_log_file
    from ..play import LogPlayer

    check_log_file(args.log)
    bus = _open(args)
    player = LogPlayer(bus, args.log, speed=args.speed, loop=args.loop, channel=args.log_channel)
    stopping = CleanStop(player.stop)
    try:
        stats = player.run()
    finally:
        bus.shutdown()
    not_sent = (f"; {stats.not_sent} 29-bit/error frames not sent" if stats.not_sent else "")
    failed = f"; {stats.send_failures} refused by the bus" if stats.send_failures else ""
    print(f"played {stats.sent} frames onto {_bus_text(args)}, {stats.log_s:.1f} s of log "
          f"time, {stats.passes} complete pass{'es' if stats.passes != 1 else ''}"
          f"{not_sent}{failed}")
    stopping.reraise()


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def _tui_view(source: str):
    from .tui import LiveView

    return LiveView(source)
