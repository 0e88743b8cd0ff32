"""A case: scenario -> plant + sensors (`run_scenario`) -> vehcan's `Strategy` (directly, or through
the DBC codec, a fault schedule (`sim_ecu.faults`: lost, corrupted or lying frames) and vehcan's
ingest) -> scores and flags. `run_case` is a pure function of the
`Case` (scenario, seed, bus flag, config text, code version), which is small and picklable, so
Dask can run it on any worker; it never raises: an error is part of the row.
"""
from __future__ import annotations

import dataclasses
import functools
import os
import socket
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..simulate import SimResult
from ..validate import Trace, sensor_samples
from . import vocabulary
from .coverage import Collector, Published
from .keys import case_id, code_version, text_hash
from .sampling import points
from .scoring import case_row
from .spec import CampaignSpec

SAMPLE_S = 0.01


@dataclass(frozen=True, kw_only=True)
class Case:
    case_id: str
    label: str                                   # the SPEC family entry it came from
    family: str
    params: tuple[tuple[str, float | str], ...]  # what the SPEC set (the family's build arguments)
    scenario: object                             # vocabulary Scenario (frozen, picklable)
    seed: int                                    # sensor-noise seed
    bus: bool
    config_text: str | None                      # the estimator config's TOML; None = vehcan's own
    code_version: str
    faults: str = ""                             # `sim_ecu.faults` schedule on the bus ("" = none)

    def describe(self) -> dict[str, float | str]:
        return dict(self.scenario.describe())

    def manifest(self) -> dict:
        """What rebuilds this case (stored beside its result)."""
        return {"case_id": self.case_id, "label": self.label, "family": self.family,
                "params": dict(self.params), "seed": self.seed, "bus": self.bus,
                "config_text": self.config_text, "code_version": self.code_version,
                "faults": self.faults}


def build_case(*, label: str, family: str, params: dict, seed: int, bus: bool,
               config_text: str | None, code: str | None = None, faults: str = "") -> Case:
    """A case; a fault schedule puts it on the bus (its faults are frames)."""
    scenario = vocabulary.FAMILIES[family].build(**params)
    code = code or code_version()
    bus = bus or bool(faults)
    values = dict(scenario.describe()) | ({"faults": faults} if faults else {})
    cid = case_id(family, values, seed, bus, text_hash(config_text), code)
    return Case(case_id=cid, label=label, family=family, params=tuple(params.items()),
                scenario=scenario, seed=seed, bus=bus, config_text=config_text, code_version=code,
                faults=faults)


def case_from_manifest(doc: dict, *, code: str | None = None) -> Case:
    return build_case(label=doc["label"], family=doc["family"], params=doc["params"],
                      seed=doc["seed"], bus=doc["bus"], config_text=doc["config_text"], code=code,
                      faults=doc.get("faults", ""))


def make_cases(spec: CampaignSpec) -> list[Case]:
    """Every case of the SPEC, in its order: family by family, point by point, seed by seed."""
    config_text = spec.config_path.read_text() if spec.config_path else None
    code = code_version()
    return [build_case(label=f.label, family=f.family, params=p, seed=seed, bus=spec.bus,
                       config_text=config_text, code=code, faults=f.faults)
            for f in spec.families for p in points(f, spec.sample_seed) for seed in f.seeds]


# --------------------------------------------------------------------------------------------
# The estimator over one run
# --------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=8)
def _config(text: str | None):
    """The estimator config from its TOML text (parsed once per process and text)."""
    from vehcan.config import load_config

    if text is None:
        return load_config()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "estimator.toml"
        path.write_text(text)
        return load_config(path)


@functools.lru_cache(maxsize=1)
def _codec():
    from vehcan.can.codec import Codec

    return Codec()


def _bus_samples(result: SimResult, faults: str = "", seed: int = 0):
    """The run's sensor readings as frames on the bus (the sim-ECU's encoding: DBC scaling, range
    clipping, alive counter, CRC), through the fault schedule ``faults`` if one is given, decoded
    by vehcan's ingest, with their sample index."""
    from vehcan.can.ingest import Ingest

    from ..ecu import sample_frames
    from ..faults import FaultInjector, parse_spec

    codec = _codec()
    ingest = Ingest(codec)
    injector = FaultInjector.from_codec(parse_spec(faults), codec, seed=seed) if faults else None
    for k in range(result.n):
        frames = sample_frames(result, k, codec, truth=False)
        if injector is not None:
            frames = [(f.frame_id, f.data) for f in injector.apply(k, frames) if not f.is_error]
        for frame_id, data in frames:
            for sample in ingest.feed(frame_id, data, k * SAMPLE_S):
                yield round(sample.t / SAMPLE_S), sample


def estimate(result: SimResult, config=None, *, bus: bool = False, faults: str = "",
             seed: int = 0, persisted: dict | None = None
             ) -> tuple[Trace, dict[str, np.ndarray], dict[str, Published]]:
    """The strategy's outputs over the run (as `sim_ecu.validate.run_strategy`: same samples, same
    dt, so the same numbers when ``bus`` is False), their validity flags, and the quantities it
    publishes a 1-sigma of (`coverage.Published` by name: Fy, mass, slip, ...; apart from the
    Trace, which `sim-ecu validate` shares). The flags carry ``mass_converged`` beside the validity
    of each output. ``faults``: a `sim_ecu.faults` schedule on the bus (with ``bus``; ``seed``
    seeds its random frames); ``persisted``: a dict that receives what the daemon would save of
    the mass (`Strategy.learned_state`) just before the first fault ("before") and at the end
    ("after")."""
    from vehcan.estimators.strategy import Strategy

    strategy = Strategy(config)
    n = result.n
    published = Collector(n)
    out = {k: np.full((n, 4), np.nan) for k in ("fx", "fy", "fz", "slip")}
    out.update({k: np.full(n, np.nan) for k in ("mass", "vx", "vx_baseline", "roll", "pitch")})
    valid = {k: np.zeros((n, 4), bool) for k in ("fx", "fy", "fz", "slip")}
    valid.update({k: np.zeros(n, bool) for k in ("mass", "vx", "vx_baseline", "mass_converged")})
    t = result.columns["t"]
    stream = _bus_samples(result, faults, seed) if bus else enumerate(sensor_samples(result))
    first_fault = _first_fault_sample(faults)
    last = None
    for k, sample in stream:
        if not 0 <= k < n:
            continue
        if persisted is not None and k >= first_fault and "before" not in persisted:
            persisted["before"] = strategy.learned_state()
        if bus:
            dt = SAMPLE_S if last is None else sample.t - last
            last = sample.t
        else:
            dt = float(t[k] - t[k - 1]) if k else SAMPLE_S
        e = strategy.step(sample, dt)
        out["fx"][k], out["fy"][k], out["fz"][k], out["slip"][k] = e.fx, e.fy, e.fz, e.slip
        out["mass"][k], out["vx"][k], out["vx_baseline"][k] = e.mass, e.vx, e.vx_baseline
        out["roll"][k], out["pitch"][k] = e.roll, e.pitch
        valid["fx"][k], valid["fy"][k], valid["fz"][k] = e.fx_valid, e.fy_valid, e.fz_valid
        valid["slip"][k] = e.slip_valid
        valid["mass"][k], valid["vx"][k] = e.mass_valid, e.vx_valid
        valid["mass_converged"][k] = e.mass_converged
        valid["vx_baseline"][k] = e.vx_baseline_valid
        published.add(k, e)
    if persisted is not None:
        persisted["after"] = strategy.learned_state()
        persisted.setdefault("before", persisted["after"])
    return Trace(t=t, **out), valid, published.result()


def _first_fault_sample(faults: str) -> int:
    """The sample the schedule ``faults`` starts at (no faults: never)."""
    from ..faults import parse_spec

    return min((f.first_sample for f in parse_spec(faults)), default=1 << 62) if faults else 1 << 62


def execute(case: Case, persisted: dict | None = None
            ) -> tuple[SimResult, Trace, dict[str, np.ndarray], dict[str, Published]]:
    """Run one case and keep everything (for its figures); ``persisted`` as in `estimate`."""
    result = vocabulary.run_scenario(case.scenario, seed=case.seed)
    trace, valid, published = estimate(result, _config(case.config_text), bus=case.bus,
                                       faults=case.faults, seed=case.seed, persisted=persisted)
    return result, trace, valid, published


def persisted_row(persisted: dict) -> dict[str, float]:
    """The persisted mass before the first fault and at the end, and how far it moved in units of
    its 1-sigma before (the adversarial bar: < 2)."""
    before, after = persisted["before"], persisted["after"]
    return {"persist_mass_before": float(before["mass"]), "persist_std_before": float(before["std"]),
            "persist_mass_after": float(after["mass"]), "persist_std_after": float(after["std"]),
            "persist_shift_sigma": abs(float(after["mass"]) - float(before["mass"])) / float(before["std"])}


def one_line(exc: BaseException) -> str:
    """An exception as one line: its type, message and where it was raised."""
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
    text = " ".join(str(exc).split()) or "-"
    return f"{type(exc).__name__}: {text}{where}"[:500]


def warm_up() -> None:
    """Load numba's caches of the plant and the estimator's kernels in this process (a few
    seconds on a worker's first case otherwise): a 0.3 s run through both, and the DBC codec."""
    from vehcan.filters import jit

    from ..manoeuvres import get_manoeuvre
    from ..simulate import simulate

    jit.use_compiled()
    m = get_manoeuvre("dlc-dry")
    result = simulate(dataclasses.replace(m, duration=0.3), seed=0)
    estimate(result, _config(None))
    estimate(result, _config(None), bus=True)


def run_case(case: Case) -> dict:
    """The case's row: its parameters, scores, flags, 1-sigma coverage, CPU seconds, and an error
    text ("" if it scored). Never raises."""
    from vehcan.filters import jit

    jit.use_compiled()        # bit-identical to the Python kernels (vehcan/filters/jit.py), faster
    wall0, cpu0 = time.perf_counter(), time.thread_time()
    row: dict = {"case_id": case.case_id, "error": ""}
    try:
        worker_code = code_version()
        if worker_code != case.code_version:
            raise RuntimeError(f"this worker runs code {worker_code}, the campaign {case.code_version}: "
                               "install the same vehcan on every worker")
        persisted: dict = {}
        result, trace, valid, published = execute(case, persisted)
        row.update(case_row(result, trace, valid, published))
        if case.faults:
            row["faults"] = case.faults
            row.update(persisted_row(persisted))
    except Exception as exc:    # noqa: BLE001 - a case's failure is data, never fatal
        row["error"] = one_line(exc)
    row["cpu_s"] = time.thread_time() - cpu0
    row["wall_s"] = time.perf_counter() - wall0
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    for key, value in list(row.items()):
        if isinstance(value, (np.floating, np.bool_)):
            row[key] = value.item()
    return row
