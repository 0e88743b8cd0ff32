"""Vehicle and tyre parameters: loaded from the data files, checked, and flattened for the kernel.

Three layers, each frozen:

* :class:`VehicleSpec` — the car's spec sheet as written in ``data/vehicle_midsize.toml``
  (every value with its unit and source; units are checked on load).
* :class:`TyreCoeffs` — Magic Formula coefficients from ``data/tyre_205_60R15.toml`` plus the few
  quantities the transient-slip model derives from them.
* :class:`PlantParams` — what the right-hand side needs for one run: the spec with a payload
  added, road friction, static preloads and the corner geometry. A flat ``NamedTuple`` of floats so
  that numba can compile ``f(x, u, p)`` against it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import NamedTuple, Sequence

from ._toml import load_toml
from .errors import ParameterError

DATA_DIR = Path(__file__).resolve().parent / "data"
DEFAULT_VEHICLE = DATA_DIR / "vehicle_midsize.toml"
DEFAULT_TYRE = DATA_DIR / "tyre_205_60R15.toml"

WHEELS = ("FL", "FR", "RL", "RR")


# --------------------------------------------------------------------------------------------
# Spec sheet
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class VehicleSpec:
    """The vehicle as specified (SI units). Sprung-mass values are about the sprung CG."""

    name: str
    sprung_mass: float              # kg
    unsprung_mass: float            # kg, per corner
    roll_inertia: float             # kg m^2, sprung mass
    pitch_inertia: float            # kg m^2, sprung mass
    yaw_inertia: float              # kg m^2, sprung mass
    cg_to_front_axle: float         # m, sprung CG
    cg_to_rear_axle: float          # m, sprung CG
    cg_height: float                # m, sprung CG above ground
    track_front: float              # m
    track_rear: float               # m
    roll_centre_height_front: float  # m above ground
    roll_centre_height_rear: float   # m above ground
    spring_front: float             # N/m, wheel rate per corner
    spring_rear: float              # N/m
    damper_front: float             # N s/m per corner
    damper_rear: float              # N s/m
    antiroll_front: float           # N m/rad, axle roll stiffness of the bar
    antiroll_rear: float            # N m/rad
    wheel_spin_inertia: float       # kg m^2
    motor_torque_limit: float       # N m per wheel, symmetric
    steering_ratio: float           # steering-wheel angle / road-wheel angle
    drag_area: float                # m^2, Cd*A
    air_density: float              # kg/m^3
    gravity: float                  # m/s^2

    @property
    def wheelbase(self) -> float:
        return self.cg_to_front_axle + self.cg_to_rear_axle


# (toml section, key, expected unit) for every VehicleSpec field but ``name``.
_SPEC_LAYOUT: dict[str, tuple[str, str, str]] = {
    "sprung_mass": ("mass", "sprung", "kg"),
    "unsprung_mass": ("mass", "unsprung", "kg"),
    "roll_inertia": ("mass", "roll_inertia", "kg*m^2"),
    "pitch_inertia": ("mass", "pitch_inertia", "kg*m^2"),
    "yaw_inertia": ("mass", "yaw_inertia", "kg*m^2"),
    "cg_to_front_axle": ("geometry", "cg_to_front_axle", "m"),
    "cg_to_rear_axle": ("geometry", "cg_to_rear_axle", "m"),
    "cg_height": ("geometry", "cg_height", "m"),
    "track_front": ("geometry", "track_front", "m"),
    "track_rear": ("geometry", "track_rear", "m"),
    "roll_centre_height_front": ("geometry", "roll_centre_height_front", "m"),
    "roll_centre_height_rear": ("geometry", "roll_centre_height_rear", "m"),
    "spring_front": ("suspension", "spring_front", "N/m"),
    "spring_rear": ("suspension", "spring_rear", "N/m"),
    "damper_front": ("suspension", "damper_front", "N*s/m"),
    "damper_rear": ("suspension", "damper_rear", "N*s/m"),
    "antiroll_front": ("suspension", "antiroll_front", "N*m/rad"),
    "antiroll_rear": ("suspension", "antiroll_rear", "N*m/rad"),
    "wheel_spin_inertia": ("wheel", "spin_inertia", "kg*m^2"),
    "motor_torque_limit": ("wheel", "motor_torque_limit", "N*m"),
    "steering_ratio": ("steering", "ratio", "1"),
    "drag_area": ("aero", "drag_area", "m^2"),
    "air_density": ("aero", "air_density", "kg/m^3"),
    "gravity": ("environment", "gravity", "m/s^2"),
}

_MAY_BE_ZERO = {"antiroll_front", "antiroll_rear", "drag_area",
                "roll_centre_height_front", "roll_centre_height_rear"}


def load_vehicle(path: Path | str = DEFAULT_VEHICLE, *, extra: tuple[str, ...] = ()) -> VehicleSpec:
    """Load and check a vehicle file; every error names the file and the key. ``extra``: the
    further top-level keys or sections a caller reads itself (a car file's drivetrain)."""
    path = Path(path)
    raw = load_toml(path)
    known_sections = {s for s, _, _ in _SPEC_LAYOUT.values()} | {"name", *extra}
    for section in raw:
        if section not in known_sections:
            raise ParameterError(f"{path}: unknown section [{section}] "
                                 f"(expected one of {', '.join(sorted(known_sections))})")
    expected_keys: dict[str, set[str]] = {}
    for section, key, _ in _SPEC_LAYOUT.values():
        expected_keys.setdefault(section, set()).add(key)
    for section, keys in expected_keys.items():
        for key in raw.get(section, {}):
            if key not in keys:
                raise ParameterError(f"{path}: [{section}] unknown key {key!r} "
                                     f"(expected one of {', '.join(sorted(keys))})")
    values: dict[str, object] = {"name": str(raw.get("name", path.stem))}
    for field, (section, key, unit) in _SPEC_LAYOUT.items():
        entry = raw.get(section, {}).get(key)
        where = f"{path}: [{section}] {key}"
        if entry is None:
            raise ParameterError(f"{where} is missing (value in {unit})")
        if not isinstance(entry, dict) or "value" not in entry or "unit" not in entry:
            raise ParameterError(f"{where} must be {{ value = ..., unit = \"{unit}\", source = \"...\" }}")
        if entry["unit"] != unit:
            raise ParameterError(f"{where} has unit {entry['unit']!r}; expected {unit!r}")
        if "source" not in entry:
            raise ParameterError(f"{where} has no source")
        value = float(entry["value"])
        if not math.isfinite(value) or value < 0 or (value == 0 and field not in _MAY_BE_ZERO):
            raise ParameterError(f"{where} = {value} is not a positive finite number")
        values[field] = value
    spec = VehicleSpec(**values)  # type: ignore[arg-type]
    if spec.cg_height <= max(spec.roll_centre_height_front, spec.roll_centre_height_rear):
        raise ParameterError(f"{path}: the roll centres must lie below the sprung CG")
    return spec


# --------------------------------------------------------------------------------------------
# Tyre
# --------------------------------------------------------------------------------------------
class TyreCoeffs(NamedTuple):
    """Magic Formula 6.1 coefficients (names as in the property file) and derived transient data.

    Friction is scaled at run time by the road's mu (LMUX = LMUY = mu); every other lambda is 1.
    """

    R0: float; WIDTH: float; FNOMIN: float; LONGVL: float; VXLOW: float
    CZ: float; KZ: float; BREFF: float; DREFF: float; FREFF: float; Q_RE0: float; Q_V1: float
    CX_CARCASS: float; CY_CARCASS: float
    PCX1: float; PDX1: float; PDX2: float; PEX1: float; PEX2: float; PEX3: float; PEX4: float
    PKX1: float; PKX2: float; PKX3: float; PHX1: float; PHX2: float; PVX1: float; PVX2: float
    RBX1: float; RBX2: float; RCX1: float; REX1: float; REX2: float; RHX1: float
    PCY1: float; PDY1: float; PDY2: float; PEY1: float; PEY2: float; PEY3: float
    PKY1: float; PKY2: float; PKY4: float; PHY1: float; PHY2: float; PVY1: float; PVY2: float
    RBY1: float; RBY2: float; RBY3: float; RCY1: float; REY1: float; REY2: float
    RHY1: float; RHY2: float; RVY1: float; RVY2: float; RVY4: float; RVY5: float; RVY6: float
    QSY1: float; QSY3: float; QSY4: float; QSY7: float
    # Derived (see sim_ecu/tyre/mf61.py): relaxation lengths = slip stiffness / carcass stiffness
    # at FNOMIN, and the low-speed damping of the contact-patch deflection.
    SIGMA_KAPPA: float   # m
    SIGMA_ALPHA: float   # m
    CLOW_X: float        # N s/m
    CLOW_Y: float        # N s/m


_TYRE_FILE_KEYS = {
    "dimension": ("UNLOADED_RADIUS", "WIDTH", "RIM_RADIUS"),
    "operating": ("FNOMIN", "LONGVL", "VXLOW"),
    "vertical": ("VERTICAL_STIFFNESS", "VERTICAL_DAMPING", "BREFF", "DREFF", "FREFF", "Q_RE0", "Q_V1"),
    "structural": ("LONGITUDINAL_STIFFNESS", "LATERAL_STIFFNESS"),
    "longitudinal": ("PCX1", "PDX1", "PDX2", "PEX1", "PEX2", "PEX3", "PEX4", "PKX1", "PKX2", "PKX3",
                     "PHX1", "PHX2", "PVX1", "PVX2", "RBX1", "RBX2", "RCX1", "REX1", "REX2", "RHX1"),
    "lateral": ("PCY1", "PDY1", "PDY2", "PEY1", "PEY2", "PEY3", "PKY1", "PKY2", "PKY4", "PHY1", "PHY2",
                "PVY1", "PVY2", "RBY1", "RBY2", "RBY3", "RCY1", "REY1", "REY2", "RHY1", "RHY2",
                "RVY1", "RVY2", "RVY4", "RVY5", "RVY6"),
    "rolling_resistance": ("QSY1", "QSY3", "QSY4", "QSY7"),
}


def load_tyre(path: Path | str = DEFAULT_TYRE, *, wheel_spin_inertia: float = 1.0) -> TyreCoeffs:
    """Load MF coefficients and derive the transient-slip quantities.

    ``wheel_spin_inertia`` (kg m^2) sets the low-speed longitudinal damping, which is chosen to
    damp the wheel-spin / carcass mode critically at standstill.
    """
    path = Path(path)
    raw = load_toml(path)
    flat: dict[str, float] = {}
    for section, keys in _TYRE_FILE_KEYS.items():
        table = raw.get(section)
        if not isinstance(table, dict):
            raise ParameterError(f"{path}: section [{section}] is missing")
        for key in table:
            if key not in keys:
                raise ParameterError(f"{path}: [{section}] unknown key {key!r}")
        for key in keys:
            if key not in table:
                raise ParameterError(f"{path}: [{section}] {key} is missing")
            value = float(table[key])
            if not math.isfinite(value):
                raise ParameterError(f"{path}: [{section}] {key} is not finite")
            flat[key] = value
    for section in raw:
        if section not in _TYRE_FILE_KEYS:
            raise ParameterError(f"{path}: unknown section [{section}]")
    for key in ("UNLOADED_RADIUS", "FNOMIN", "VERTICAL_STIFFNESS", "LONGITUDINAL_STIFFNESS",
                "LATERAL_STIFFNESS", "LONGVL", "VXLOW"):
        if flat[key] <= 0:
            raise ParameterError(f"{path}: {key} must be positive")

    base = dict(flat)
    base["R0"] = base.pop("UNLOADED_RADIUS")
    base.pop("RIM_RADIUS")
    base["CZ"] = base.pop("VERTICAL_STIFFNESS")
    base["KZ"] = base.pop("VERTICAL_DAMPING")
    base["CX_CARCASS"] = base.pop("LONGITUDINAL_STIFFNESS")
    base["CY_CARCASS"] = base.pop("LATERAL_STIFFNESS")
    fz0 = base["FNOMIN"]
    # Slip stiffnesses at the nominal load (Pacejka 2012, eqs. 4.E15 and 4.E25 with dfz = 0, no camber).
    k_x = fz0 * base["PKX1"]
    k_y = abs(base["PKY1"] * fz0 * math.sin(base["PKY4"] * math.atan(1.0 / base["PKY2"])))
    sigma_kappa = k_x / base["CX_CARCASS"]
    sigma_alpha = k_y / base["CY_CARCASS"]
    r0 = base["R0"]
    # Standstill: the wheel spins against the carcass spring, w_n = R sqrt(Cx/J); critical damping of
    # that mode needs c = 2 J w_n / R^2. Laterally the whole car sits on four carcass springs; damp it
    # at zeta ~ 0.7 for a 1.7 t car. The tyre file knows no vehicle mass, so 1700 kg is fixed here;
    # the damping only acts below VXLOW (1 m/s), where its exact value is uncritical.
    wn_x = r0 * math.sqrt(base["CX_CARCASS"] / wheel_spin_inertia)
    clow_x = 2.0 * wheel_spin_inertia * wn_x / r0**2
    clow_y = 2.0 * 0.7 * math.sqrt(base["CY_CARCASS"] * 1700.0 / 4.0)
    return TyreCoeffs(**{name: base[name] for name in TyreCoeffs._fields
                         if name in base},
                      SIGMA_KAPPA=sigma_kappa, SIGMA_ALPHA=sigma_alpha,
                      CLOW_X=clow_x, CLOW_Y=clow_y)


# --------------------------------------------------------------------------------------------
# Kernel parameters
# --------------------------------------------------------------------------------------------
class PlantParams(NamedTuple):
    """Flat parameters of one run, consumed by :func:`sim_ecu.model.rhs.f`. SI units.

    Two reference points: the *vehicle* CG (sprung + unsprung) for the yaw-plane equations and
    the IMU, and the *sprung* CG for heave, roll and pitch of the body. Per-corner tuples are in
    wheel order FL, FR, RL, RR.
    """

    g: float
    mass: float            # kg, whole vehicle (with payload)
    m_s: float             # kg, sprung (with payload)
    m_u: float             # kg per corner
    i_x: float             # kg m^2, sprung, about the sprung CG
    i_y: float
    i_z: float             # kg m^2, whole vehicle about the vehicle CG
    a: float               # m, vehicle CG to front axle
    b: float               # m, vehicle CG to rear axle
    a_s: float             # m, sprung CG to front axle
    b_s: float             # m, sprung CG to rear axle
    h_s: float             # m, sprung CG height
    h_cg: float            # m, vehicle CG height
    t_f: float
    t_r: float
    h_rc_f: float
    h_rc_r: float
    k_s_f: float
    k_s_r: float
    c_s_f: float
    c_s_r: float
    k_arb_f: float
    k_arb_r: float
    f_s0: tuple            # (4,) N, static spring force per corner
    rho0_f: float          # m, static tyre deflection, mean of the front corners
    rho0_r: float          # m, mean of the rear corners
    rho0: tuple            # (4,) m, static tyre deflection per corner
    r0: tuple              # (4,) m, unloaded tyre radius per wheel (the file's R0 x radius scale)
    r_wc: float            # m, mean static wheel-centre height (where the unsprung CGs sit)
    y_s: float             # m, sprung CG left of the car's centre line (a payload off-centre)
    y_cg: float            # m, vehicle CG left of the centre line
    imu_x: float           # m, IMU forward of the vehicle CG (plan view; see plant_params)
    imu_y: float           # m, IMU left of the vehicle CG
    imu_pitch0: float      # rad, static pitch of the body (and IMU) in the laden state, ISO sign
    imu_roll0: float       # rad, static roll of the body (and IMU) in the laden state, ISO sign
    j_w: float
    t_max: float
    steer_ratio: float
    half_rho_cda: float    # kg/m, 0.5 * rho * Cd*A
    mu: float              # road friction (LMUX = LMUY) where the road gives no other value
    tyre: TyreCoeffs


#: Plausible payload positions (m): x forward of the unladen sprung CG, y left, z above ground.
PAYLOAD_X_RANGE = (-3.0, 3.0)
PAYLOAD_Y_RANGE = (-1.0, 1.0)
PAYLOAD_Z_RANGE = (0.0, 2.5)
PAYLOAD_MASS_MAX = 1500.0      # kg, per payload and in total
TYRE_RADIUS_SCALE_RANGE = (0.9, 1.1)


@dataclass(frozen=True, kw_only=True)
class Payload:
    """A point mass carried by the body. Position relative to the unladen sprung CG.

    ``z`` is absolute: metres above the ground at static ride height (None = at the sprung CG's
    height, which is where the paper puts its payload).
    """

    mass: float = 0.0        # kg
    x: float = 0.0           # m, forward of the sprung CG
    y: float = 0.0           # m, left of the sprung CG (= of the car's centre line)
    z: float | None = None   # m above ground; None = at the sprung CG height

    def __post_init__(self) -> None:
        _check_range("payload mass", self.mass, (0.0, PAYLOAD_MASS_MAX), "kg")
        _check_range("payload x", self.x, PAYLOAD_X_RANGE, "m (forward of the unladen sprung CG)")
        _check_range("payload y", self.y, PAYLOAD_Y_RANGE, "m (left of the centre line)")
        if self.z is not None:
            _check_range("payload z", self.z, PAYLOAD_Z_RANGE, "m (above ground)")


def _check_range(key: str, value: float, bounds: tuple[float, float], unit: str) -> None:
    lo, hi = bounds
    if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
        raise ParameterError(f"{key} = {value!r} is outside {lo:g}..{hi:g} {unit}")


def _as_payloads(payload: "Payload | Sequence[Payload]") -> tuple[Payload, ...]:
    items = (payload,) if isinstance(payload, Payload) else tuple(payload)
    for item in items:
        if not isinstance(item, Payload):
            raise ParameterError(f"payload {item!r} is not a sim_ecu.params.Payload")
    total = sum(item.mass for item in items)
    if total > PAYLOAD_MASS_MAX:
        raise ParameterError(f"payload total {total:g} kg is outside 0..{PAYLOAD_MASS_MAX:g} kg")
    return items


def plant_params(spec: VehicleSpec, tyre: TyreCoeffs, *, mu: float = 1.0,
                 payload: "Payload | Sequence[Payload]" = Payload(),
                 tyre_radius_scale: Sequence[float] = (1.0, 1.0, 1.0, 1.0),
                 static_tilt: bool = False) -> PlantParams:
    """Combine spec, tyre, road friction and payloads into the kernel's parameters.

    Payloads (one or a sequence of point masses) enter the sprung mass, its CG (x, y, z) and its
    inertias by the parallel-axis theorem; products of inertia are neglected (the body equations
    have none). The static spring preloads are those of the laden car, so the run starts in its
    equilibrium and the states are measured from it. Linear springs make that the same motion as a
    car that sagged onto its bump stops-free springs; what the sag changes is the body's static
    attitude, which the IMU sees through gravity: with ``static_tilt`` it is computed (payload
    moments and tyre-radius differences, springs in series with the tyres, anti-roll bars) and
    the IMU reads through it. ``static_tilt=False`` keeps the original plant (the paper's payload
    at the CG does not tilt the body).

    The IMU is fixed to the body where the vehicle CG would be with the payload mass placed at the
    sprung CG; payloads off the sprung CG move the CG away from it by sum(m_k x_k) / m
    (and likewise in y), and the IMU then reads the lever-arm terms of the yaw motion.

    ``tyre_radius_scale`` (4,) multiplies the unloaded radius of each wheel (FL FR RL RR); the
    effective rolling radius follows (MF 6.1: free radius x scale, same carcass deflection).
    """
    if not (0.05 <= mu <= 1.5):
        raise ParameterError(f"road friction mu = {mu} is outside 0.05..1.5")
    payloads = _as_payloads(payload)
    scales = tuple(float(v) for v in tyre_radius_scale)
    if len(scales) != 4:
        raise ParameterError(f"tyre_radius_scale needs 4 values (FL FR RL RR), got {len(scales)}")
    for wheel, scale in zip(WHEELS, scales):
        _check_range(f"tyre_radius_scale {wheel}", scale, TYRE_RADIUS_SCALE_RANGE, "(1 = spec)")
    g = spec.gravity
    length = spec.wheelbase
    m_p = sum(pl.mass for pl in payloads)
    m_s = spec.sprung_mass + m_p
    z_of = [spec.cg_height if pl.z is None else pl.z for pl in payloads]
    dx = sum(pl.mass * pl.x for pl in payloads) / m_s          # CG shift forward
    dy = sum(pl.mass * pl.y for pl in payloads) / m_s          # CG shift left
    dz = sum(pl.mass * (z - spec.cg_height) for pl, z in zip(payloads, z_of)) / m_s
    a_s = spec.cg_to_front_axle - dx
    b_s = length - a_s
    h_s = spec.cg_height + dz
    # Parallel-axis theorem for the point masses and for the shifted body (about the new sprung
    # CG); the lateral terms are added last so that a payload on the centre line gives the
    # original plant's numbers to the last bit.
    px = [pl.x - dx for pl in payloads]
    py = [pl.y - dy for pl in payloads]
    pz = [z - h_s for z in z_of]
    i_x = (spec.roll_inertia + spec.sprung_mass * dz**2
           + sum(pl.mass * q**2 for pl, q in zip(payloads, pz)))
    i_y = (spec.pitch_inertia + spec.sprung_mass * (dx**2 + dz**2)
           + sum(pl.mass * (qx**2 + qz**2) for pl, qx, qz in zip(payloads, px, pz)))
    i_z_s = (spec.yaw_inertia + spec.sprung_mass * dx**2
             + sum(pl.mass * q**2 for pl, q in zip(payloads, px)))
    i_x = i_x + spec.sprung_mass * dy**2 + sum(pl.mass * q**2 for pl, q in zip(payloads, py))
    i_z_s = i_z_s + spec.sprung_mass * dy**2 + sum(pl.mass * q**2 for pl, q in zip(payloads, py))
    m_u = spec.unsprung_mass
    mass = m_s + 4 * m_u
    # Vehicle CG: the unsprung masses sit on the axles, on the centre line.
    # Moments about the front axle: sprung mass at a_s, two unsprung at 0, two at the wheelbase.
    a = (m_s * a_s + 2 * m_u * length) / mass
    b = length - a
    y_cg = m_s * dy / mass
    shift = a_s - a                                             # sprung CG ahead of vehicle CG
    f_s0_f = m_s * g * b_s / (2 * length)
    f_s0_r = m_s * g * a_s / (2 * length)
    # Left/right difference of the static loads from a lateral CG offset: the roll moment
    # m_s g y_s about the centre line is shared by the axles in proportion to their roll
    # stiffness (springs + bar in series with the tyres), as the body's static roll sets it.
    k_roll_f, k_roll_r = axle_roll_stiffness(spec, tyre)
    roll_moment = m_s * g * dy
    dl_f = roll_moment * k_roll_f / (k_roll_f + k_roll_r) / spec.track_front
    dl_r = roll_moment * k_roll_r / (k_roll_f + k_roll_r) / spec.track_rear
    f_s0 = (f_s0_f + dl_f, f_s0_f - dl_f, f_s0_r + dl_r, f_s0_r - dl_r)
    rho0 = tuple((f + m_u * g) / tyre.CZ for f in f_s0)
    rho0_f = (f_s0_f + m_u * g) / tyre.CZ
    rho0_r = (f_s0_r + m_u * g) / tyre.CZ
    r0 = tuple(tyre.R0 * s for s in scales)
    r0_mean = tyre.R0 * (0.25 * sum(scales)) if any(s != 1.0 for s in scales) else tyre.R0
    wheel_centre = r0_mean - 0.5 * (rho0_f + rho0_r)   # the unsprung CGs sit at the wheel centres
    h_cg = (m_s * h_s + 4 * m_u * wheel_centre) / mass
    i_z = (i_z_s + m_s * shift**2
           + 2 * m_u * (a**2 + (spec.track_front / 2) ** 2)
           + 2 * m_u * (b**2 + (spec.track_rear / 2) ** 2))
    i_z = i_z + m_s * (dy - y_cg) ** 2 + 4 * m_u * y_cg**2
    # IMU where the CG would be with the payload mass at the sprung CG (see the docstring).
    a_ref = (m_s * spec.cg_to_front_axle + 2 * m_u * length) / mass
    imu_x = a - a_ref
    imu_y = -y_cg
    pitch0 = roll0 = 0.0
    if static_tilt:
        pitch0, roll0 = static_attitude(spec, tyre, payloads, scales)
    return PlantParams(
        g=g, mass=mass, m_s=m_s, m_u=m_u, i_x=i_x, i_y=i_y, i_z=i_z,
        a=a, b=b, a_s=a_s, b_s=b_s, h_s=h_s, h_cg=h_cg,
        t_f=spec.track_front, t_r=spec.track_rear,
        h_rc_f=spec.roll_centre_height_front, h_rc_r=spec.roll_centre_height_rear,
        k_s_f=spec.spring_front, k_s_r=spec.spring_rear,
        c_s_f=spec.damper_front, c_s_r=spec.damper_rear,
        k_arb_f=spec.antiroll_front, k_arb_r=spec.antiroll_rear,
        f_s0=f_s0, rho0_f=rho0_f, rho0_r=rho0_r, rho0=rho0, r0=r0, r_wc=wheel_centre,
        y_s=dy, y_cg=y_cg, imu_x=imu_x, imu_y=imu_y, imu_pitch0=pitch0, imu_roll0=roll0,
        j_w=spec.wheel_spin_inertia, t_max=spec.motor_torque_limit,
        steer_ratio=spec.steering_ratio,
        half_rho_cda=0.5 * spec.air_density * spec.drag_area,
        mu=mu, tyre=tyre,
    )


def axle_roll_stiffness(spec: VehicleSpec, tyre: TyreCoeffs) -> tuple[float, float]:
    """(front, rear) N m/rad: each axle's springs and anti-roll bar in series with its tyres."""
    def series(k1: float, k2: float) -> float:
        return k1 * k2 / (k1 + k2)

    front = series(0.5 * spec.spring_front * spec.track_front**2 + spec.antiroll_front,
                   0.5 * tyre.CZ * spec.track_front**2)
    rear = series(0.5 * spec.spring_rear * spec.track_rear**2 + spec.antiroll_rear,
                  0.5 * tyre.CZ * spec.track_rear**2)
    return front, rear


def static_attitude(spec: VehicleSpec, tyre: TyreCoeffs, payloads: Sequence[Payload],
                    radius_scale: Sequence[float]) -> tuple[float, float]:
    """Static (pitch, roll) of the laden body relative to the unladen one on flat ground, rad, ISO
    signs (pitch + = nose down, roll + = right side down). See :func:`static_response`."""
    pitch, roll, _ = static_response(spec, tyre, payloads, radius_scale)
    return pitch, roll


def static_response(spec: VehicleSpec, tyre: TyreCoeffs, payloads: Sequence[Payload],
                    radius_scale: Sequence[float]) -> tuple[float, float, tuple[float, ...]]:
    """(pitch rad, roll rad, tyre load change per corner N) of the laden car against the unladen.

    Small-displacement statics of the body on four corner springs (with the anti-roll bars) in
    series with the tyres, solved as one linear system (7 unknowns: body heave, pitch, roll and
    the four wheel-centre heights): the payloads' weight acts at their plan positions; tyre radii
    that differ from the spec raise their corners geometrically. Independent of the preload
    formulas of :func:`plant_params`, which it checks (tests/test_payload.py).
    """
    import numpy as np

    g = spec.gravity
    xs = (spec.cg_to_front_axle, spec.cg_to_front_axle, -spec.cg_to_rear_axle, -spec.cg_to_rear_axle)
    half = (0.5 * spec.track_front, -0.5 * spec.track_front, 0.5 * spec.track_rear, -0.5 * spec.track_rear)
    k_s = (spec.spring_front, spec.spring_front, spec.spring_rear, spec.spring_rear)
    # Unknowns q = [z, theta, phi, zu_1..4]; body corner height zc_i = z - x_i theta + y_i phi.
    n = 7
    stiff = np.zeros((n, n))

    def corner_row(i: int) -> np.ndarray:
        row = np.zeros(n)
        row[0], row[1], row[2] = 1.0, -xs[i], half[i]
        return row

    for i in range(4):
        d = np.zeros(n)                      # suspension compression zu_i - zc_i
        d[3 + i] = 1.0
        d -= corner_row(i)
        stiff += k_s[i] * np.outer(d, d)
        t = np.zeros(n)
        t[3 + i] = 1.0
        stiff += tyre.CZ * np.outer(t, t)
    for (i, j, k_arb, track) in ((0, 1, spec.antiroll_front, spec.track_front),
                                 (2, 3, spec.antiroll_rear, spec.track_rear)):
        d = np.zeros(n)
        d[3 + i], d[3 + j] = 1.0, -1.0
        d -= corner_row(i) - corner_row(j)
        stiff += k_arb / track**2 * np.outer(d, d)
    force = np.zeros(n)
    for pl in payloads:
        # weight m g down at (x, y): generalised force -m g d(z_point)/dq
        force[0] -= pl.mass * g
        force[1] += pl.mass * g * pl.x
        force[2] -= pl.mass * g * pl.y
    # A bigger tyre lifts its wheel centre: the tyre spring's free end moves up by dR.
    for i, s in enumerate(radius_scale):
        force[3 + i] += tyre.CZ * tyre.R0 * (s - 1.0)
    q = np.linalg.solve(stiff, force)
    dload = tuple(float(tyre.CZ * (tyre.R0 * (s - 1.0) - q[3 + i]))
                  for i, s in enumerate(radius_scale))
    return float(q[1]), float(q[2]), dload


def default_params(*, mu: float = 1.0, payload: "Payload | Sequence[Payload]" = Payload(),
                   **kwargs) -> PlantParams:
    """:func:`plant_params` of the default vehicle and tyre files (keyword arguments passed on)."""
    spec = load_vehicle()
    return plant_params(spec, load_tyre(wheel_spin_inertia=spec.wheel_spin_inertia),
                        mu=mu, payload=payload, **kwargs)


def spec_fields() -> tuple[str, ...]:
    return tuple(f.name for f in fields(VehicleSpec))
