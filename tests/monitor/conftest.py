"""A candump log with vehcan's outputs in it: the sim-ECU's Player and the vehcan `Service` on
python-can's in-process virtual bus for ~3 s of the paper's double lane change, every frame on
the bus written by a third listener (as `sim_ecu.demo` does)."""
from __future__ import annotations

import threading
import time

import can
import pytest

from sim_ecu.player import Player
from vehcan.daemon.loop import Service

SECONDS = 3.0


@pytest.fixture(scope="session")
def outputs_log(tmp_path_factory, run_manoeuvre):
    path = tmp_path_factory.mktemp("monitor") / "dlc-dry.log"
    result = run_manoeuvre("dlc-dry", 0)
    channel = f"monitor-log-{id(path)}"
    buses = [can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
             for _ in range(3)]
    plant, vehcan, probe = buses
    player = Player(plant, result)
    service = Service(vehcan)
    writer = can.CanutilsLogWriter(str(path), channel="vcan0")
    threads = [threading.Thread(target=player.run, daemon=True),
               threading.Thread(target=service.run, daemon=True)]
    try:
        for t in threads:
            t.start()
        end = time.monotonic() + SECONDS
        while time.monotonic() < end:
            msg = probe.recv(timeout=0.05)
            if msg is not None:
                writer.on_message_received(msg)
    finally:
        player.stop()
        service.stop()
        for t in threads:
            t.join(timeout=5.0)
        while (msg := probe.recv(timeout=0.0)) is not None:
            writer.on_message_received(msg)
        writer.stop()
        for bus in buses:
            bus.shutdown()
    assert not any(t.is_alive() for t in threads), "a thread of the log's run did not stop"
    return path
