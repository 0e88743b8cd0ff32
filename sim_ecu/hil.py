"""HIL on virtual CAN: sim-ECU and vehcan as separate OS processes, this process records and scores.

Transport: vcan0 if this kernel has SocketCAN and the device exists; otherwise python-can's
udp_multicast inside a private network namespace created here (root and util-linux `unshare`
needed: the command re-runs itself under `unshare -n`, brings up lo with multicast and a
224.0.0.0/4 route, so no datagram leaves the namespace); otherwise a clear error.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from vehcan.can.bus import open_bus, socketcan_available

from .errors import SimEcuError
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
    env = dict(os.environ, **{_NETNS_FLAG: "1"})
    return subprocess.call(["unshare", "-n", "sh", "-c", setup, "sh", sys.executable, "-m", "sim_ecu", *argv],
                           env=env)


def _run_one(name: str, seed: int, interface: str, channel: str, writer) -> dict:
    m = get_manoeuvre(name)
    probe = open_bus(interface, channel)
    recorder = Recorder(log_writer=writer)
    vehcan = subprocess.Popen([sys.executable, "-m", "vehcan.cli", "run", "--interface", interface,
                               "--channel", channel, "--max-seconds", str(m.duration + 3.0),
                               "--state-dir", "none"],     # every run starts from the nominal mass
                              stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(1.5)                      # the daemon is up (imports, bus) before the plant plays
        plant = subprocess.Popen([sys.executable, "-m", "sim_ecu", "run", "--manoeuvre", name,
                                  "--seed", str(seed), "--interface", interface, "--channel", channel],
                                 stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + m.duration + 15.0
        while time.monotonic() < deadline:
            msg = probe.recv(timeout=0.05)
            if msg is not None:
                recorder.on_message(msg)
            elif plant.poll() is not None and time.monotonic() > deadline - 13.0:
                break
        plant.wait(timeout=10)
        for _ in range(20000):
            msg = probe.recv(timeout=0.2)
            if msg is None:
                break
            recorder.on_message(msg)
    finally:
        vehcan.terminate()
        try:
            _, err = vehcan.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            vehcan.kill()
            err = ""
        probe.shutdown()
    row = recorder.score()
    if not row:
        raise SimEcuError(f"{name}: no estimates received from the vehcan process ({err.strip()[-200:]})")
    row["timing"].update({"frames_lost": recorder.frames_lost, "counter_jumps": recorder.counter_jumps,
                          "late_ticks": int(recorder.last_status.get("LateTicks", -1)),
                          "frames_recorded": recorder.frames})
    return row


def main(args) -> None:
    transport = _transport()
    if transport is None:
        argv = ["hil", "--manoeuvre", args.manoeuvre, "--seed", str(args.seed), "--json", str(args.json)]
        if args.log:
            argv += ["--log", str(args.log)]
        rc = _reexec_in_netns(argv)
        if rc != 0:
            raise SimEcuError(f"HIL inside the network namespace failed (exit {rc})")
        return
    import can

    interface, channel = transport
    names = list(PAPER_MANOEUVRES) if args.manoeuvre == "all" else [get_manoeuvre(args.manoeuvre).name]
    writer = can.CanutilsLogWriter(str(args.log), channel="vcan0") if args.log else None
    doc = {"seeds": [args.seed], "transport": f"{interface} {channel}", "manoeuvres": {}}
    try:
        for i, name in enumerate(names, 1):
            sys.stderr.write(f"[{i}/{len(names)}] {name}: playing in real time over {interface}...\n")
            doc["manoeuvres"][name] = _run_one(name, args.seed, interface, channel, writer)
    finally:
        if writer is not None:
            writer.stop()
    try:
        Path(args.json).write_text(json.dumps(doc, indent=2) + "\n")
    except OSError as exc:
        raise SimEcuError(f"cannot write {args.json}: {exc.strerror}") from None
    for name, row in doc["manoeuvres"].items():
        t = row["timing"]["sample_age_ms"]
        fy = " ".join(f"{row['nrms_percent']['Fy'][w]:.2f}" for w in ("FL", "FR", "RL", "RR"))
        print(f"{name}: Fy {fy} | Vx {row['nrms_percent']['Vx']:.2f} | mass {row['mass_error_percent']:.3f} % | "
              f"age p50 {t['p50']:.1f} p99 {t['p99']:.1f} max {t['max']:.1f} ms | "
              f"late ticks {row['timing']['late_ticks']}, frames lost {row['timing']['frames_lost']}, "
              f"CRC failures {row['timing']['crc_failures']}")
