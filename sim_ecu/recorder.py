"""Listen to a bus (test bench): keep every frame (optionally as a candump log), and score the
estimates vehcan published against the truth frames of the samples they used."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vehcan.can.codec import Codec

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

    def __post_init__(self) -> None:
        self._last_counter: dict[int, int] = {}
        self._index_of_counter: dict[int, int] = {}
        self._est: dict[str, dict] = {}
        self._truth_parts: dict[str, float] = {}
        self._last_scored = -1
        self._index_of_seq: dict[int, int] = {}
        self._seq_offset: int | None = None

    def on_message(self, msg) -> None:
        self.frames += 1
        if self.log_writer is not None:
            self.log_writer.on_message_received(msg)
        spec, reason = self.codec.check(msg.arbitration_id, bytes(msg.data))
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
        elif name.startswith("Est"):
            self._est[name] = values
        elif name == "VehcanStatus":
            self.last_status = values
            # sent last in each tick: the tick's estimates are complete; SampleCounter names the
            # newest sensor sample they used
            idx = self._truth_index(int(values["SampleCounter"]), int(values["SampleSeq"]))
            if idx is None or idx <= self._last_scored or not all(n in self._est for n in _EST):
                return                  # each sample is scored once, by the first estimate using it
            self._last_scored = idx
            merged = {}
            for n in _EST:
                merged.update(self._est[n])
            age = msg.timestamp - self.truth_time.get(idx, msg.timestamp)
            self.rows.append(_Row(index=idx, age_s=age, values=merged))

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

    def score(self) -> dict:
        """The validate JSON row shape, from the bus; plus timing."""
        rows = [r for r in self.rows if r.index in self.truth and "Fx_FL" in self.truth[r.index]]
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
