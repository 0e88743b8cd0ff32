"""Crafted frames that pass E2E but lie, through the daemon's own tick (in-process, virtual bus):
what the service publishes valid stays within its published bound, and what it saves of the mass
does not move. Each case is one the service got wrong before (in the comment)."""
from __future__ import annotations

import can
import numpy as np
import pytest

from sim_ecu.ecu import sample_frames
from sim_ecu.faults import FaultInjector, parse_spec
from vehcan.can.codec import Codec
from vehcan.daemon.loop import Service
from vehcan.daemon.state import StateStore

CODEC = Codec()
WHEELS = ("FL", "FR", "RL", "RR")


def _serve(result, faults: str, tmp_path, *, ticks: int | None = None) -> tuple[dict, Service]:
    """Play ``result`` through ``faults`` onto a virtual bus and tick the service once per sample;
    returns the published signals per tick (NaN where a message did not come) and the service."""
    tmp_path.mkdir(exist_ok=True)
    channel = f"lies-{tmp_path.parent.name}-{tmp_path.name}"
    plant = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    dut = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    probe = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    injector = FaultInjector.from_codec(parse_spec(faults), CODEC, seed=1) if faults else None
    wanted = {CODEC.by_name[n].key: n for n in ("EstFx", "EstForceStd", "EstMassVelocity", "EstLoadSpeedStd")}
    out: dict[str, list] = {}
    try:
        clock = [100.0]
        service = Service(dut, codec=CODEC, clock=lambda: clock[0], state_store=StateStore(tmp_path))
        n = ticks or result.n
        for k in range(n):
            frames = sample_frames(result, k, CODEC, truth=False)
            for frame_id, data in ([(f.frame_id, f.data) for f in injector.apply(k, frames)]
                                   if injector else frames):
                plant.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
            clock[0] += 0.01
            service.tick()
            row = {}
            while (msg := probe.recv(timeout=0.0)) is not None:
                name = wanted.get(msg.arbitration_id)
                if name:
                    row.update(CODEC.decode(CODEC.by_name[name], bytes(msg.data)))
            for key in set(out) | set(row):
                out.setdefault(key, [np.nan] * k).append(row.get(key, np.nan))
        return {k: np.asarray(v, float) for k, v in out.items()}, service
    finally:
        for bus in (plant, dut, probe):
            bus.shutdown()


def _vx_off(out, result, k0, k1) -> np.ndarray:
    """|V_x - truth| where published valid in ticks k0..k1 (the status frame lags by a tick)."""
    valid = out["Vx_Valid"][k0:k1] == 1
    return np.abs(out["Vx"][k0:k1] - result.columns["u"][k0 - 1:k1 - 1])[valid]


@pytest.mark.parametrize("faults", [
    # random in-range wheel speeds: V_x valid in 276 of 300 ticks more than 2 m/s off (worst 88)
    "random:WheelSpeedsFront@6+3,random:WheelSpeedsRear@6+3",
    # every sensor frame an all-zero payload: V_x valid at 0 while the car does 15 m/s
    ",".join(f"zero:{m}@6+2" for m in ("WheelSpeedsFront", "WheelSpeedsRear", "MotorTorques",
                                        "ImuAccel", "ImuRates", "Steering")),
])
def test_no_valid_speed_from_lying_wheels(run_manoeuvre, tmp_path, faults):
    result = run_manoeuvre("slalom-dry", 0)
    out, service = _serve(result, faults, tmp_path, ticks=1000)
    off = _vx_off(out, result, 550, 1000)
    assert len(off) and off.max() <= 1.0, f"V_x valid up to {off.max():.1f} m/s off"
    assert service.strategy.plausibility.implausible["speeds"] > 0, "the disagreement is counted"


def test_torque_on_locked_wheels_is_no_valid_force(run_manoeuvre, tmp_path):
    """1000 N m on every wheel with the wheels at 0: Fx was valid in 1200 of 1200 wheel-ticks,
    1-8.5 kN off; now no valid force is beyond 3 sigma of the truth."""
    result = run_manoeuvre("slalom-dry", 0)
    faults = "set:MotorTorques=1000@6+2,set:WheelSpeedsFront=0@6+2,set:WheelSpeedsRear=0@6+2"
    out, _ = _serve(result, faults, tmp_path, ticks=1000)
    for w in WHEELS:
        k = np.arange(590, 1000)
        valid = out[f"Fx_{w}_Valid"][k] == 1
        off = np.abs(out[f"Fx_{w}"][k] - result.columns[f"Fx_{w}"][k - 1])[valid]
        bound = 3.0 * np.maximum(out[f"Fx_{w}_Std"][k][valid], 25.0) + 5.0   # (the std's LSB, Fx's)
        assert np.all(off <= bound), f"{w}: {np.sum(off > bound)} valid ticks beyond 3 sigma"


def test_forged_torques_do_not_move_the_saved_mass(run_manoeuvre, tmp_path):
    """Torques 30 % high from 4 s: the mass went +25 % in 2 s, valid, and was saved; now what
    the service saves at the end is within 2 sigma of what it had learnt before the forging."""
    result = run_manoeuvre("slalom-dry", 0)
    _, before = _serve(result, "", tmp_path / "clean", ticks=400)
    learnt = before.strategy.learned_state()
    out, service = _serve(result, "scale:MotorTorques=1.3@4+11", tmp_path / "forged")
    assert service.save_state()
    saved = StateStore(tmp_path / "forged").load()
    assert abs(saved.mass_kg - learnt["mass"]) < 2.0 * learnt["std"]
    assert service.strategy.mass.check.disagreements >= 1
