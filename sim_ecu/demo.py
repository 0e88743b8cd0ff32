"""Zero-setup demo (test bench): the sim-ECU and the vehcan service on python-can's in-process
virtual bus, one manoeuvre in real time with a live view, then the NRMS table and plots.

No root, no vcan: everything runs in this process (threads). ``vehcan demo`` hands over here.
Its files appear in the output directory when the demo has finished, all at once
(`vehcan.cli_common.staged_dir`): an interrupted or failed demo leaves nothing that looks like
a finished one.
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys
import threading
import time
from pathlib import Path

from vehcan.cli_common import staged_dir
from vehcan.daemon.timing import settle_heap

from .errors import SimEcuError
from .manoeuvres import get_manoeuvre
from .demo_view import LiveView, bus_trace
from .recorder import Recorder
from .simulate import simulate
from .validate import PAPER_TABLES


#: The bus score starts 0.1 s into the manoeuvre. In its first samples the plant steps from free
#: rolling to drive (Fx 0 -> 1.2 kN in one step; the estimate lags by 500 N for two samples), and
#: whether the service steps each of them in a tick of its own, and so publishes and the recorder
#: scores it, depends on how the threads start: one of them more or less moved Fx NRMS by
#: 0.15-0.35 points between otherwise identical runs. From 0.1 s on, runs repeat within ~0.05.
SCORED_FROM_S = 0.1


def run_demo(manoeuvre: str = "slalom-dry", out: Path = Path("out/demo"), *, seed: int = 0,
             live: bool = True, duration_s: float | None = None) -> dict:
    """``duration_s``: play only the manoeuvre's first seconds (a quick check of an install);
    None plays all of it."""
    m = get_manoeuvre(manoeuvre)
    if duration_s is not None:
        if not 1.0 <= duration_s < math.inf:
            raise SimEcuError(f"demo duration {duration_s:g} s: give at least 1 s")
        m = dataclasses.replace(m, duration=min(duration_s, m.duration))
    print(f"sim-ecu: simulating {m.name} ({m.duration:g} s; the first run on a machine compiles "
          "the plant's kernels, up to a minute)", flush=True)
    result = simulate(m, seed=seed)
    settle_heap()
    print(f"playing {m.name} in real time ({m.duration:g} s) onto an in-process bus, vehcan "
          "listening", flush=True)
    with staged_dir(out) as stage:
        row, log_name = _run(m, result, stage, seed=seed, live=live)
    print(f"\nwritten to {out}/: nrms.md, result.json, {log_name} (candump -L), plots/")
    return row


def _run(m, result, out: Path, *, seed: int, live: bool) -> tuple[dict, str]:
    """The demo proper, its files written into ``out`` (the staging directory)."""
    import can

    from vehcan.daemon.loop import Service

    manoeuvre = m.name
    channel = f"vehcan-demo-{id(result)}"
    bus_plant = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    bus_vehcan = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    bus_probe = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    from .player import Player

    player = Player(bus_plant, result)
    service = Service(bus_vehcan)
    log_path = out / f"{manoeuvre}.log"
    writer = can.CanutilsLogWriter(str(log_path), channel="vcan0")
    recorder = Recorder(log_writer=writer)
    threads = [threading.Thread(target=player.run, name="sim-ecu", daemon=True),
               threading.Thread(target=service.run, name="vehcan", daemon=True)]
    view = LiveView(sys.stdout) if live else None
    try:
        # The service first, ticking before the plant's first sample, and the samples half a
        # period after its ticks: each tick then takes one sample, with 5 ms of margin for
        # jitter either way. A tick that takes two steps both and publishes (so the recorder
        # scores) only the newer; which samples go unscored would otherwise depend on the
        # threads' start-up and phase, and the first samples carry the start's transient (500 N
        # of 2 kN on Fx): one of them more or less moves Fx NRMS by 0.15 points.
        threads[1].start()
        ready = time.monotonic() + 5.0
        while service.ticks < 3 and threads[1].is_alive() and time.monotonic() < ready:
            time.sleep(0.005)
        threads[0] = threading.Thread(target=player.run, name="sim-ecu", daemon=True,
                                      kwargs={"start_at": service.rate.next + 0.025})
        threads[0].start()
        t0 = time.monotonic()
        next_view = t0
        # until the plant has played its last sample, then a few periods for the last estimates
        # (fewer than the service's silence warning waits for)
        ended = None
        while ended is None or time.monotonic() - ended < 0.05:
            if ended is None and not threads[0].is_alive():
                ended = time.monotonic()
            msg = bus_probe.recv(timeout=0.05)
            if msg is not None:
                recorder.on_message(msg)
            if view is not None and time.monotonic() >= next_view and recorder.rows:
                next_view += view.interval_s
                view.show(recorder)
            if time.monotonic() - t0 > m.duration + 2.0:
                break
    finally:
        if view is not None:
            view.close()
        player.stop()
        service.stop()
        for t in threads:
            t.join(timeout=2.0)
        for _ in range(10000):                       # what is still queued, then stop
            msg = bus_probe.recv(timeout=0.0)
            if msg is None:
                break
            recorder.on_message(msg)
        writer.stop()
        for bus in (bus_plant, bus_vehcan, bus_probe):
            bus.shutdown()
    row = recorder.score(from_s=SCORED_FROM_S)
    if not row:
        raise SimEcuError("the demo received no estimates from vehcan")
    row["timing"]["late_ticks"] = service.rate.late_ticks
    row["timing"]["frames_lost"] = recorder.frames_lost
    (out / "result.json").write_text(json.dumps({"manoeuvre": manoeuvre, "seed": seed, **row}, indent=2))
    table = _table(manoeuvre, row)
    (out / "nrms.md").write_text(table + "\n")
    print(table)
    try:
        from .plots import plot_run

        plot_run(result, bus_trace(result, recorder), out / "plots", source="over the bus")
    except SimEcuError as exc:
        print(f"(no plots: {exc})")
    return row, log_path.name


def _table(name: str, row: dict) -> str:
    paper = PAPER_TABLES.get(name, {})
    lines = [f"## {name} over the bus (NRMS %, paper in parentheses; scored from "
             f"{SCORED_FROM_S:g} s)", "",
             "| | FL | FR | RL | RR |", "|---|---|---|---|---|"]
    for label in ("Fx", "Fy", "Fz"):
        cells = []
        for i, w in enumerate(("FL", "FR", "RL", "RR")):
            ref = f" ({paper[label][i]})" if paper else ""
            cells.append(f"{row['nrms_percent'][label][w]:.2f}{ref}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append(f"\nVx {row['nrms_percent']['Vx']:.2f} % (baseline {row['nrms_percent']['Vx_baseline']:.2f} %"
                 + (f", paper {paper['Vx']}" if paper else "") + f"); mass error {row['mass_error_percent']:.3f} %"
                 + (f" (paper {paper['mass']})" if paper else ""))
    t = row["timing"]["sample_age_ms"]
    lines.append(f"sample age p50 {t['p50']:.1f} ms, p99 {t['p99']:.1f} ms, max {t['max']:.1f} ms; "
                 f"CRC failures {row['timing']['crc_failures']}")
    return "\n".join(lines)
