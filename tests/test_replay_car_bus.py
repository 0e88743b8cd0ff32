"""Replay on a car's own bus is the daemon on it (`vehcan.replay_ticks`): a log whose messages
come at their own phases with jitter, so that some 10 ms ticks get two frames of a 100 Hz
message and others none (doubled ticks), replays with the daemon's sample times and dts — no
sample stepping with dt = 0 — to the same outputs the daemon `Service` publishes when fed the
log tick by tick on a fake clock; and the summary's duration is the log's span."""
import random

import can
import numpy as np
import pytest

pytest.importorskip("opendbc", reason="the car's DBC and checksums are opendbc's (vehcan[cars])")

from sim_ecu.car_bus import CarBus  # noqa: E402
from sim_ecu.cars import load_car  # noqa: E402
from vehcan import replay as replay_module  # noqa: E402
from vehcan.can.codec import Codec  # noqa: E402
from vehcan.can.mapped_ingest import MappedIngest  # noqa: E402
from vehcan.cars import resolve  # noqa: E402
from vehcan.cli import main as vehcan_main  # noqa: E402
from vehcan.config import load_config  # noqa: E402
from vehcan.daemon.loop import Service  # noqa: E402
from vehcan.estimators.strategy import Strategy  # noqa: E402
from vehcan.outputs_read import read_output  # noqa: E402
from vehcan.replay import run_replay  # noqa: E402

CAR = "vw_egolf"
TICKS = 1200                       # 12 s of the double lane change
T0 = 100.0                         # s, the log's clock at the first tick
WHEELS = ("FL", "FR", "RL", "RR")


def _car_frames(ticks: int = TICKS, t0: float = T0, seed: int = 1):
    """The car's frames as (t s, frame id, extended, data), in time order: each message at its
    own phase in the 10 ms period, each frame jittered by 1.5 ms (1 sigma)."""
    car = load_car(CAR)
    smap = car.signal_map()
    result = car.simulate("dlc-dry", seed=0)
    bus = CarBus(smap, car.drivetrain)
    rng = random.Random(seed)
    phase: dict[int, float] = {}
    frames = []
    for k in range(min(ticks, result.n)):
        for fid, data, ext in bus.frames(result, k):
            ph = phase.setdefault(fid, rng.uniform(0.0, 0.01))
            t = round(t0 + k * 0.01 + ph + rng.gauss(0.0, 0.0015), 6)    # as logged, to 1 us
            frames.append((t, fid, ext, bytes(data)))
    frames.sort(key=lambda f: f[0])
    return frames


def _write_log(path, frames):
    lines = [f"({t:.6f}) can0 {fid:08X}#{data.hex().upper()}" if ext
             else f"({t:.6f}) can0 {fid:03X}#{data.hex().upper()}" for t, fid, ext, data in frames]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def config():
    return load_config(resolve(CAR))


@pytest.fixture(scope="module")
def frames():
    return _car_frames()


@pytest.fixture
def car_log(tmp_path, frames):
    return _write_log(tmp_path / "car.log", frames)


class _LogBus(can.BusABC):
    """Delivers the log's frames up to ``now`` (s, the log's clock), each with its timestamp;
    keeps what the service sends."""

    def __init__(self, frames):
        super().__init__(channel="log")
        self.frames, self.i, self.now = frames, 0, -np.inf
        self.sent: list[can.Message] = []

    def recv(self, timeout=None):
        if self.i >= len(self.frames) or self.frames[self.i][0] > self.now:
            return None
        t, fid, ext, data = self.frames[self.i]
        self.i += 1
        return can.Message(arbitration_id=fid, is_extended_id=ext, data=data, timestamp=t)

    def _recv_internal(self, timeout):      # pragma: no cover - recv is overridden
        return None, False

    def send(self, msg, timeout=None):
        self.sent.append(msg)


def _daemon(frames, config):
    """The daemon on the log: a tick every 10 ms from half a period after the first frame, on a
    fake clock reading the log's time. Per tick that stepped: (samples stepped, `Estimates`,
    the published EstFx and EstMassVelocity decoded)."""
    bus = _LogBus(frames)
    clock = [0.0]
    service = Service(bus, strategy=Strategy(config), ingest=MappedIngest(config.signal_map()),
                      clock=lambda: clock[0], budget_clock=lambda: 0.0)
    codec = Codec()
    specs = {codec.by_name[n].frame_id: codec.by_name[n] for n in ("EstFx", "EstMassVelocity")}
    start, k, out = frames[0][0], 0, []
    while bus.i < len(frames) or k == 0 or bus.frames[-1][0] >= clock[0]:
        clock[0] = bus.now = start + (k + 0.5) * 0.01
        del bus.sent[:]
        r = service.tick()
        if r.samples:
            published = {}
            for msg in bus.sent:
                spec = specs.get(msg.arbitration_id)
                if spec is not None:
                    published.update(Codec.decode(spec, bytes(msg.data)))
            out.append((r.samples, service.latest, published))
        k += 1
    bus.shutdown()
    return out


def _stepped_dts(monkeypatch):
    """The dts the replay's strategy steps with (recorded around `Strategy.step_values`)."""
    dts: list[float] = []
    made = replay_module._strategy

    def recording(config, compiled):
        strategy = made(config, compiled)
        step = strategy.step_values

        def step_values(sample, dt):
            dts.append(dt)
            return step(sample, dt)
        strategy.step_values = step_values
        return strategy
    monkeypatch.setattr(replay_module, "_strategy", recording)
    return dts


def test_the_log_has_doubled_ticks(frames):
    # the premise: some 10 ms ticks (from half a period after the first frame) get two frames
    # of a 100 Hz message
    start = frames[0][0]
    fast = [f for f in frames if f[1] == frames[0][1]]
    per_tick: dict[int, int] = {}
    for t, *_ in fast:
        k = int(np.ceil((t - start) / 0.01 - 0.5))
        per_tick[k] = per_tick.get(k, 0) + 1
    assert max(per_tick.values()) >= 2


def test_no_replayed_sample_steps_with_dt_zero(car_log, config, tmp_path, monkeypatch):
    dts = _stepped_dts(monkeypatch)
    run_replay(car_log, tmp_path / "out.parquet", config, jobs=1, compiled=False)
    assert len(dts) > TICKS
    assert sum(1 for dt in dts if dt <= 0.0) == 0
    assert max(dts) <= 0.0100001


def test_replay_equals_what_the_daemon_publishes(car_log, frames, config, tmp_path):
    r = run_replay(car_log, tmp_path / "out.parquet", config, jobs=1, compiled=False)
    cols, _ = read_output(tmp_path / "out.parquet")
    daemon = _daemon(frames, config)
    assert sum(n for n, *_ in daemon) == r.samples == len(cols["t"])
    assert any(n == 2 for n, *_ in daemon)            # doubled ticks, stepped twice
    codec = Codec()
    lsb = {name: scale for spec in (codec.by_name["EstFx"], codec.by_name["EstMassVelocity"])
           for name, _, _, _, scale, _ in spec.layout}
    row, compared = -1, 0
    for n, e, published in daemon:
        row += n                                      # the tick's newest sample is published
        for w, wheel in enumerate(WHEELS):
            ours = cols[f"Fx_{wheel}"][row]
            if e.fx_valid[w]:
                # the daemon's estimate itself, to round-off
                assert cols[f"Fx_{wheel}_valid"][row]
                assert ours == pytest.approx(e.fx[w], rel=1e-9, abs=1e-6)
            if published.get(f"Fx_{wheel}_Valid"):
                assert abs(ours - published[f"Fx_{wheel}"]) <= lsb[f"Fx_{wheel}"] / 2 + 1e-6
                compared += 1
        if e.vx_valid:
            assert cols["Vx"][row] == pytest.approx(e.vx, rel=1e-9, abs=1e-9)
        if published.get("Vx_Valid"):
            assert abs(cols["Vx"][row] - published["Vx"]) <= lsb["Vx"] / 2 + 1e-9
            compared += 1
    assert compared > 4 * TICKS


def test_the_summary_gives_the_log_span_as_driving_time(tmp_path, frames, capsys):
    # two stretches, 3 s apart (a restart): their spans summed
    again = [(t + frames[-1][0] - frames[0][0] + 3.0, *rest) for t, *rest in _car_frames(500)]
    log = _write_log(tmp_path / "two.log", frames + again)
    span = (frames[-1][0] - frames[0][0]) + (again[-1][0] - again[0][0])
    assert vehcan_main(["replay", str(log), "--car", CAR, "--out", str(tmp_path / "o.csv"),
                        "--jobs", "1"]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert "1 restarts at sensor gaps" in line
    driving = float(line.split("(")[1].split(" s of driving")[0])
    assert abs(driving - span) <= 0.01 + 0.05    # printed to 0.1 s
    r = run_replay(log, tmp_path / "o2.csv", load_config(resolve(CAR)), jobs=1)
    assert abs(r.driving_s - span) <= 0.01
