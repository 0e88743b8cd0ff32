"""Manoeuvres: loaded from ``data/manoeuvres.toml`` into frozen definitions the kernel can run."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._toml import load_toml
from .errors import ManoeuvreError

DEFAULT_FILE = Path(__file__).resolve().parent / "data" / "manoeuvres.toml"

#: The paper's three validation manoeuvres (Rawash et al. 2018, section 3).
PAPER_MANOEUVRES = ("slalom-dry", "slalom-wet", "dlc-dry")

STEER_SINE = 0
STEER_RAMP = 1
_KINDS = {"sine": STEER_SINE, "ramp": STEER_RAMP}
_KEYS = {"description", "duration", "mu", "payload_kg", "speed", "steer",
         "drive_front_share", "brake_front_share"}


@dataclass(frozen=True, kw_only=True)
class Manoeuvre:
    name: str
    description: str
    duration: float                  # s
    mu: float                        # road friction
    payload_kg: float                # kg added at the sprung CG
    speed_table: np.ndarray          # (n, 2) [t s, v m/s], increasing t
    steer_table: np.ndarray          # (k, 5) [kind, t0 s, t1 s, amplitude rad (steering wheel), freq Hz]
    drive_front_share: float = 0.5   # share of drive torque on the front axle
    brake_front_share: float = 0.6   # share of brake torque on the front axle

    def mirrored(self) -> "Manoeuvre":
        """The same manoeuvre with every steering input negated (a left/right mirror image)."""
        table = self.steer_table.copy()
        table[:, 3] *= -1.0
        return Manoeuvre(name=self.name + "-mirrored", description="mirror of " + self.name,
                         duration=self.duration, mu=self.mu, payload_kg=self.payload_kg,
                         speed_table=self.speed_table, steer_table=table,
                         drive_front_share=self.drive_front_share,
                         brake_front_share=self.brake_front_share)


def _parse(name: str, raw: dict, source: Path) -> Manoeuvre:
    where = f"{source}: [{name}]"
    unknown = set(raw) - _KEYS
    if unknown:
        raise ManoeuvreError(f"{where} unknown key(s) {', '.join(sorted(unknown))} "
                             f"(allowed: {', '.join(sorted(_KEYS))})")
    try:
        duration = float(raw["duration"])
        speed = np.array(raw["speed"], dtype=float)
    except KeyError as exc:
        raise ManoeuvreError(f"{where} is missing {exc.args[0]!r}") from None
    if speed.ndim != 2 or speed.shape[1] != 2 or len(speed) < 2:
        raise ManoeuvreError(f"{where} speed must be a list of at least two [t, v] pairs")
    if np.any(np.diff(speed[:, 0]) <= 0) or speed[0, 0] != 0.0:
        raise ManoeuvreError(f"{where} speed breakpoints must start at t = 0 and increase")
    if not (0 < duration <= 600):
        raise ManoeuvreError(f"{where} duration must be in (0, 600] s")
    rows = []
    for seg in raw.get("steer", []):
        kind = seg.get("kind")
        if kind not in _KINDS:
            raise ManoeuvreError(f"{where} steer kind {kind!r} (allowed: {', '.join(_KINDS)})")
        t0, t1 = float(seg["t0"]), float(seg["t1"])
        if t1 <= t0:
            raise ManoeuvreError(f"{where} steer segment needs t1 > t0")
        rows.append([_KINDS[kind], t0, t1, math.radians(float(seg["amplitude_deg"])),
                     float(seg.get("freq_hz", 0.0))])
    steer = np.array(rows, dtype=float).reshape(-1, 5)
    mu = float(raw.get("mu", 1.0))
    payload = float(raw.get("payload_kg", 0.0))
    return Manoeuvre(name=name, description=str(raw.get("description", "")), duration=duration,
                     mu=mu, payload_kg=payload, speed_table=speed, steer_table=steer,
                     drive_front_share=float(raw.get("drive_front_share", 0.5)),
                     brake_front_share=float(raw.get("brake_front_share", 0.6)))


def load_manoeuvres(path: Path | str = DEFAULT_FILE) -> dict[str, Manoeuvre]:
    path = Path(path)
    raw = load_toml(path)
    return {name: _parse(name, table, path) for name, table in raw.items()}


def get_manoeuvre(name: str, path: Path | str = DEFAULT_FILE) -> Manoeuvre:
    table = load_manoeuvres(path)
    if name not in table:
        raise ManoeuvreError(f"unknown manoeuvre {name!r}; valid: {', '.join(table)}")
    return table[name]
