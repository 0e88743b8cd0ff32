"""The sim-ECU on a production car's bus (issue 14 item 8): the car's DBC, rates and checksums
by opendbc's packer, checked as the car's receiver checks them; faults made as the car's ECU
would make them, and vehcan's receiver flagging them in time."""
import pytest

pytest.importorskip("opendbc", reason="the car's DBC and checksums come from opendbc (vehcan[cars])")

from sim_ecu.car_bus import CarBus, car_schedule, check_frames, groups_of  # noqa: E402
from sim_ecu.cars import load_car  # noqa: E402
from sim_ecu.faults import STANDARD, FaultSpecError, parse_spec  # noqa: E402
from vehcan.can.mapped_ingest import MappedIngest  # noqa: E402


@pytest.fixture(scope="module")
def vw():
    car = load_car("vw_egolf")
    return car, car.signal_map(), car.simulate("dlc-dry", seed=0)


def _play(signal_map, car, result, faults=(), n=None):
    bus = CarBus(signal_map, car.drivetrain, faults=faults)
    frames = []
    for k in range(n or result.n):
        frames.append([(k * 0.01, fid, ext, data) for fid, data, ext in bus.frames(result, k)])
    return bus, frames


def _flat(frames):
    return [f for sample in frames for f in sample]


def test_every_frame_decodes_passes_the_brand_checksum_and_continues_its_counter(vw):
    car, smap, result = vw
    _, frames = _play(smap, car, result, n=300)
    report = check_frames(_flat(frames), smap)
    assert report["ok"], report
    per = report["messages"]
    # each message at its own cycle: 100 Hz wheel speeds, the 50 Hz ESC cluster
    assert per["ESP_19"]["frames"] == 300 and per["ESP_02"]["frames"] == 150
    assert per["ESP_02"]["protection"] == "opendbc"


def test_a_sender_back_after_a_silence_is_a_restart_not_a_jump(vw):
    car, smap, result = vw
    _, first = _play(smap, car, result, n=50)
    _, again = _play(smap, car, result, n=50)          # a new sim-ECU: its counters from 0
    later = [[(t + 3.0, *rest) for t, *rest in sample] for sample in again]
    report = check_frames(_flat(first) + _flat(later), smap)
    assert report["ok"] and report["restarts"] == len(smap.messages)
    close = [[(t + 0.5, *rest) for t, *rest in sample] for sample in again]
    assert check_frames(_flat(first) + _flat(close), smap)["counter_jumps"] == 3   # protected ones


def test_the_standard_schedule_on_a_car_uses_its_messages_and_its_protection():
    vw_map = load_car("vw_egolf").signal_map()
    names = [f.name for f in car_schedule(STANDARD, vw_map)]
    assert names == ["drop:ESP_19@5+0.3", "crc:ESP_02@6.5+0.3", "stuck:LWI_01@8+0.3",
                     "dlc:Motor_11@9.5+0.3", "silence:bus@12.5+0.3", "junk:bus@14+0.3"]
    # the Hyundai protects none of its mapped messages in opendbc: no crc, no stuck
    kona = [f.kind for f in car_schedule(STANDARD, load_car("hyundai_kona_ev").signal_map())]
    assert kona == ["drop", "dlc", "silence", "junk"]


@pytest.mark.parametrize("spec, needle", [
    ("range:ESP_02@1+0.5", "range has no form on a car's bus"),
    ("crc:ESP_19@1+0.5", "ESP_19 carries no checksum on this car (protection none): nothing could "
                         "see the fault; messages with one: LWI_01, ESP_02, ESP_05"),
    ("drop:ImuAccel@1+0.5", "ImuAccel is not a mapped message of this car; allowed: ESP_19"),
])
def test_a_fault_the_cars_bus_cannot_carry_is_refused_by_name(spec, needle):
    with pytest.raises(FaultSpecError) as exc:
        car_schedule(parse_spec(spec, messages=None), load_car("vw_egolf").signal_map())
    assert needle in str(exc.value)


def test_each_fault_is_on_the_bus_as_the_receiver_sees_it(vw):
    car, smap, result = vw
    faults = parse_spec("crc:ESP_02@0.5+0.2,stuck:LWI_01@1+0.2,drop:ESP_05@1.5+0.2,"
                        "dlc:Motor_11@2+0.1", messages=None)
    bus, frames = _play(smap, car, result, faults, n=300)
    report = check_frames(_flat(frames), smap)["messages"]
    assert report["ESP_02"]["checksum_failures"] == 10        # 0.2 s at 50 Hz
    assert report["ESP_02"]["counter_jumps"] == 0              # the counter ran on
    assert report["LWI_01"]["checksum_failures"] == 0          # fresh data, right checksum ...
    assert report["LWI_01"]["counter_jumps"] == 21             # ... a frozen counter: 20 + 1 after
    assert report["ESP_05"]["counter_jumps"] == 1              # dropped: one gap
    assert report["ESP_05"]["frames"] == 150 - 10
    assert report["Motor_11"]["decode_errors"] == 10           # truncated
    assert bus.injected == 10 + 20 + 10 + 10


def _ingest_flags(smap, frames, group, start_s):
    """Feed the frames to vehcan's car-bus receiver tick by tick; the first tick time (s after
    ``start_s``) at which ``group`` is not ok."""
    ingest = MappedIngest(smap)
    for k, sample in enumerate(frames):
        t = k * 0.01
        for _, fid, ext, data in sample:
            key = fid | (0x80000000 if ext else 0)
            ingest.feed(key, data, t + 0.001, stamp_s=t)
        ingest.due(t + 0.005)
        if t >= start_s and not ingest.inputs_ok(t + 0.005)[group]:
            return round(t + 0.005 - start_s, 3)
    return None


@pytest.mark.parametrize("spec, message", [("crc:ESP_02@1+0.3", "ESP_02"),
                                           ("stuck:ESP_02@1+0.3", "ESP_02"),
                                           ("stuck:LWI_01@1+0.3", "LWI_01")])
def test_a_wrong_brand_checksum_or_a_frozen_counter_is_flagged_within_110_ms(vw, spec, message):
    car, smap, result = vw
    _, frames = _play(smap, car, result, parse_spec(spec, messages=None), n=200)
    for group in groups_of(smap)[message]:
        delay = _ingest_flags(smap, frames, group, 1.0)
        assert delay is not None and delay <= 0.110, (group, delay)


def test_a_car_message_maps_to_the_vehcan_groups_it_feeds(vw):
    _, smap, _ = vw
    groups = groups_of(smap)
    assert set(groups["ESP_02"]) == {"ImuAccel", "ImuRates"}
    assert set(groups["ESP_19"]) == {"WheelSpeedsFront", "WheelSpeedsRear"}
    assert groups["LWI_01"] == ("Steering",)


def test_frames_that_miss_a_tick_still_each_make_a_sample(vw):
    """The plant's frames arriving just after the daemon's drain, every other sample (the tick's
    phase on the plant's): the next tick has two samples' frames. Each becomes a sample, the
    older at its own bus time, so the strategy steps every 10 ms of data once."""
    car, smap, result = vw
    _, frames = _play(smap, car, result, n=60)
    ingest = MappedIngest(smap)
    made = []
    for tick in range(60):
        now = tick * 0.01 + 0.004
        # sample k's frames arrive at k * 10 ms + 0.5 ms, or, for odd k, 4.5 ms late: after the
        # drain of tick k
        for k in range(60):
            late = 0.0045 if k % 2 else 0.0
            t_arrive = k * 0.01 + 0.0005 + late
            if now - 0.01 < t_arrive <= now:
                for t, fid, ext, data in frames[k]:
                    ingest.feed(fid | (0x80000000 if ext else 0), data, now, stamp_s=t_arrive)
        made += [(tick, s) for s in ingest.due(now)]
    ticks = [tick for tick, _ in made]
    assert len(set(ticks)) < len(ticks)              # ticks with two samples
    times = [s.t for _, s in made]
    assert all(b > a for a, b in zip(times, times[1:]))
    # each sample is one plant sample (named by its newest frame's bus time), each plant sample
    # once, with that sample's wheel speed (km/h in ESP_19: 0.01 km/h steps)
    ks = [int(s.newest_frame_s // 0.01) for _, s in made]
    assert ks[-30:] == list(range(ks[-30], ks[-30] + 30))
    for (_, s), k in zip(made[-30:], ks[-30:]):
        assert s.omega[0] == pytest.approx(result.columns["omega_m_FL"][k], abs=0.01)
