"""Listen to a bus (test bench): keep every frame (optionally as a candump log), and score the
estimates vehcan published against the truth frames of the samples they used.

On a car's own bus (``car_map``: the car's signal map) the sensor frames are the car's, kept for
`sim_ecu.car_bus.check_frames`, and vehcan makes its samples on its own tick; its status names
the receive time of the newest frame it used (ms, mod 4.096 s), and each tick's estimates are
scored against the truth of the plant sample that frame belonged to."""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from vehcan.can.codec import Codec, frame_key
from vehcan.degradation import BUS_CONDITIONS, OUTPUTS, TABLE

from .params import WHEELS
from .validate import nrms_percent

_EST = ("EstFx", "EstFy", "EstFz", "EstMassVelocity")


@dataclass
class _Row:
    index: int
    age_s: float
    values: dict


@dataclass
class Recorder:
    codec: Codec = field(default_factory=Codec)
    log_writer: object | None = None
    frames: int = 0
    crc_failures: int = 0
    counter_jumps: int = 0
    frames_lost: int = 0           # from counter gaps per message (gaps of >= 16 frames alias)
    last_status: dict = field(default_factory=dict)
    truth: dict = field(default_factory=dict)          # sample index -> {name: value}
    truth_time: dict = field(default_factory=dict)     # sample index -> arrival time
    rows: list = field(default_factory=list)
    car_map: object | None = None          # the car's signal map: a car's own bus

    def __post_init__(self) -> None:
        #: a car's bus: its frames as (arrival s, identifier, 29-bit, payload), for
        #: `car_bus.check_frames`
        self.car_frames: list[tuple[float, int, bool, bytes]] = []
        self._vehcan_keys = None
        if self.car_map is not None:      # only vehcan's outputs and the truth are vehcan's here
            self._vehcan_keys = {spec.frame_id for name, spec in self.codec.by_name.items()
                                 if name.startswith(("Est", "Truth", "VehcanStatus"))}
        self._truth_arrivals: list[float] = []
        self._truth_order: list[int] = []
        self._tick_first_est: float | None = None
        self._last_counter: dict[int, int] = {}
        self._index_of_counter: dict[int, int] = {}
        self._est: dict[str, dict] = {}
        self._truth_parts: dict[str, float] = {}
        self._last_scored = -1
        self._index_of_seq: dict[int, int] = {}
        self._seq_offset: int | None = None
        # every vehcan frame (Est* and VehcanStatus) in arrival order: (arrival s, message, values)
        self.output_log: list[tuple[float, str, dict]] = []
        self.nonfinite_outputs = 0

    def on_message(self, msg) -> None:
        self.frames += 1
        if self.log_writer is not None:
            self.log_writer.on_message_received(msg)
        if self._vehcan_keys is not None and (msg.is_extended_id or msg.is_error_frame or
                                              msg.arbitration_id not in self._vehcan_keys):
            if not msg.is_error_frame:
                self.car_frames.append((msg.timestamp, msg.arbitration_id, bool(msg.is_extended_id),
                                        bytes(msg.data)))
            return
        spec, reason = self.codec.check(frame_key(msg.arbitration_id, msg.is_extended_id),
                                        bytes(msg.data))
        if spec is None:
            return
        if reason:
            self.crc_failures += 1
            return
        counter = self.codec.counter(msg.data)
        last = self._last_counter.get(spec.frame_id)
        if last is not None and (counter - last) & 0x0F != 1:
            self.counter_jumps += 1
            self.frames_lost += ((counter - last) & 0x0F) - 1 if counter != last else 0
        self._last_counter[spec.frame_id] = counter
        values = self.codec.decode(spec, bytes(msg.data))
        name = spec.name
        if name in ("TruthFx", "TruthFy", "TruthFz"):
            self._truth_parts.update(values)        # the sample's TruthMotion comes last
        elif name == "TruthMotion":
            idx = int(values["SampleIndex"])
            self.truth[idx] = {**self._truth_parts, **values}
            self._truth_parts = {}
            self.truth_time[idx] = msg.timestamp
            self._index_of_counter[counter] = idx
            self._index_of_seq[idx & 0xFF] = idx
            self._truth_arrivals.append(msg.timestamp)
            self._truth_order.append(idx)
        elif name.startswith("Est"):
            if self._tick_first_est is None:
                self._tick_first_est = msg.timestamp
            self._est[name] = values
            self.output_log.append((msg.timestamp, name, values))
            self.nonfinite_outputs += _nonfinite(values)
        elif name == "VehcanStatus":
            self.last_status = values
            self.output_log.append((msg.timestamp, name, values))
            # sent last in each tick: the tick's estimates are complete; SampleCounter names the
            # newest sensor sample they used
            tick_start, self._tick_first_est = self._tick_first_est, None
            if not values["SampleKnown"]:
                return                  # vehcan has not used a sample yet: nothing to score
            if self.car_map is not None:
                idx = self._car_sample(int(values["SampleCounter"]), int(values["SampleSeq"]),
                                       msg.timestamp)
            else:
                idx = self._truth_index(int(values["SampleCounter"]), int(values["SampleSeq"]))
            if idx is None or idx <= self._last_scored or not all(n in self._est for n in _EST):
                return                  # each sample is scored once, by the first estimate using it
            self._last_scored = idx
            merged = {}
            for n in _EST:
                merged.update(self._est[n])
            sent = tick_start if self.car_map is not None and tick_start is not None else msg.timestamp
            age = sent - self.truth_time.get(idx, msg.timestamp)
            self.rows.append(_Row(index=idx, age_s=age, values=merged))

    def _car_sample(self, counter: int, seq: int, status_s: float) -> int | None:
        """On a car's bus: the truth sample of the newest frame the estimates used. The status
        gives that frame's receive time in ms mod 4096 (`vehcan.daemon.loop`; the same host
        clock as this recorder's arrival times); it is the latest such time before the status
        frame. The plant sends each sample's truth right after its car frames: the newest truth
        that arrived by then (plus the ms the time was cut to, and a ms of slack)."""
        ms = (counter << 8) | seq
        now_ms = math.floor(status_s * 1000.0)
        frame_ms = now_ms - ((now_ms - ms) % 4096)
        i = bisect.bisect_right(self._truth_arrivals, (frame_ms + 2) / 1000.0)
        return self._truth_order[i - 1] if i else None

    def status_frames_since(self, t_s: float) -> int:
        """VehcanStatus frames that arrived at or after ``t_s`` (recorder clock, s)."""
        return sum(1 for ts, name, _ in self.output_log if ts >= t_s and name == "VehcanStatus")

    def score_faults(self, faults) -> list[dict]:
        """Per-fault detection / recovery scores from what was recorded (see ``fault_scores``)."""
        groups = None
        if self.car_map is not None:
            from .car_bus import groups_of

            groups = groups_of(self.car_map)
        return fault_scores(faults, self.output_log, self.truth_time, groups)

    def _truth_index(self, counter: int, seq: int) -> int | None:
        """The truth sample an estimate used. The first status aligns vehcan's sample sequence with
        the truth index through the 4-bit counter (unambiguous while the lag is < 16 periods);
        after that the 8-bit sequence number identifies the sample within 2.56 s."""
        if self._seq_offset is None:
            idx = self._index_of_counter.get(counter)
            if idx is None:
                return None
            self._seq_offset = (idx - seq) & 0xFF
        want = (seq + self._seq_offset) & 0xFF
        idx = self._index_of_seq.get(want)
        return idx

    def score(self, from_s: float = 0.0) -> dict:
        """The validate JSON row shape, from the bus; plus timing. ``from_s``: score only the
        samples from that manoeuvre time on."""
        first = round(from_s / 0.01)
        rows = [r for r in self.rows if r.index >= first and r.index in self.truth
                and "Fx_FL" in self.truth[r.index]]
        if not rows:
            return {}
        truth = self.truth
        out = {"nrms_percent": {}, "max": {}}
        for label in ("Fx", "Fy", "Fz"):
            out["nrms_percent"][label] = {}
            out["max"][label] = {}
            for w in WHEELS:
                act = np.array([truth[r.index][f"{label}_{w}"] for r in rows])
                est = np.array([r.values[f"{label}_{w}"] if r.values[f"{label}_{w}_Valid"] else math.nan
                                for r in rows])
                out["nrms_percent"][label][w] = nrms_percent(act, est)
                out["max"][label][w] = float(np.max(np.abs(act)))
        u = np.array([truth[r.index]["TrueVx"] for r in rows])
        for key, sig in (("Vx", "Vx"), ("Vx_baseline", "VxBaseline")):
            est = np.array([r.values[sig] if r.values[f"{sig}_Valid"] else math.nan for r in rows])
            out["nrms_percent"][key] = nrms_percent(u, est)
        out["max"]["Vx"] = float(np.max(np.abs(u)))
        mass = np.array([truth[r.index]["TrueMass"] for r in rows])
        m_est = np.array([r.values["Mass"] for r in rows])
        err = np.abs(m_est - mass) / mass * 100
        out["mass_error_percent"] = float(err[-1])
        bad = np.nonzero(~(err < 2.0))[0]
        t = np.array([r.index * 0.01 for r in rows])
        out["mass_converge_s"] = float(t[bad[-1] + 1]) if len(bad) and bad[-1] + 1 < len(t) else \
            (0.0 if not len(bad) else math.inf)
        ages = np.array([r.age_s for r in rows]) * 1000
        out["timing"] = {"sample_age_ms": {"p50": float(np.percentile(ages, 50)),
                                           "p99": float(np.percentile(ages, 99)),
                                           "max": float(ages.max())},
                         "crc_failures": self.crc_failures,
                         "samples_scored": len(rows)}
        return out


def _nonfinite(values: dict) -> int:
    """Non-finite decoded values, plus each such value whose validity bit says valid. With the DBC's
    integer signals a decode cannot yield NaN/inf, so this guards the decode chain (and a DBC with
    float signals) rather than the daemon, which can only send integers."""
    n = 0
    for key, v in values.items():
        if not math.isfinite(v):
            n += 1
            if values.get(f"{key}_Valid", 0) == 1:
                n += 1
    return n


# -- fault scoring (sim-ecu hil --faults) -------------------------------------------------------
#
# All times are arrival times at the recorder (one clock for plant and vehcan frames). A fault's
# start is the arrival of the truth frames of its first affected sample (they go out right after
# that sample's sensor frames and are never faulted, so they mark the time even when the sensor
# frame is dropped); its end is the same for the first sample after it (the first good frame).
#
# detected_ms   start -> the first VehcanStatus frame showing the fault: In_<target>_Ok = 0 for a
#               message fault, every In_*_Ok = 0 for silence, RxJunk = 1 for junk; searched up to
#               DETECT_GRACE_S after the fault's end; null if none.
# outputs_flagged  every validity bit that vehcan.degradation says the fault invalidates
#               (TABLE[target].invalid; all outputs for silence; none for junk) is 0 in every
#               estimate frame that arrives after the detecting status frame and before the end.
#               False if the fault was not detected before its end (no window to check).
#               Diagnostics: ``unflagged`` names the bits left at 1, ``unflagged_ms`` gives the
#               first and last such frame (ms after the start).
# outputs_kept  every bit of the 'kept' outputs that was 1 just before the start (the last frame of
#               its message before it) is 1 in every estimate frame from start to end. Report only.
# recovered_ms  end -> the first status frame with every In_*_Ok = 1, RxJunk = 0 and every
#               Mod_*_Ok that was 1 before the fault 1 again, at which every validity bit that was
#               1 before the fault is 1 again in the latest estimate frames; searched until the
#               next fault starts (or the recording ends); null if never.

DETECT_GRACE_S = 0.1
_INPUTS = tuple(TABLE)


def _degradation(f, groups: tuple[str, ...]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(bits the fault must clear, bits that should keep working) for fault ``f`` on a message
    that feeds vehcan's input ``groups``."""
    if f.kind == "silence":
        return BUS_CONDITIONS["silence"][1], ()
    if f.kind == "junk":
        invalid = BUS_CONDITIONS["junk frames"][1]
        return invalid, tuple(o for o in OUTPUTS if o not in invalid)
    invalid = tuple(o for o in OUTPUTS if any(o in TABLE[g].invalid for g in groups))
    return invalid, tuple(o for o in OUTPUTS if o not in invalid)


def _shows(f, status: dict, groups: tuple[str, ...]) -> bool:
    if f.kind == "junk":
        return status.get("RxJunk") == 1
    if f.kind == "silence":
        return all(status.get(f"In_{m}_Ok") == 0 for m in _INPUTS)
    return all(status.get(f"In_{g}_Ok") == 0 for g in groups)


def _healthy(status: dict, mods_before: dict) -> bool:
    return (all(status.get(f"In_{m}_Ok") == 1 for m in _INPUTS) and status.get("RxJunk", 0) == 0
            and all(status.get(k) == 1 for k, v in mods_before.items() if v == 1))


def _wall_time(truth_time: dict, k: int, period_s: float = 0.01) -> float:
    """Arrival time of sample k's truth frames; a sample not recorded is placed by the nearest
    recorded one and the 10 ms period."""
    if k in truth_time:
        return truth_time[k]
    j = min(truth_time, key=lambda i: abs(i - k))
    return truth_time[j] + (k - j) * period_s


def _ms(dt_s: float) -> float:
    return round(dt_s * 1000.0, 1)


def fault_scores(faults, output_log: list[tuple[float, str, dict]], truth_time: dict,
                 groups_of: dict[str, tuple[str, ...]] | None = None) -> list[dict]:
    """One dict per fault (definitions above). ``output_log``: vehcan's frames in arrival order as
    (arrival s, message name, decoded values); ``truth_time``: sample index -> arrival s;
    ``groups_of``: on a car's bus, its message -> the vehcan input groups it feeds (a message
    fault shows as all of them lost; its invalid bits are theirs together)."""
    if not truth_time:
        return []
    starts = [_wall_time(truth_time, f.first_sample) for f in faults]
    ends = [_wall_time(truth_time, f.end_sample) for f in faults]
    out = []
    for i, f in enumerate(faults):
        t0, t1 = starts[i], ends[i]
        t_next = starts[i + 1] if i + 1 < len(faults) else math.inf
        groups = (groups_of or {}).get(f.target, (f.target,))
        invalid, kept = _degradation(f, groups)
        bits_before: dict[str, float] = {}
        mods_before: dict[str, float] = {}
        t_detect = None
        unflagged: set[str] = set()
        not_kept: set[str] = set()
        latest: dict[str, float] = {}
        t_recovered = None
        unflagged_at: tuple[float, float] | None = None
        for ts, name, values in output_log:
            is_status = name == "VehcanStatus"
            if ts < t0:
                if is_status:
                    mods_before = {k: v for k, v in values.items() if k.startswith("Mod_")}
                else:
                    bits_before.update({k: v for k, v in values.items() if k.endswith("_Valid")})
                continue
            if ts >= t_next:
                break
            if not is_status:
                latest.update(values)
            if ts <= t1 + DETECT_GRACE_S and t_detect is None and is_status and _shows(f, values, groups):
                t_detect = ts
            if not is_status and ts < t1:
                if t_detect is not None and ts > t_detect:
                    left = [b for b in invalid if values.get(b, 0) == 1]
                    if left:
                        unflagged.update(left)
                        unflagged_at = (unflagged_at or (ts, ts))[0], ts
                not_kept.update(b for b in kept if bits_before.get(b) == 1 and values.get(b, 1) == 0)
            if (is_status and ts >= t1 and t_recovered is None and _healthy(values, mods_before)
                    and all(latest.get(b) == 1 for b, v in bits_before.items() if v == 1)):
                t_recovered = ts
        out.append({"name": f.name, "kind": f.kind, "target": f.target,
                    "start_s": f.start_s, "end_s": f.end_s,
                    "detected_ms": None if t_detect is None else _ms(t_detect - t0),
                    "recovered_ms": None if t_recovered is None else _ms(t_recovered - t1),
                    "outputs_flagged": t_detect is not None and t_detect < t1 and not unflagged,
                    "outputs_kept": not not_kept,
                    "unflagged": sorted(unflagged),
                    "unflagged_ms": None if unflagged_at is None else [_ms(t - t0) for t in unflagged_at],
                    "not_kept": sorted(not_kept)})
    return out
