"""The campaign SPEC (TOML), parsed strictly into a frozen model. Every error is one line naming the
file and the key; the CLI exits 2 on it (a usage error).

    name = "robustness"          # optional, default the file's stem
    sample_seed = 12             # seed of the Latin hypercubes (default 0)
    seeds = 2                    # noise seeds per case, default for every family: a count n
                                 # (seeds 0 .. n-1) or a list of seeds (default [0])
    bus = false                  # through the DBC codec (quantisation, E2E) and vehcan's ingest
    config = "../config/x.toml"  # the estimator's vehicle config, relative to this file
                                 # (default: vehcan's own); the same for every case

    [common]                     # optional: added to every family that samples `ranges`
    ranges = { mu = [0.3, 1.0] } # (a family's own key wins, a family without the parameter is
    fixed = { noise_scale = 2 }  # left out; fixed points and grids take no `ranges`; `fixed` goes
                                 # to every family that has the parameter)

    [[family]]                   # one or more
    name = "slalom"              # a family of the scenario vocabulary (`sim-ecu campaign --families`)
    label = "slalom-low-mu"      # optional, unique; default the name. Summary rows are per label
    cases = 24                   # parameter points of the Latin hypercube (with `ranges`)
    seeds = [0, 1]               # optional, overrides the top-level seeds
    ranges = { mu = [0.3, 1.0], noise_var_scale = { lo = 0.3, hi = 10, scale = "log" } }
    levels = { mu = [0.3, 0.6, 1.0] }    # a full grid instead of `ranges` (no `cases`)
    fixed = { speed_kmh = 55 }           # every other parameter takes the family's default
    faults = "random:ImuAccel@6+2"       # a `sim_ecu.faults` schedule on the bus (lost, corrupted
                                         # or lying frames); the family runs on the bus

A family gives cases x len(seeds) runs; a family without ranges or levels is one parameter point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._toml import load_toml
from ..errors import ParameterError
from . import vocabulary
from .errors import SpecError

_TOP_KEYS = ("name", "sample_seed", "seeds", "bus", "config", "common", "family")
_COMMON_KEYS = ("ranges", "fixed")
_FAMILY_KEYS = ("name", "label", "cases", "seeds", "ranges", "levels", "fixed", "faults")
_RANGE_KEYS = ("lo", "hi", "scale")
MAX_RUNS = 100_000


@dataclass(frozen=True, kw_only=True)
class Range:
    lo: float
    hi: float
    log: bool = False       # sample uniformly in log(value) (a factor's range, e.g. noise x0.3-x10)


@dataclass(frozen=True, kw_only=True)
class FamilySpec:
    family: str                                         # name in the vocabulary's FAMILIES
    label: str                                          # unique in the campaign
    cases: int                                          # parameter points
    seeds: tuple[int, ...]                              # noise seeds, each point runs with each
    ranges: tuple[tuple[str, Range], ...] = ()          # Latin hypercube
    levels: tuple[tuple[str, tuple[float | str, ...]], ...] = ()   # grid
    fixed: tuple[tuple[str, float | str], ...] = ()
    faults: str = ""                                    # `sim_ecu.faults` schedule, canonical text

    @property
    def runs(self) -> int:
        return self.cases * len(self.seeds)


@dataclass(frozen=True, kw_only=True)
class CampaignSpec:
    path: Path
    name: str
    sample_seed: int
    bus: bool
    config_path: Path | None
    families: tuple[FamilySpec, ...]

    @property
    def runs(self) -> int:
        return sum(f.runs for f in self.families)


MAX_SEED = 2**63 - 1     # a seed is a column of results.parquet: a signed 64-bit integer


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _int(where: str, value: Any, *, lo: int, hi: int, what: str = "") -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise SpecError(f"{where}: expected an integer, not {_shown(value)}")
    if value < lo:
        raise SpecError(f"{where}: must be >= {lo}, not {_shown(value)}")
    if value > hi:
        raise SpecError(f"{where}: must be <= {hi}{what}, not {_shown(value)}")
    return value


def _number(where: str, value: Any) -> float:
    try:
        ok = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
    except OverflowError:          # an integer beyond any float
        ok = False
    if not ok:
        raise SpecError(f"{where}: expected a finite number, not {_shown(value)}")
    return float(value)


def _seed(where: str, value: Any) -> int:
    return _int(where, value, lo=0, hi=MAX_SEED, what=" (a seed is a 64-bit signed integer)")


def _seeds(where: str, value: Any) -> tuple[int, ...]:
    if isinstance(value, list):
        if not value:
            raise SpecError(f"{where}: the list of seeds is empty")
        seeds = tuple(_seed(f"{where}[{i}]", s) for i, s in enumerate(value))
        if len(set(seeds)) != len(seeds):
            raise SpecError(f"{where}: a seed appears twice")
        return seeds
    return tuple(range(_int(where, value, lo=1, hi=MAX_RUNS, what=" (a count of seeds)")))


def _table(where: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise SpecError(f"{where}: expected a table, not {value!r}")
    return value


def _check_keys(where: str, table: dict, allowed: tuple[str, ...]) -> None:
    for key in table:
        if key not in allowed:
            raise SpecError(f"{where}: unknown key {key!r} (allowed: {', '.join(allowed)})")


def _param(where: str, family, key: str):
    if key not in family.params:
        valid = ", ".join(family.params) or "none"
        raise SpecError(f"{where}: family {family.name} has no parameter {key!r} (valid: {valid})")
    return family.params[key]


def _value(where: str, param, value: Any) -> float | str:
    """A value for ``param``: its type, inside its bounds."""
    if isinstance(param.default, str):
        if not isinstance(value, str):
            raise SpecError(f"{where}: expected a string, not {value!r}")
        return value
    v = _number(where, value)
    if (param.lo is not None and v < param.lo) or (param.hi is not None and v > param.hi):
        raise SpecError(f"{where}: {v:g} is outside the parameter's range [{param.lo}, {param.hi}] "
                        f"{param.unit}")
    return v


def _range(where: str, param, value: Any) -> Range:
    if isinstance(param.default, str):
        raise SpecError(f"{where}: a text parameter has no range; give its values in `levels`")
    log = False
    if isinstance(value, dict):
        _check_keys(where, value, _RANGE_KEYS)
        if "lo" not in value or "hi" not in value:
            raise SpecError(f"{where}: a range table needs lo and hi")
        scale = value.get("scale", "linear")
        if scale not in ("linear", "log"):
            raise SpecError(f"{where}.scale: expected 'linear' or 'log', not {scale!r}")
        log = scale == "log"
        lo, hi = value["lo"], value["hi"]
    elif isinstance(value, list) and len(value) == 2:
        lo, hi = value
    else:
        raise SpecError(f"{where}: expected [lo, hi] or {{ lo = ..., hi = ..., scale = ... }}, "
                        f"not {value!r}")
    lo, hi = _value(f"{where} lo", param, lo), _value(f"{where} hi", param, hi)
    if not lo < hi:
        raise SpecError(f"{where}: needs lo < hi, not [{lo:g}, {hi:g}]")
    if log and lo <= 0:
        raise SpecError(f"{where}: a log range needs lo > 0, not {lo:g}")
    return Range(lo=lo, hi=hi, log=log)


def _levels(where: str, param, value: Any) -> tuple[float | str, ...]:
    if not isinstance(value, list) or not value:
        raise SpecError(f"{where}: expected a non-empty list of values, not {value!r}")
    levels = tuple(_value(f"{where}[{i}]", param, v) for i, v in enumerate(value))
    if len(set(levels)) != len(levels):
        raise SpecError(f"{where}: a value appears twice")
    return levels


def _with_common(where: str, raw: dict, common: dict) -> dict:
    """The family's table with the campaign's [common] ranges (for a family that samples ranges)
    and fixed values merged in; the family's own keys win, and a key the family does not have is
    left out for it (`parse_spec` checks that some family has it)."""
    own = {k: v for part in ("ranges", "levels", "fixed")
           for k, v in _table(f"{where}.{part}", raw.get(part, {})).items()}
    family = vocabulary.FAMILIES.get(raw.get("name"))
    params = family.params if family is not None else {}
    out = dict(raw)
    if "ranges" in raw:
        extra = {k: v for k, v in common.get("ranges", {}).items()
                 if k not in own and (k in params or family is None)}
        out["ranges"] = {**raw["ranges"], **extra}
    extra = {k: v for k, v in common.get("fixed", {}).items() if k not in own
             and k not in out.get("ranges", {}) and (k in params or family is None)}
    if extra:
        out["fixed"] = {**raw.get("fixed", {}), **extra}
    return out


def _family(where: str, raw: Any, default_seeds: tuple[int, ...],
            common: dict | None = None) -> FamilySpec:
    raw = _table(where, raw)
    _check_keys(where, raw, _FAMILY_KEYS)
    if common:
        raw = _with_common(where, raw, common)
    if "name" not in raw:
        raise SpecError(f"{where}: missing key 'name' (a family: {', '.join(vocabulary.FAMILIES)})")
    name = raw["name"]
    if name not in vocabulary.FAMILIES:
        raise SpecError(f"{where}.name: unknown family {name!r} "
                        f"(valid: {', '.join(vocabulary.FAMILIES)})")
    family = vocabulary.FAMILIES[name]
    where = f"{where} ({name})"
    label = raw.get("label", name)
    if not isinstance(label, str) or not label or any(c in label for c in "/\\\n"):
        raise SpecError(f"{where}.label: expected a non-empty name without slashes, not {label!r}")
    ranges = {k: _range(f"{where}.ranges.{k}", _param(f"{where}.ranges", family, k), v)
              for k, v in _table(f"{where}.ranges", raw.get("ranges", {})).items()}
    levels = {k: _levels(f"{where}.levels.{k}", _param(f"{where}.levels", family, k), v)
              for k, v in _table(f"{where}.levels", raw.get("levels", {})).items()}
    fixed = {k: _value(f"{where}.fixed.{k}", _param(f"{where}.fixed", family, k), v)
             for k, v in _table(f"{where}.fixed", raw.get("fixed", {})).items()}
    if ranges and levels:
        raise SpecError(f"{where}: give `ranges` (Latin hypercube) or `levels` (grid), not both")
    for key in fixed:
        if key in ranges or key in levels:
            raise SpecError(f"{where}.fixed.{key}: also sampled in "
                            f"{'ranges' if key in ranges else 'levels'}")
    if ranges:
        if "cases" not in raw:
            raise SpecError(f"{where}: missing key 'cases' (the Latin hypercube's points)")
        cases = _int(f"{where}.cases", raw["cases"], lo=1, hi=MAX_RUNS)
    else:
        cases = math.prod(len(v) for v in levels.values())
        if "cases" in raw:
            raise SpecError(f"{where}.cases: only with `ranges`; a grid has the product of its "
                            f"levels ({cases}) and a fixed point one")
    seeds = _seeds(f"{where}.seeds", raw["seeds"]) if "seeds" in raw else default_seeds
    try:    # the family's own checks (a combination it rejects) on one point
        family.build(**fixed, **{k: r.lo for k, r in ranges.items()},
                     **{k: v[0] for k, v in levels.items()})
    except Exception as exc:   # noqa: BLE001 - the vocabulary's own error, shown as one line
        raise SpecError(f"{where}: the family rejects these values: {exc}") from None
    return FamilySpec(family=name, label=label, cases=cases, seeds=seeds,
                      ranges=tuple(ranges.items()), levels=tuple(levels.items()),
                      fixed=tuple(fixed.items()), faults=_faults(f"{where}.faults", raw.get("faults", "")))


def _faults(where: str, value: Any) -> str:
    """A family's fault schedule, checked and in its canonical text ("" = none)."""
    from ..faults import FaultSpecError, parse_spec, spec_text

    if not isinstance(value, str):
        raise SpecError(f"{where}: expected a fault schedule string, not {value!r}")
    if not value.strip():
        return ""
    try:
        return spec_text(parse_spec(value))
    except FaultSpecError as exc:
        raise SpecError(f"{where}: {exc}") from None


def _check_config(where: str, path: Path) -> None:
    """The estimator config loads (vehcan's own checks), or the SPEC is refused: every case
    would fail on it."""
    from vehcan.config import ConfigError, load_config

    try:
        load_config(path)
    except ConfigError as exc:
        raise SpecError(f"{where}: {' '.join(str(exc).split())}") from None


def parse_spec(path: Path | str) -> CampaignSpec:
    path = Path(path)
    try:
        raw = load_toml(path)
    except ParameterError as exc:
        raise SpecError(str(exc)) from None
    where = str(path)
    _check_keys(where, raw, _TOP_KEYS)
    name = raw.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise SpecError(f"{where}: name: expected a non-empty string, not {name!r}")
    sample_seed = _seed(f"{where}: sample_seed", raw.get("sample_seed", 0))
    seeds = _seeds(f"{where}: seeds", raw["seeds"]) if "seeds" in raw else (0,)
    bus = raw.get("bus", False)
    if not isinstance(bus, bool):
        raise SpecError(f"{where}: bus: expected true or false, not {bus!r}")
    config_path = None
    if "config" in raw:
        if not isinstance(raw["config"], str):
            raise SpecError(f"{where}: config: expected a path, not {raw['config']!r}")
        config_path = (path.parent / raw["config"]).resolve()
        if not config_path.is_file():
            raise SpecError(f"{where}: config: no such file {config_path}")
        _check_config(f"{where}: config", config_path)
    families_raw = raw.get("family")
    if not isinstance(families_raw, list) or not families_raw:
        raise SpecError(f"{where}: needs at least one [[family]] table")
    common = _table(f"{where}: common", raw.get("common", {}))
    _check_keys(f"{where}: common", common, _COMMON_KEYS)
    for part in _COMMON_KEYS:
        _table(f"{where}: common.{part}", common.get(part, {}))
    families = tuple(_family(f"{where}: family[{i}]", f, seeds, common)
                     for i, f in enumerate(families_raw))
    for part in _COMMON_KEYS:
        for key in common.get(part, {}):
            if not any(key in vocabulary.FAMILIES[f.family].params for f in families):
                raise SpecError(f"{where}: common.{part}: no family of the campaign has a "
                                f"parameter {key!r}")
    labels = [f.label for f in families]
    for label in labels:
        if labels.count(label) > 1:
            raise SpecError(f"{where}: label {label!r} is used by two families (give each a `label`)")
    spec = CampaignSpec(path=path, name=name, sample_seed=sample_seed, bus=bus,
                        config_path=config_path, families=families)
    if spec.runs > MAX_RUNS:
        raise SpecError(f"{where}: {spec.runs} runs; at most {MAX_RUNS} in one campaign")
    return spec
