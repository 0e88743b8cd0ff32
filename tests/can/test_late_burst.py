"""Sample numbering across gaps: a sender that stalled and then sends what it missed in one burst
is not a bus that was silent. Before the fix, the first frame of a 0.36 s burst was numbered 32
samples ahead (its timestamp said 36 periods had passed, its counter said 1), and every sample
after it kept that offset."""
from __future__ import annotations

from sim_ecu.ecu import sample_frames
from vehcan.can.codec import Codec
from vehcan.can.ingest import Ingest

CODEC = Codec()
FRAME_S = 0.0002        # frames of one burst back to back on the bus


def _feed(ingest, result, ks, stamps):
    """Sample k's frames at bus time stamps[i] (+ a frame time each); the released samples."""
    out = []
    for k, t in zip(ks, stamps):
        for j, (frame_id, data) in enumerate(sample_frames(result, k, CODEC, truth=False)):
            s = t + j * FRAME_S
            out += ingest.feed(frame_id, data, s, stamp_s=s)
    return out


def test_a_late_burst_keeps_the_samples_numbers(run_manoeuvre):
    result = run_manoeuvre("dlc-dry", 0)
    ingest = Ingest(CODEC)
    ks = list(range(100))
    # samples 0..49 on time; 50..85 sent late, all at 0.86 s (a 0.36 s stall); then on time
    stamps = [k * 0.01 for k in range(50)] + [0.85 + i * 0.0015 for i in range(36)] + \
             [k * 0.01 + 0.001 for k in range(86, 100)]
    samples = _feed(ingest, result, ks, stamps)
    assert [round(s.t / 0.01) for s in samples] == ks[:-1] or \
        [round(s.t / 0.01) for s in samples] == ks, "every sample once, with its own number"
    assert ingest.late_bursts == 1
    assert ingest.stats.incomplete_samples == 0
    # nothing in the burst looked like lost frames: every input stays healthy
    assert all(h.counter_errors == 0 for h in ingest.health.values())


def test_a_silent_bus_still_numbers_the_samples_by_time(run_manoeuvre):
    result = run_manoeuvre("dlc-dry", 0)
    ingest = Ingest(CODEC)
    # samples 50..85 never reach the bus (a 0.36 s silence); 86.. arrive on time
    ks = list(range(50)) + list(range(86, 100))
    samples = _feed(ingest, result, ks, [k * 0.01 for k in ks])
    numbers = [round(s.t / 0.01) for s in samples]
    assert numbers[:50] == list(range(50))
    assert 86 in numbers and all(n in ks for n in numbers), numbers
    assert ingest.late_bursts == 0


def test_the_held_gap_opens_only_past_half_a_counter_wrap(run_manoeuvre):
    """A gap of a few periods (a frame or two lost) is numbered at once, as before."""
    result = run_manoeuvre("dlc-dry", 0)
    ingest = Ingest(CODEC)
    ks = list(range(20)) + list(range(23, 40))
    samples = _feed(ingest, result, ks, [k * 0.01 for k in ks])
    assert [round(s.t / 0.01) for s in samples][:20] == list(range(20))
    assert 23 in [round(s.t / 0.01) for s in samples]
    assert not ingest._held or ingest._held[0][3] >= 0.39
