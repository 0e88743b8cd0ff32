"""HIL on virtual CAN: sim-ECU and vehcan as separate OS processes, this process records and scores.

Transport: vcan0 if this kernel has SocketCAN and the device exists; otherwise python-can's
udp_multicast inside a private network namespace created here (root and util-linux `unshare`
needed: the command re-runs itself under `unshare -n`, brings up lo with multicast and a
224.0.0.0/4 route, so no datagram leaves the namespace); otherwise a clear error.

Ctrl-C: the namespace's process (this command, re-run) stops its vehcan and sim-ECU processes
and leaves no --json / --log behind (both are written under temporary names and renamed at the
end); the outer process forwards the interrupt to it, waits for it and reports it, as one line.
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from vehcan.can.bus import open_bus, socketcan_available
from vehcan.cli_common import EXIT_INTERRUPTED, atomic_path, child_env, write_text_atomic

from .errors import SimEcuError
from .faults import spec_text
from .manoeuvres import PAPER_MANOEUVRES, get_manoeuvre
from .recorder import Recorder

_NETNS_FLAG = "VEHCAN_HIL_IN_NETNS"
_GROUP = "239.74.163.2"


def _transport() -> tuple[str, str] | None:
    ok, _ = socketcan_available()
    if ok and Path("/sys/class/net/vcan0").exists():
        return "socketcan", "vcan0"
    if os.environ.get(_NETNS_FLAG) == "1":
        return "udp_multicast", _GROUP
    return None


def _reexec_in_netns(argv: list[str]) -> int:
    if os.geteuid() != 0 or shutil.which("unshare") is None or shutil.which("ip") is None:
        raise SimEcuError("HIL needs vcan0 (SocketCAN) or, without it, root with 'unshare' and 'ip' "
                          "to create a private network namespace for udp_multicast; neither is here")
    setup = ("ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && "
             "exec \"$@\"")
    # the inner process is this one's child (unshare and sh exec into it): it stays silent on
    # Ctrl-C and this one reports it (`child_env`)
    env = child_env({**os.environ, _NETNS_FLAG: "1"})
    inner = subprocess.Popen(["unshare", "-n", "sh", "-c", setup, "sh", sys.executable, "-m",
                              "sim_ecu", *argv], env=env)
    try:
        rc = inner.wait()
    except KeyboardInterrupt:
        # a terminal's Ctrl-C has reached it too; a SIGINT sent to this process alone has not
        with contextlib.suppress(ProcessLookupError):
            inner.send_signal(signal.SIGINT)
        try:
            inner.wait(timeout=INNER_STOP_S)
        except subprocess.TimeoutExpired:
            inner.kill()
            inner.wait()
        raise
    if rc == EXIT_INTERRUPTED:
        raise KeyboardInterrupt           # interrupted in there: reported here, as one line
    return rc


#: s: how long the namespace's process may take to stop its children and clean up after Ctrl-C
#: (the vehcan daemon's SIGTERM wait is 5 s)
INNER_STOP_S = 20.0


#: After the plant stops, keep recording this long: the daemon must still be publishing (its
#: status frames, all outputs invalid) for ``daemon_alive``; the estimates of the last samples
#: arrive meanwhile.
TAIL_S = 1.0
#: ``daemon_alive`` needs at least this many status frames in the last TAIL_S (half the 100 Hz
#: rate: a VM stall of a few hundred ms still passes, a stopped or hung loop does not).
ALIVE_MIN_STATUS = 50


def manoeuvre_names(manoeuvre: str) -> list[str]:
    return list(PAPER_MANOEUVRES) if manoeuvre == "all" else [get_manoeuvre(manoeuvre).name]


def _run_one(name: str, seed: int, interface: str, channel: str, writer, faults=(), car=None,
             car_map=None) -> dict:
    """One manoeuvre; ``car`` (`sim_ecu.cars.Car`, ``car_map`` its bus's signal map): the plant
    plays that car on its own bus and the daemon runs on the car's profile."""
    m = get_manoeuvre(name)
    probe = open_bus(interface, channel)
    recorder = Recorder(log_writer=writer, car_map=car_map)
    # --max-seconds is only a backstop: this process stops the daemon with SIGTERM after the tail
    vehcan_cmd = [sys.executable, "-m", "vehcan.cli", "run", "--interface", interface,
                  "--channel", channel, "--max-seconds", str(m.duration + 60.0),
                  "--state-dir", "none"]     # every run starts from the nominal mass
    plant_cmd = [sys.executable, "-m", "sim_ecu", "run", "--manoeuvre", name, "--seed", str(seed),
                 "--interface", interface, "--channel", channel]
    if car is not None:
        vehcan_cmd += ["--car", str(car.profile)]
        plant_cmd += ["--car", car.name]
    vehcan = subprocess.Popen(vehcan_cmd, stderr=subprocess.PIPE, text=True)
    if faults:
        plant_cmd += ["--faults", spec_text(faults)]
    alive = False
    plant = None
    try:
        time.sleep(1.5)                      # the daemon is up (imports, bus) before the plant plays
        plant = subprocess.Popen(plant_cmd, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + m.duration + 15.0
        next_poll = 0.0
        while (now := time.monotonic()) < deadline:
            msg = probe.recv(timeout=0.05)
            if msg is not None:
                recorder.on_message(msg)
            if now >= next_poll:             # the daemon never stops publishing: ask the plant
                if plant.poll() is not None:
                    break
                next_poll = now + 0.05
        plant.wait(timeout=10)
        tail_end = time.monotonic() + TAIL_S
        while time.monotonic() < tail_end:
            msg = probe.recv(timeout=0.05)
            if msg is not None:
                recorder.on_message(msg)
        tail_start = time.time() - TAIL_S    # message timestamps are wall-clock seconds
        alive = vehcan.poll() is None and recorder.status_frames_since(tail_start) >= ALIVE_MIN_STATUS
    finally:
        if plant is not None and plant.poll() is None:    # interrupted or failed mid-run
            plant.terminate()
        vehcan.terminate()
        try:
            _, err = vehcan.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            vehcan.kill()
            vehcan.wait()
            err = ""
        if plant is not None:
            try:
                plant.communicate(timeout=5)
            except subprocess.TimeoutExpired:
                plant.kill()
                plant.wait()
        for _ in range(20000):               # what is still queued
            msg = probe.recv(timeout=0.05)
            if msg is None:
                break
            recorder.on_message(msg)
        probe.shutdown()
    row = recorder.score()
    if not row:
        raise SimEcuError(f"{name}: no estimates received from the vehcan process ({err.strip()[-200:]})")
    row["timing"].update({"frames_lost": recorder.frames_lost, "counter_jumps": recorder.counter_jumps,
                          "late_ticks": int(recorder.last_status.get("LateTicks", -1)),
                          "frames_recorded": recorder.frames})
    if car_map is not None:
        from .car_bus import check_frames

        row["car_frames"] = check_frames(recorder.car_frames, car_map)
    if faults:
        row["faults"] = recorder.score_faults(faults)
        row["daemon_alive"] = alive
        row["nonfinite_outputs"] = recorder.nonfinite_outputs
    return row


def main(args) -> int:
    """Runs the HIL; returns the exit status (0, or the namespace's process's own, which has
    said why on stderr)."""
    transport = _transport()
    if transport is None:
        argv = ["hil", "--manoeuvre", args.manoeuvre, "--seed", str(args.seed), "--json", str(args.json)]
        if args.car is not None:
            argv += ["--car", args.car.name]
        if args.log:
            argv += ["--log", str(args.log)]
        if args.faults:
            argv += ["--faults", spec_text(args.faults)]
        rc = _reexec_in_netns(argv)
        if rc in (0, 1, 2):      # its error, if any, is on stderr already: one line, not two
            return rc
        raise SimEcuError(f"HIL inside the network namespace failed (exit {rc})")
    import can

    interface, channel = transport
    names = manoeuvre_names(args.manoeuvre)
    doc = {"seeds": [args.seed], "transport": f"{interface} {channel}", "manoeuvres": {}}
    car_map = None
    if args.car is not None:
        car_map = args.car.signal_map()
        doc["car"] = args.car.name
    with contextlib.ExitStack() as outputs:
        writer = None
        if args.log:         # under a temporary name until the JSON is written too
            writer = can.CanutilsLogWriter(str(outputs.enter_context(atomic_path(args.log))),
                                           channel="vcan0")
            outputs.callback(writer.stop)                 # before the rename
        for i, name in enumerate(names, 1):
            sys.stderr.write(f"[{i}/{len(names)}] {name}: playing in real time over {interface}...\n")
            doc["manoeuvres"][name] = _run_one(name, args.seed, interface, channel, writer,
                                               args.faults, args.car, car_map)
        if args.faults:
            _fault_summary(doc, args.faults)
        try:
            write_text_atomic(args.json, json.dumps(doc, indent=2) + "\n")
        except OSError as exc:
            raise SimEcuError(f"cannot write {args.json}: {exc.strerror}") from None
    print(nrms_note(bool(args.faults)))
    for name, row in doc["manoeuvres"].items():
        t = row["timing"]["sample_age_ms"]
        fy = " ".join(f"{row['nrms_percent']['Fy'][w]:.2f}" for w in ("FL", "FR", "RL", "RR"))
        print(f"{name}: NRMS % Fy {fy} | Vx {row['nrms_percent']['Vx']:.2f} | mass "
              f"{row['mass_error_percent']:.3f} % | {row['timing']['samples_scored']} samples | "
              f"age p50 {t['p50']:.1f} p99 {t['p99']:.1f} max {t['max']:.1f} ms | "
              f"late ticks {row['timing']['late_ticks']}, frames lost {row['timing']['frames_lost']}, "
              f"CRC failures {row['timing']['crc_failures']}")
        if "car_frames" in row:
            c = row["car_frames"]
            print(f"  {args.car.name} frames {c['frames']}: decode errors {c['decode_errors']}, "
                  f"checksum failures {c['checksum_failures']}, counter jumps {c['counter_jumps']}")
    for f in doc.get("faults", []):
        print(f"  {f['manoeuvre']} {f['name']:<30} detected {_opt(f['detected_ms'])} ms, recovered "
              f"{_opt(f['recovered_ms'])} ms, outputs flagged {f['outputs_flagged']}, kept {f['outputs_kept']}")
    if args.faults:
        print(f"  daemon alive {doc['daemon_alive']}, non-finite outputs {doc['nonfinite_outputs']}")
    return 0


def nrms_note(faults: bool) -> str:
    """How the headline's NRMS counts a sample (`Recorder.score`, `validate.nrms_percent`): every
    sample the daemon sent estimates for, an output it flagged invalid as an estimate of 0."""
    text = ("NRMS % (paper eq. 13) over every sample with estimates on the bus; an output flagged "
            "invalid counts as 0, i.e. at its full error")
    if faults:
        text += (": the fault periods are included, and the outputs vehcan flags invalid in them "
                 "count at full error, so these figures are above a clean run's")
    return text


def _opt(x) -> str:
    return "-" if x is None else f"{x:.1f}"


def _fault_summary(doc: dict, faults) -> None:
    """Move the per-manoeuvre fault results to the top of the JSON (one list over all manoeuvres),
    with daemon_alive (every run) and nonfinite_outputs (summed)."""
    doc["fault_spec"] = spec_text(faults)
    doc["faults"] = []
    alive, nonfinite = True, 0
    for name, row in doc["manoeuvres"].items():
        doc["faults"] += [{"manoeuvre": name, **f} for f in row.pop("faults")]
        alive = alive and row.pop("daemon_alive")
        nonfinite += row.pop("nonfinite_outputs")
        row["nrms_note"] = nrms_note(True)
    doc["daemon_alive"] = alive
    doc["nonfinite_outputs"] = nonfinite
