"""Car profiles: one production car as one vehcan configuration.

A profile is a configuration file (`vehcan.config`) that describes a real car completely: its
spec sheet (``[vehicle]``, from public figures, each with its source in the file), its drivetrain
(``[drivetrain]``), its sensor set (``[sensors] absent``) and its bus: the DBC from opendbc's
catalogue (``[inputs] dbc = "opendbc:NAME"``) with the signal map of every input and each
message's end-to-end protection. A ``[car]`` table names and describes it::

    [car]
    title = "Volkswagen e-Golf (VII, 2014-2016)"
    summary = "front-wheel drive, one motor through a single-speed reduction, ..."
    sources = ["km77.com: ...", "..."]

The profiles shipped with vehcan live in ``vehcan/data/cars`` and are named by their file's stem
(``vehcan cars`` lists them; ``vehcan run --car vw_egolf``). A user's own profile is any such
file, given by its path (``--car ./my_car.toml``): ``vehcan check-config --car FILE`` checks it.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .config import ConfigError

PROFILE_DIR = Path(__file__).resolve().parent / "data" / "cars"
_CAR_KEYS = {"title": str, "summary": str, "sources": list, "notes": str}


def shipped() -> dict[str, Path]:
    """The profiles shipped with vehcan: name -> file."""
    return {p.stem: p for p in sorted(PROFILE_DIR.glob("*.toml"))}


def resolve(car: str) -> Path:
    """A shipped profile's name, or the path of a profile file: the file. ConfigError naming
    the shipped ones when it is neither."""
    known = shipped()
    if car in known:
        return known[car]
    path = Path(car)
    if path.suffix == ".toml" or "/" in car or path.exists():
        if not path.is_file():
            raise ConfigError(f"car profile {car}: no such file")
        return path
    raise ConfigError(f"no car profile {car!r}: the shipped ones are {', '.join(known) or 'none'} "
                      "(vehcan cars), or give a profile file's path")


def check_car_table(table: dict, path: Path) -> None:
    """A configuration's [car] table: title and summary strings, sources a list of strings."""
    for key, value in table.items():
        kind = _CAR_KEYS.get(key)
        if kind is None:
            raise ConfigError(f"{path}: [car] unknown key {key!r} "
                              f"(allowed: {', '.join(sorted(_CAR_KEYS))})")
        if not isinstance(value, kind) or (kind is list and not all(isinstance(v, str) for v in value)):
            raise ConfigError(f"{path}: [car] {key} must be "
                              + ("a list of strings" if kind is list else "a string"))
    if "title" not in table:
        raise ConfigError(f"{path}: [car] title is missing (the car's make, model and years)")


@dataclass(frozen=True)
class CarInfo:
    name: str
    path: Path
    title: str
    summary: str
    dbc: str
    drivetrain: str
    absent: tuple[str, ...]


def info(path: Path) -> CarInfo:
    """The profile's description, read (and checked) as `vehcan run` reads it."""
    from .config import load_config

    config = load_config(path)
    import tomllib

    raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    car = raw.get("car", {})
    d = config.drivetrain_config
    layout = d.kind if d.kind == "in_wheel" else f"{d.kind}, gear {d.gear_ratio:g}, " \
                                                 f"{d.brake_pressures} brake pressure"
    return CarInfo(name=Path(path).stem, path=Path(path), title=car.get("title", Path(path).stem),
                   summary=car.get("summary", ""), dbc=str(config.inputs.get("dbc", "vehcan")),
                   drivetrain=layout, absent=tuple(sorted(config.absent_inputs)))


def listing() -> str:
    """``vehcan cars``: one block per shipped profile."""
    lines = []
    for name, path in shipped().items():
        try:
            c = info(path)
        except ConfigError as exc:            # a broken install: say so, list the rest
            lines.append(f"{name}: cannot be read ({exc})")
            continue
        lines.append(f"{name}: {c.title}")
        lines.append(f"    bus {c.dbc}; {c.drivetrain}; no {', '.join(c.absent) or '-'}")
        if c.summary:
            lines.append(f"    {c.summary}")
    lines.append("(vehcan run --car NAME; a profile of your own: --car FILE.toml, checked by "
                 "vehcan check-config --car FILE.toml)")
    return "\n".join(lines)
