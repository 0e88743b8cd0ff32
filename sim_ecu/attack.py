"""Attack bench: the vehcan daemon on a live virtual bus, hit by what took it down before
(a malformed datagram, an unbuildable frame, a flood of valid frames).

In a private network namespace (as `sim_ecu.hil`: udp_multicast on loopback, nothing leaves it),
this starts the vehcan daemon and the sim-ECU playing a manoeuvre in a loop, records every status
frame with its kernel receive time, and at set times:

1. sends one datagram that is not a python-can message at all (not msgpack);
2. sends one frame python-can cannot build on receipt (ID 0x800 on an 11-bit frame, check=False);
3. dumps a burst of sensor frames onto the bus as fast as this process can send them (a
   recorded drive, E2E-valid, so that nearly every frame completes a sample).

Scored: the daemon still runs and publishes (>= 50 status frames in the second after each event);
the largest gap between status frames while the burst arrives, and over the whole run.
Timing figures are measurements of this machine under its load (a benchmark, not a test).
"""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from vehcan.can.bus import open_bus
from vehcan.can.codec import Codec

from .errors import SimEcuError
from .hil import _GROUP, _NETNS_FLAG, _reexec_in_netns, _transport

#: s after the daemon and the plant have started
EVENTS = (("datagram", 3.0), ("frame_0x800", 4.0), ("burst", 5.0))
BURST_FRAMES = 50_000
ALIVE_WINDOW_S = 1.0         # after each event (the burst: after its last frame)
ALIVE_MIN_STATUS = 50        # status frames in that window (half the 100 Hz rate)
GAP_BAR_MS = 100.0           # the bar for the largest status gap during the burst


class _StatusRecorder(threading.Thread):
    """Receives on its own bus and keeps the kernel receive time of every status frame."""

    def __init__(self, interface: str, channel: str, status_id: int) -> None:
        super().__init__(name="status-recorder", daemon=True)
        self.bus = open_bus(interface, channel)
        self.status_id = status_id
        self.stamps: list[float] = []
        self.frames = 0
        self.errors = 0
        self._halt = threading.Event()

    def run(self) -> None:
        while not self._halt.is_set():
            try:
                msg = self.bus.recv(timeout=0.05)
            except Exception:            # noqa: BLE001 - the attack's own datagrams land here too
                self.errors += 1
                continue
            if msg is None:
                continue
            self.frames += 1
            if msg.arbitration_id == self.status_id and not msg.is_extended_id:
                self.stamps.append(msg.timestamp)

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=5.0)
        self.bus.shutdown()

    def count(self, start: float, end: float) -> int:
        return sum(start <= t < end for t in self.stamps)

    def max_gap_ms(self, start: float, end: float) -> float:
        inside = [t for t in self.stamps if start <= t <= end]
        before = [t for t in self.stamps if t < start]
        points = ([before[-1]] if before else []) + inside
        gaps = [b - a for a, b in zip(points, points[1:])]
        return 1e3 * max(gaps) if gaps else float("inf")


def _burst_frames(n: int) -> list[tuple[int, bytes]]:
    """n sensor frames of a recorded dry DLC (E2E-valid, counters in sequence)."""
    from .ecu import sample_frames
    from .manoeuvres import get_manoeuvre
    from .simulate import simulate

    codec = Codec()
    result = simulate(get_manoeuvre("dlc-dry"), seed=1)
    out: list[tuple[int, bytes]] = []
    k = 0
    while len(out) < n:
        out += sample_frames(result, k % result.n, codec, truth=False)
        k += 1
    return out[:n]


def _burst_sender(interface: str, channel: str, burst: list) -> None:
    """The burst, from a process of its own at the lowest priority: it stands for another node on
    the bus, which does not take the estimator's CPU on a real car."""
    import can

    os.nice(19)
    bus = open_bus(interface, channel)
    try:
        for frame_id, data in burst:
            try:
                bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False),
                         timeout=0.0)
            except can.CanError:
                pass
    finally:
        bus.shutdown()


def _send_burst(interface: str, channel: str, burst: list) -> None:
    import multiprocessing

    proc = multiprocessing.get_context("fork").Process(target=_burst_sender,
                                                       args=(interface, channel, burst))
    proc.start()
    proc.join(timeout=120.0)
    if proc.is_alive():
        proc.kill()
        proc.join()


def _send_raw_datagram(group: str, port: int) -> None:
    """One UDP datagram that is not msgpack, to the bus's group (inside the namespace)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
        sock.sendto(b"\xc1 this is not a CAN frame", (group, port))
    finally:
        sock.close()


def run_attack(interface: str, channel: str, manoeuvre: str = "dlc-dry") -> dict:
    import can

    codec = Codec()
    status_id = codec.by_name["VehcanStatus"].frame_id
    burst = _burst_frames(BURST_FRAMES)
    recorder = _StatusRecorder(interface, channel, status_id)
    recorder.start()
    daemon = subprocess.Popen([sys.executable, "-m", "vehcan.cli", "run", "--interface", interface,
                               "--channel", channel, "--state-dir", "none", "--max-seconds", "120"],
                              stderr=subprocess.PIPE, text=True)
    plant = None
    attacker = open_bus(interface, channel)
    doc: dict = {"transport": f"{interface} {channel}", "events": {}}
    try:
        time.sleep(1.5)                       # the daemon is up before the plant plays
        plant = subprocess.Popen([sys.executable, "-m", "sim_ecu", "run", "--manoeuvre", manoeuvre,
                                  "--interface", interface, "--channel", channel, "--loop",
                                  "--no-truth"], stderr=subprocess.PIPE, text=True)
        t0 = time.time()
        for name, at in EVENTS:
            time.sleep(max(0.0, t0 + at - time.time()))
            start = time.time()
            if name == "datagram":
                if interface == "udp_multicast":
                    port = getattr(attacker, "_multicast", None)
                    _send_raw_datagram(channel, getattr(port, "port", 43113))
            elif name == "frame_0x800":
                attacker.send(can.Message(arbitration_id=0x800, is_extended_id=False,
                                          data=bytes(8), check=False))
            else:
                _send_burst(interface, channel, burst)
            end = time.time()
            doc["events"][name] = {"sent_at_s": round(start - t0, 3), "sending_s": round(end - start, 3),
                                   "_start": start, "_end": end}
        time.sleep(ALIVE_WINDOW_S + 0.5)
        for name, ev in doc["events"].items():
            start, end = ev.pop("_start"), ev.pop("_end")
            ev["status_frames_in_next_s"] = recorder.count(end, end + ALIVE_WINDOW_S)
            ev["alive_after"] = (daemon.poll() is None
                                 and ev["status_frames_in_next_s"] >= ALIVE_MIN_STATUS)
            ev["max_status_gap_ms"] = round(recorder.max_gap_ms(start, end + 0.2), 1)
        burst_ev = doc["events"]["burst"]
        burst_ev["frames"] = BURST_FRAMES
        doc["daemon_running"] = daemon.poll() is None
        doc["max_status_gap_ms_whole_run"] = round(recorder.max_gap_ms(t0, time.time()), 1)
        doc["status_frames"] = len(recorder.stamps)
        doc["acceptance"] = {
            "alive_after_every_event": all(e["alive_after"] for e in doc["events"].values()),
            f"burst_gap_at_most_{GAP_BAR_MS:.0f}_ms": burst_ev["max_status_gap_ms"] <= GAP_BAR_MS,
        }
    finally:
        if plant is not None:
            plant.terminate()
            try:
                plant.communicate(timeout=5)
            except subprocess.TimeoutExpired:
                plant.kill()
        daemon.terminate()
        try:
            _, err = daemon.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            daemon.kill()
            _, err = daemon.communicate()
        attacker.shutdown()
        recorder.stop()
    doc["daemon_exit_code"] = daemon.returncode
    lines = err.splitlines()
    doc["daemon_log_tail"] = [line for line in lines if "WARNING" in line or "ERROR" in line][-8:]
    doc["daemon_summary"] = next((line for line in reversed(lines) if "vehcan stopped" in line), "")
    return doc


def main(json_path: Path | None, manoeuvre: str = "dlc-dry") -> int:
    transport = _transport()
    if transport is None:
        argv = ["attack", "--manoeuvre", manoeuvre]
        if json_path is not None:
            argv += ["--json", str(json_path)]
        rc = _reexec_in_netns(argv)
        if rc != 0:
            raise SimEcuError(f"the attack bench inside the network namespace failed (exit {rc})")
        return 0
    doc = run_attack(*transport, manoeuvre=manoeuvre)
    text = json.dumps(doc, indent=2) + "\n"
    if json_path is not None:
        tmp = Path(f"{json_path}.tmp")
        tmp.write_text(text)
        os.replace(tmp, json_path)
    for name, ev in doc["events"].items():
        print(f"{name:<12} alive after: {ev['alive_after']}  status frames in the next second "
              f"{ev['status_frames_in_next_s']}  largest status gap {ev['max_status_gap_ms']} ms"
              + (f"  ({ev['frames']} frames sent in {ev['sending_s']} s)" if name == "burst" else ""))
    print(doc["daemon_summary"])
    print(f"daemon running {doc['daemon_running']}; largest status gap over the run "
          f"{doc['max_status_gap_ms_whole_run']} ms; acceptance {doc['acceptance']}")
    return 0 if all(doc["acceptance"].values()) else 1


__all__ = ["run_attack", "main", "_GROUP", "_NETNS_FLAG"]
