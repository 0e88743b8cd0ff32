"""``sim-ecu``: the plant's command line.

  sim-ecu manoeuvres                         list the manoeuvres
  sim-ecu simulate --manoeuvre NAME --out F  run one, write a 100 Hz CSV (truth + sensor readings)
  sim-ecu bench [--json F]                   real-time factor of the plant
  sim-ecu vehicle                            the vehicle's parameters and derived figures
  sim-ecu run / hil / record / validate      onto a bus, HIL, a candump log, offline validation
                                             (--car NAME: a production car on its own bus)
  sim-ecu check-log --car NAME FILE.log      a car's frames checked as its receiver would
  sim-ecu attack                             the vehcan daemon under attack on a live bus (a benchmark)
  sim-ecu campaign SPEC.toml --out DIR       a robustness campaign on Dask (see --help)

Exit status, output files and Ctrl-C as `vehcan`'s (`vehcan.cli_common`): 1 runtime failure,
2 usage error (found before any work), 130 interrupted; outputs appear complete or not at all.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import signal
import sys
from pathlib import Path

import numpy as np

from vehcan.cli_common import (EXIT_FAILURE, EXIT_STATUS_HELP, EXIT_USAGE, UDP_MULTICAST_HELP,
                               CleanStop, UsageError, atomic_path, check_output_dir, check_output_file,
                               hold_interrupts_if_quiet_child, interrupt_in,
                               interrupts_raise_once, report_interrupt, staged_dir,
                               write_text_atomic)
from vehcan.can.interfaces import INTERFACE_HELP, add_bus_arguments, interface_type
from vehcan.errors import VehcanError

from . import __version__
from .errors import ManoeuvreError, SimEcuError
from .faults import HELP as FAULTS_HELP
from .manoeuvres import PAPER_MANOEUVRES, get_manoeuvre, load_manoeuvres
from .params import WHEELS
from .sensors import SensorNoise

hold_interrupts_if_quiet_child()      # the HIL's process in its namespace: see vehcan.cli_common


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line naming the problem, exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see '{self.prog} --help')\n")
        sys.exit(2)


def _out_path(text: str) -> Path:
    """An output file that can be written (`vehcan.cli_common.check_output_file`)."""
    try:
        return check_output_file(text)
    except UsageError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _out_dir(text: str) -> Path:
    try:
        return check_output_dir(text)
    except UsageError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _manoeuvre(text: str) -> str:
    """A manoeuvre name (a usage error otherwise, before any work)."""
    try:
        return get_manoeuvre(text).name
    except ManoeuvreError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


CAR_HELP = ("play a production car (sim_ecu/data/cars: its spec sheet and drivetrain) on its "
            "own bus (its vehcan profile: the opendbc DBC, signal map, rates, checksums); the "
            "vehcan side runs on that profile")


def _car(text: str):
    """A test-bench car by name (a usage error otherwise, before any work)."""
    from .cars import load_car

    try:
        return load_car(text)
    except (SimEcuError, VehcanError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _profile(text: str) -> Path:
    """A vehcan car profile, shipped (by name) or a file (a usage error otherwise)."""
    from vehcan.cars import resolve

    try:
        return resolve(text)
    except VehcanError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _manoeuvre_or_all(text: str) -> str:
    return text if text == "all" else _manoeuvre(text)


def _seeds(text: str) -> list[int]:
    from .validate import parse_seeds

    try:
        return parse_seeds(text)
    except SimEcuError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed must be a non-negative integer, not {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"seed must be a non-negative integer, not {value}")
    return value


def _variance(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a variance must be a number, not {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"a variance must be finite and >= 0, not {value}")
    return value


def _faults(text: str) -> str:
    """The SPEC's grammar checked now; its targets once the bus is known (`_resolve_faults`)."""
    from .faults import FaultSpecError, parse_spec

    try:
        parse_spec(text, messages=None)
    except FaultSpecError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _resolve_faults(command: str, args) -> tuple:
    """``--faults`` on the bus it is played on: vehcan's sensor messages, or with ``--car`` the
    car's mapped messages (`sim_ecu.car_bus.car_schedule`); a target the bus lacks is a usage
    error (exit 2), like a bad SPEC."""
    from .faults import FaultSpecError, parse_spec

    text = getattr(args, "faults", None)
    if not isinstance(text, str):
        return ()
    try:
        if getattr(args, "car", None) is None:
            return parse_spec(text)
        from .car_bus import car_schedule

        return car_schedule(parse_spec(text, messages=None), args.car.signal_map())
    except FaultSpecError as exc:
        sys.stderr.write(f"sim-ecu {command}: error: argument --faults: {exc}\n")
        sys.exit(2)




def _check_faults_fit(command: str, faults, names: list[str]) -> None:
    """A fault past the manoeuvre's end is a usage error (exit 2), like a bad SPEC."""
    from .faults import FaultSpecError, check_fits

    for name in names:
        try:
            check_fits(faults, get_manoeuvre(name).duration, name)
        except FaultSpecError as exc:
            sys.stderr.write(f"sim-ecu {command}: error: argument --faults: {exc}\n")
            sys.exit(2)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, not {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, not {value}")
    return value


def _add_noise_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--gyro-var", type=_variance, default=SensorNoise.gyro_var,
                        help="gyro noise variance, (rad/s)^2 (default: the paper's 0.01)")
    parser.add_argument("--accel-var", type=_variance, default=SensorNoise.accel_var,
                        help="accelerometer noise variance, (m/s^2)^2 (default: the paper's 0.0003475)")
    parser.add_argument("--wheel-speed-var", type=_variance, default=0.0,
                        help="wheel-speed noise variance, (rad/s)^2 (default 0, as the paper)")
    parser.add_argument("--torque-var", type=_variance, default=0.0,
                        help="motor-torque noise variance, (N m)^2 (default 0, as the paper)")


def _noise(args) -> SensorNoise:
    return SensorNoise(gyro_var=args.gyro_var, accel_var=args.accel_var,
                       wheel_speed_var=args.wheel_speed_var, torque_var=args.torque_var)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="sim-ecu", description="The vehcan plant: 14-DOF vehicle with Magic "
                     "Formula 6.1 tyres, the paper's sensor models and manoeuvres.",
                     epilog=EXIT_STATUS_HELP)
    parser.add_argument("--version", action="version", version=f"sim-ecu {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    sub.add_parser("manoeuvres", help="list the manoeuvres, one line each")

    sim = sub.add_parser("simulate", help="run a manoeuvre and write a 100 Hz CSV",
                         description="Run a manoeuvre and write one CSV row per 100 Hz sample: "
                         "truth states, tyre forces per wheel (wheel frame), slips, and the sensor "
                         "readings as they would go on the bus (*_m). SI units throughout.")
    sim.add_argument("--manoeuvre", "-m", required=True, metavar="NAME", type=_manoeuvre,
                     help="manoeuvre name (see 'sim-ecu manoeuvres')")
    sim.add_argument("--seed", type=_seed, default=0, help="sensor-noise seed (default 0)")
    sim.add_argument("--out", "-o", type=_out_path, required=True, metavar="FILE.csv",
                     help="output CSV file")
    _add_noise_options(sim)
    sim.add_argument("--quiet", "-q", action="store_true", help="print nothing on success")

    bench = sub.add_parser("bench", help="real-time factor of the plant on the paper's manoeuvres")
    bench.add_argument("--json", type=_out_path, metavar="FILE", help="also write the figures as JSON")
    bench.add_argument("--repeats", type=int, default=5, help="timed runs per manoeuvre (best counts)")
    bench.add_argument("--no-reference", action="store_true",
                       help="skip CommonRoad's multi-body model (about 4 s per manoeuvre)")
    bench.add_argument("--no-batch", action="store_true", help="skip the batched mode")

    sub.add_parser("vehicle", help="print the vehicle's parameters and derived figures")

    run = sub.add_parser("run", help="play a manoeuvre onto a CAN bus in real time (100 Hz)",
                         description="Play the plant onto the bus in real time: E2E-protected sensor "
                         "frames plus truth frames on debug IDs. Ctrl-C stops it (exit 130), SIGTERM too (exit 0).")
    run.add_argument("--manoeuvre", "-m", required=True, metavar="NAME", type=_manoeuvre)
    run.add_argument("--seed", type=_seed, default=0)
    run.add_argument("--interface", "-i", default="socketcan", type=interface_type,
                     help=INTERFACE_HELP + "; default socketcan. " + UDP_MULTICAST_HELP)
    run.add_argument("--channel", "-c", help="channel (default: vcan0, 239.74.163.2, vehcan; "
                     "other interfaces: their own default)")
    add_bus_arguments(run)
    run.add_argument("--loop", action="store_true", help="repeat the manoeuvre until stopped")
    run.add_argument("--no-truth", action="store_true", help="leave out the truth frames")
    run.add_argument("--faults", type=_faults, default=(), metavar="SPEC", help=FAULTS_HELP)
    run.add_argument("--car", type=_car, metavar="NAME", help=CAR_HELP)

    hil = sub.add_parser("hil", help="HIL on virtual CAN: sim-ECU and vehcan as separate processes",
                         description="Start the sim-ECU and the vehcan daemon as separate OS processes "
                         "on a virtual CAN (vcan0 where SocketCAN exists, otherwise python-can "
                         "udp_multicast inside a private network namespace this command creates), "
                         "record every frame, and score the estimates from the bus against the truth.")
    hil.add_argument("--manoeuvre", "-m", default="all", metavar="all|NAME", type=_manoeuvre_or_all)
    hil.add_argument("--seed", type=_seed, default=0)
    hil.add_argument("--json", type=_out_path, required=True, metavar="FILE")
    hil.add_argument("--log", type=_out_path, metavar="FILE.log", help="candump -L log of all frames")
    hil.add_argument("--car", type=_car, metavar="NAME", help=CAR_HELP + "; the JSON gains the "
                     "check of every car frame (cantools decode, brand checksum, counter)")
    hil.add_argument("--faults", type=_faults, default=(), metavar="SPEC", help=FAULTS_HELP + " The JSON then gains per-fault "
                     "detection / recovery times, daemon_alive and nonfinite_outputs.")

    att = sub.add_parser("attack", help="the vehcan daemon on a live virtual bus under attack (a benchmark)",
                         description="In a private network namespace (udp_multicast on loopback) "
                         "start the vehcan daemon and the sim-ECU, then send a datagram that is not "
                         "a CAN message, a frame python-can cannot build (ID 0x800) and a 50 000-frame "
                         "burst of sensor frames; report whether the daemon stays alive and "
                         "publishing, and the largest gap between its status frames. Exit 1 if a bar "
                         "is missed.")
    att.add_argument("--manoeuvre", "-m", default="dlc-dry", metavar="NAME", type=_manoeuvre)
    att.add_argument("--json", type=_out_path, metavar="FILE", help="also write the figures as JSON")

    rec = sub.add_parser("record", help="simulate a manoeuvre and write its bus traffic as a candump log",
                         description="Write the frames the sim-ECU would put on the bus (sensor "
                         "frames with E2E protection, plus truth frames) as a candump -L log, "
                         "without a bus. Replay it with 'vehcan replay'.")
    rec.add_argument("--manoeuvre", "-m", required=True, metavar="NAME", type=_manoeuvre)
    rec.add_argument("--seed", type=_seed, default=0)
    rec.add_argument("--out", "-o", type=_out_path, required=True, metavar="FILE.log")
    rec.add_argument("--no-truth", action="store_true", help="leave out the truth frames")
    rec.add_argument("--config", type=Path, metavar="FILE",
                     help="a vehcan configuration with an [inputs] signal map: write the car's "
                     "own bus instead (its DBC, rates and protection; no truth frames)")
    rec.add_argument("--car", type=_car, metavar="NAME", help=CAR_HELP + " (with truth frames "
                     "unless --no-truth)")

    chk = sub.add_parser("check-log", help="check a car's frames in a log as its receiver would",
                         description="Decode every frame of the car's mapped messages in a log "
                         "(candump -L .log or any log python-can reads) with cantools against "
                         "the car's DBC, check it against the brand's checksum (opendbc's) and its "
                         "counter for continuity; print a table per message. Exit 1 if any frame "
                         "fails or none was found.")
    chk.add_argument("log", type=Path, metavar="FILE.log")
    chk.add_argument("--car", type=_profile, metavar="NAME|FILE", required=True,
                     help="the car whose bus the log is of: a shipped vehcan car profile "
                     "(vehcan cars) or a profile file of your own")
    chk.add_argument("--json", type=_out_path, metavar="FILE", help="also write the figures as JSON")

    val = sub.add_parser("validate", help="closed-loop offline validation of vehcan (NRMS vs the paper)",
                         description="Run plant -> sensors -> vehcan strategy for each manoeuvre and "
                         "seed and score the estimates with the paper's NRMS (eq. 13).")
    val.add_argument("--manoeuvre", "-m", default="all", metavar="all|NAME", type=_manoeuvre_or_all,
                     help="'all' (the paper's three) or one manoeuvre name")
    val.add_argument("--seeds", default="0-4", type=_seeds,
                     help="sensor-noise seeds, e.g. 0-4 or 0,3 (default 0-4)")
    val.add_argument("--json", type=_out_path, metavar="FILE",
                     help="also write the results as JSON (the table goes to stdout in any case)")
    val.add_argument("--markdown", type=_out_path, metavar="FILE",
                     help="also write the paper's tables with our values beside them")
    val.add_argument("--plots", type=_out_dir, metavar="DIR",
                     help="also write PNG figures (seed = first)")
    val.add_argument("--config", type=Path, metavar="FILE", help="vehcan estimator config (TOML)")
    val.add_argument("--sensor-set", choices=("full", "production"), default="full",
                     help="full: the paper's IMU (a_x a_y a_z, roll pitch yaw rate); production: a "
                     "production ESC cluster's yaw rate, a_x and a_y only (vehcan told so, the other "
                     "channels not given)")
    val.add_argument("--car", type=_car, metavar="NAME", help=CAR_HELP)
    val.add_argument("--drivetrain", choices=("in_wheel", "front_axle", "rear_axle"),
                     default="in_wheel",
                     help="in_wheel: a motor per wheel, its torque measured (the paper's car); "
                     "front_axle / rear_axle: one motor on that axle through an open differential, "
                     "friction brakes known as a pressure (all drive torque on that axle)")
    val.add_argument("--brake-gain-scale", type=float, default=1.0, metavar="K",
                     help="the car's true brake gain / the spec's, e.g. 1.1 (default 1: as specified)")
    _add_noise_options(val)

    camp = sub.add_parser(
        "campaign", help="a robustness campaign on Dask: many scenarios, one table",
        description="Run every case of a campaign SPEC (families of scenarios, their parameters "
        "sampled by a seeded Latin hypercube or a grid, noise seeds per case) through plant, sensors "
        "and the vehcan strategy on Dask, and write one row per case (Parquet, CSV), summary.md "
        "against the paper's Tables 2-4 and plots into DIR. Cases are stored as they finish: "
        "--resume skips those already in DIR. Exit 0 (failed cases are recorded), 1 runtime "
        "error, 2 usage error, 130 interrupted.")
    camp.add_argument("spec", nargs="?", metavar="SPEC.toml", help="the campaign (campaigns/*.toml)")
    camp.add_argument("--out", "-o", type=Path, metavar="DIR", help="results directory")
    where = camp.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_positive_int, metavar="N",
                       help="worker processes of the embedded LocalCluster (default: one per core)")
    where.add_argument("--scheduler", metavar="tcp://HOST:8786",
                       help="an existing Dask cluster's scheduler instead of a LocalCluster")
    camp.add_argument("--resume", action="store_true", help="reuse the cases already in DIR")
    camp.add_argument("--no-plots", action="store_true", help="tables and summary.md only")
    camp.add_argument("--quiet", "-q", action="store_true", help="no progress lines")
    camp.add_argument("--case", nargs=2, metavar=("DIR", "ID"),
                      help="re-run one case of DIR in this process and compare with its row")
    camp.add_argument("--plots", action="store_true",
                      help="with --case: its estimate-vs-truth figures in DIR/case-plots/ID/")
    camp.add_argument("--families", action="store_true",
                      help="list the scenario families and their parameters")
    camp.add_argument("--bench", action="store_true",
                      help="benchmark: throughput with 1 and 2 workers, per-case overhead")
    camp.add_argument("--bench-cases", type=_positive_int, default=12, metavar="N",
                      help="cases per measurement of --bench (default 12)")
    camp.add_argument("--bench-repeats", type=_positive_int, default=2, metavar="N",
                      help="rounds of (1 worker, 2 workers) of --bench, best counts (default 2)")
    camp.add_argument("--json", type=_out_path, metavar="FILE", help="with --bench: figures as JSON")
    return parser


def _cmd_manoeuvres() -> None:
    table = load_manoeuvres()
    width = max(len(n) for n in table)
    for name, m in table.items():
        tag = " [paper]" if name in PAPER_MANOEUVRES else ""
        print(f"{name:<{width}}  {m.duration:5.1f} s  mu {m.mu:.1f}  +{m.payload_kg:.0f} kg  "
              f"{m.description}{tag}")


def _cmd_simulate(args) -> None:
    from .simulate import simulate

    m = get_manoeuvre(args.manoeuvre)
    result = simulate(m, seed=args.seed, noise=_noise(args))
    with atomic_path(args.out) as tmp:
        result.write_csv(tmp)
    if args.quiet:
        return
    c = result.columns
    print(f"{m.name}: {result.n} samples at 100 Hz ({m.duration:.1f} s), seed {args.seed} -> {args.out}")
    print(f"  mass {c['mass'][0]:.0f} kg, mu {c['mu'][0]:.2f}; max u {c['u'].max():.2f} m/s, "
          f"end u {c['u'][-1]:.2f} m/s, peak |ay_m| {np.abs(c['ay_m']).max():.2f} m/s^2")
    print("  peak per wheel      " + "".join(f"{w:>8}" for w in WHEELS))
    for label, unit in (("Fx", "N"), ("Fy", "N"), ("Fz", "N"), ("kappa", "1")):
        vals = [np.abs(c[f"{label}_{w}"]).max() for w in WHEELS]
        fmt = "{:8.0f}" if unit == "N" else "{:8.3f}"
        print(f"  |{label}| ({unit})".ljust(21) + "".join(fmt.format(v) for v in vals))


def _cmd_bench(args) -> None:
    from . import bench as b

    print(f"{'manoeuvre':<12} {'sim s':>6} {'wall ms':>8} {'x real time':>12} "
          f"{'CommonRoad MB x':>16} {'ratio':>7}")
    reference: dict = {}

    def show(name, row):
        cr = None if args.no_reference else b.commonroad_factor(name)
        reference[name] = cr
        if cr is None:
            tail = f"{'-':>16} {'-':>7}"
        else:
            cr["ratio"] = row["realtime_factor"] / cr["realtime_factor"]
            tail = f"{cr['realtime_factor']:16.1f} {cr['ratio']:7.1f}"
        print(f"{name:<12} {row['simulated_s']:6.1f} {row['wall_s_best'] * 1e3:8.1f} "
              f"{row['realtime_factor']:12.1f} {tail}", flush=True)

    rows = b.realtime_factors(repeats=max(1, args.repeats), progress=show)
    print("(RK4 at 1 kHz, 100 Hz truth outputs; ours: best of the timed runs after a warm-up; "
          "CommonRoad's multi-body model: one run, same RK4 step and duration, its vehicle 2)")
    if not args.no_reference and all(v is None for v in reference.values()):
        print(f"CommonRoad reference not measured: the 'bench' extra is missing; {b.INSTALL_HINT}")
    batched = None
    if not args.no_batch:
        batched = b.batch()
        print(f"batch: {batched['runs']} runs (manoeuvre x mu x payload x seed, with sensors) on "
              f"{batched['processes']} processes: {batched['vehicle_s']:.0f} vehicle-s in "
              f"{batched['wall_s']:.2f} s wall = {batched['vehicle_s_per_wall_s']:.0f} vehicle-s/s; "
              f"{batched['vehicle_s_per_cpu_s']:.0f} vehicle-s per CPU-s of the workers "
              f"({batched['vehicle_s_per_task_cpu_s']:.0f} inside the runs)")
    if args.json:
        cr = None if args.no_reference else {
            "installed": any(v is not None for v in reference.values()),
            "install": b.INSTALL_HINT, "model": "vehiclemodels.vehicle_dynamics_mb, parameters_vehicle2",
            "per_manoeuvre": reference}
        with atomic_path(args.json) as tmp:
            b.write_json(rows, tmp, commonroad=cr, batched=batched)


def _cmd_vehicle() -> None:
    from .params import default_params, load_vehicle
    from .simulate import static_corner_loads

    spec = load_vehicle()
    p = default_params()
    loads = static_corner_loads(p)
    print(f"{spec.name}")
    print(f"  total mass {p.mass:.1f} kg (sprung {p.m_s:.0f}, unsprung 4 x {p.m_u:.0f})")
    print(f"  vehicle CG: {p.a:.4f} m behind the front axle, {p.b:.4f} m ahead of the rear, "
          f"{p.h_cg:.4f} m high; yaw inertia {p.i_z:.0f} kg m^2")
    print("  static loads (N): " + ", ".join(f"{w} {f:.1f}" for w, f in zip(WHEELS, loads))
          + f"; sum {loads.sum():.1f} = m g {p.mass * p.g:.1f}")
    k_phi = (spec.spring_front * spec.track_front**2 / 2 + spec.antiroll_front
             + spec.spring_rear * spec.track_rear**2 / 2 + spec.antiroll_rear)
    h_ra = p.h_rc_f + (p.h_rc_r - p.h_rc_f) * p.a_s / (p.a + p.b)
    arm = p.h_s - h_ra
    grad = p.m_s * arm / (k_phi - p.m_s * p.g * arm) * p.g
    print(f"  roll stiffness {k_phi / 1e3:.1f} kN m/rad, roll gradient {math.degrees(grad):.2f} deg/g")
    t = p.tyre
    print(f"  tyre: R0 {t.R0} m, Cz {t.CZ:.0f} N/m, relaxation lengths {t.SIGMA_KAPPA:.3f} / "
          f"{t.SIGMA_ALPHA:.3f} m (long./lat.)")


def _cmd_run(args) -> None:
    from vehcan.can.bus import open_bus

    from .player import Player
    from .simulate import simulate

    _check_faults_fit("run", args.faults, [args.manoeuvre])
    car_bus = None
    if args.car is not None:
        from .car_bus import CarBus

        result = args.car.simulate(args.manoeuvre, seed=args.seed)
        car_bus = CarBus(args.car.signal_map(), args.car.drivetrain, faults=args.faults, seed=args.seed)
    else:
        result = simulate(get_manoeuvre(args.manoeuvre), seed=args.seed)
    try:
        bus = open_bus(args.interface, args.channel, bitrate=args.bitrate, fd=args.fd,
                       options=args.bus_options)
    except VehcanError as exc:
        raise SimEcuError(str(exc)) from None
    player = Player(bus, result, loop=args.loop, truth=not args.no_truth,
                    faults=args.faults if car_bus is None else (), seed=args.seed, car_bus=car_bus)
    stopping = CleanStop(player.stop)
    sys.stderr.write(f"sim-ecu: playing {args.manoeuvre} ({result.n} samples"
                     + (", looped" if args.loop else "") + f") on {args.interface} {args.channel} "
                     "at 100 Hz; Ctrl-C stops\n")
    sys.stderr.flush()
    try:
        player.run()
    finally:
        bus.shutdown()
    sys.stderr.write(f"sim-ecu: played {player.samples_played} samples, {player.sent} frames, "
                     f"{player.send_failures} send failures"
                     + (f", {player.faulted} frames faulted" if args.faults else "") + "\n")
    stopping.reraise()


_progress_open = False      # a validate progress line is on stderr without its newline


def _cmd_validate(args) -> None:
    from . import validate as v

    names = v.ALL if args.manoeuvre == "all" else [args.manoeuvre]
    with contextlib.ExitStack() as outputs:
        # every output under a temporary name until all are complete (`vehcan.cli_common`)
        plots = outputs.enter_context(staged_dir(args.plots)) if args.plots else None
        json_tmp = outputs.enter_context(atomic_path(args.json)) if args.json else None
        md_tmp = outputs.enter_context(atomic_path(args.markdown)) if args.markdown else None
        try:
            from .drivetrain import Drivetrain

            drivetrain = None if args.drivetrain == "in_wheel" \
                else Drivetrain(kind=args.drivetrain, gain_scale=args.brake_gain_scale)
            with v.progress_reporter(len(names) * len(args.seeds)) as progress:
                doc = v.validate(names, args.seeds, config_path=args.config, plots=plots,
                                 progress=progress, noise=_noise(args), sensor_set=args.sensor_set,
                                 drivetrain=drivetrain, car=args.car)
        except VehcanError as exc:
            raise SimEcuError(str(exc)) from None
        if json_tmp is not None:
            v.write_json(doc, json_tmp)
        table = v.markdown(doc)
        if md_tmp is not None:
            try:
                md_tmp.write_text(table + "\n")
            except OSError as exc:
                raise SimEcuError(f"cannot write {args.markdown}: {exc.strerror}") from None
    print(table)


def _cmd_campaign(args) -> int:
    modes = [bool(args.spec), bool(args.case), args.bench, args.families]
    if sum(modes) != 1:
        _usage("campaign", "give one of SPEC.toml, --case DIR ID, --families or --bench")
    if args.spec and args.out is None:
        _usage("campaign", "SPEC.toml needs --out DIR")
    if args.plots and not args.case:
        _usage("campaign", "--plots goes with --case (a campaign draws its plots unless --no-plots)")
    if args.families:
        from .campaign import vocabulary

        for name, family in vocabulary.FAMILIES.items():
            print(f"{name}: {family.description}")
            for key, p in family.params.items():
                print(f"    {key:<22} {p.default!s:>8} {p.unit:<6} [{p.lo}, {p.hi}]  {p.doc}")
        return 0
    from .campaign.command import main as campaign_main

    return campaign_main(args)


def _cmd_check_log(args) -> int:
    import json

    from vehcan.config import load_config

    from vehcan.can.codec import EFF_FLAG
    from vehcan.can.logs import LogError, read_log

    from .car_bus import check_frames

    from vehcan.cars import info

    try:
        car = info(args.car)
        signal_map = load_config(args.car).signal_map()
    except VehcanError as exc:
        raise SimEcuError(str(exc)) from None
    if signal_map is None:
        raise SimEcuError(f"{args.car} has no [inputs] signal map: not a car's bus")
    try:
        frames = [(t, key & ~EFF_FLAG, bool(key & EFF_FLAG), data)
                  for t, key, data, is_error in read_log(args.log) if not is_error]
    except LogError as exc:
        raise SimEcuError(str(exc)) from None
    report = check_frames(frames, signal_map)
    print(f"{args.log}: the {car.title}'s bus ({signal_map.dbc})")
    print(f"{'message':<14} {'protection':<10} {'frames':>7} {'decode err':>10} {'checksum':>9} "
          f"{'counter jumps':>13}")
    for name, row in report["messages"].items():
        print(f"{name:<14} {row['protection']:<10} {row['frames']:>7} {row['decode_errors']:>10} "
              f"{row['checksum_failures']:>9} {row['counter_jumps']:>13}")
    print(f"{'all':<25} {report['frames']:>7} {report['decode_errors']:>10} "
          f"{report['checksum_failures']:>9} {report['counter_jumps']:>13}   "
          f"({report['other_frames']} frames of other IDs"
          + (f"; {report['restarts']} sender restarts" if report["restarts"] else "") + ")")
    if args.json:
        write_text_atomic(args.json, json.dumps(report, indent=2) + "\n")
    print("ok" if report["ok"] else "FAILED: " + ("no frame of the car's mapped messages"
                                                  if not report["frames"] else "see the table")
          + (f"; {report['hint']}" if report["hint"] else ""))
    return 0 if report["ok"] else 1


def _usage(command: str, message: str) -> None:
    sys.stderr.write(f"sim-ecu {command}: error: {message} (see 'sim-ecu {command} --help')\n")
    sys.exit(2)


def main(argv: list[str] | None = None) -> int:
    """Exit status as `vehcan.cli_common` says (documented in --help): 0, 1 runtime failure,
    2 usage error, 130 / 143 interrupted, each with one line on stderr. ``run`` stops cleanly
    on SIGINT / SIGTERM once it plays, then exits 130 after Ctrl-C, 0 after SIGTERM."""
    with interrupts_raise_once("sim-ecu", signal.SIGINT, signal.SIGTERM):
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if hasattr(args, "faults"):
            args.faults = _resolve_faults(args.command, args)
        if (args.command == "validate" and args.drivetrain == "in_wheel"
                and args.brake_gain_scale != 1.0):
            parser.error("--brake-gain-scale needs --drivetrain front_axle or rear_axle (in-wheel "
                         "motors brake with their measured torque)")
        if args.command == "manoeuvres":
            _cmd_manoeuvres()
        elif args.command == "simulate":
            _cmd_simulate(args)
        elif args.command == "bench":
            _cmd_bench(args)
        elif args.command == "vehicle":
            _cmd_vehicle()
        elif args.command == "validate":
            _cmd_validate(args)
        elif args.command == "run":
            _cmd_run(args)
        elif args.command == "hil":
            from .hil import main as hil_main
            from .hil import manoeuvre_names

            _check_faults_fit("hil", args.faults, manoeuvre_names(args.manoeuvre))
            return hil_main(args)
        elif args.command == "attack":
            from .attack import main as attack_main

            return attack_main(args.json, args.manoeuvre)
        elif args.command == "campaign":
            return _cmd_campaign(args)
        elif args.command == "check-log":
            return _cmd_check_log(args)
        elif args.command == "record":
            from .ecu import write_log
            from .simulate import simulate

            signal_map = None
            if args.car is not None and args.config is not None:
                parser.error("record takes --car or --config, not both (a car's profile is its "
                             "configuration)")
            if args.car is not None:
                from .car_bus import write_car_log

                result = args.car.simulate(args.manoeuvre, seed=args.seed)
                with atomic_path(args.out) as tmp:
                    n = write_car_log(result, args.car.signal_map(), tmp,
                                      drivetrain=args.car.drivetrain, truth=not args.no_truth)
                print(f"{args.manoeuvre} on the {args.car.title}: {result.n} samples, {n} frames "
                      f"-> {args.out}")
                return 0
            if args.config is not None:
                from vehcan.config import load_config

                try:
                    signal_map = load_config(args.config).signal_map()
                except VehcanError as exc:
                    raise SimEcuError(str(exc)) from None
                if signal_map is None:
                    raise SimEcuError(f"{args.config} has no [inputs] signal map: without --config "
                                      "the log is of vehcan's own bus")
            result = simulate(get_manoeuvre(args.manoeuvre), seed=args.seed)
            with atomic_path(args.out) as tmp:
                if signal_map is None:
                    n = write_log(result, tmp, truth=not args.no_truth)
                else:
                    from .car_bus import write_car_log

                    n = write_car_log(result, signal_map, tmp)
            print(f"{args.manoeuvre}: {result.n} samples, {n} frames -> {args.out}")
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
        return report_interrupt("sim-ecu", interrupt, pending_line=_progress_open)
    if isinstance(exc, (SimEcuError, VehcanError)):
        sys.stderr.write(f"sim-ecu: error: {exc}\n")
        return EXIT_USAGE if isinstance(exc, UsageError) else EXIT_FAILURE
    if isinstance(exc, OSError):       # e.g. the disk filled up while writing an output
        sys.stderr.write(f"sim-ecu: error: {_os_error(exc)}\n")
        return EXIT_FAILURE
    return None


def _os_error(exc: OSError) -> str:
    where = f"{exc.filename}: " if exc.filename else ""
    return f"{where}{exc.strerror or exc}"


if __name__ == "__main__":
    sys.exit(main())
