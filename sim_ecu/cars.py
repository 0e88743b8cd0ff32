"""The production cars the plant can be: each a vehicle file of ``data/cars`` (the spec sheet in
`sim_ecu.params` form, its sources named in it) with the car's drivetrain and the name of the
vehcan car profile whose bus it speaks (``vehcan/data/cars/NAME.toml``: the DBC, the signal map,
the rates and the protection; the bus contract both sides share, as vehcan's DBC is for its
own bus).

`estimator_vehicle` gives the figures an estimator's ``[vehicle]`` takes from such a spec sheet
(whole-vehicle CG and yaw inertia, the tyre's radii): the test bench checks each profile's
``[vehicle]`` against them, so the car the plant drives is the car vehcan is told about.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ._toml import load_toml
from .drivetrain import Drivetrain
from .errors import SimEcuError
from .params import DATA_DIR, TyreCoeffs, VehicleSpec, load_vehicle

CARS_DIR = DATA_DIR / "cars"
_DRIVETRAIN_KEYS = ("kind", "gear_ratio", "brake_gain_front", "brake_gain_rear", "brake_pressures")


@dataclass(frozen=True)
class Car:
    name: str
    title: str
    spec: VehicleSpec
    drivetrain: Drivetrain
    profile: Path              # vehcan's profile of the car: its bus

    def signal_map(self):
        """The signal map of the car's bus (its vehcan profile's [inputs]); SimEcuError if it
        cannot be loaded (opendbc missing, say)."""
        from vehcan.config import load_config
        from vehcan.errors import VehcanError

        try:
            return load_config(self.profile).signal_map()
        except VehcanError as exc:
            raise SimEcuError(str(exc)) from None

    def simulate(self, manoeuvre: str, *, seed: int = 0, **kwargs):
        """The paper's (or any named) manoeuvre driven by this car: its spec sheet, all the drive
        torque on its driven axle (`sim_ecu.drivetrain.driven_manoeuvre`)."""
        from .drivetrain import driven_manoeuvre
        from .manoeuvres import get_manoeuvre
        from .simulate import simulate

        return simulate(driven_manoeuvre(get_manoeuvre(manoeuvre), self.drivetrain), seed=seed,
                        spec=self.spec, **kwargs)


def names() -> tuple[str, ...]:
    return tuple(p.stem for p in sorted(CARS_DIR.glob("*.toml")))


def load_car(name: str) -> Car:
    """The car ``name`` (a file of data/cars); SimEcuError naming the known ones."""
    path = CARS_DIR / f"{name}.toml"
    if not path.is_file():
        raise SimEcuError(f"no car {name!r} on the test bench (cars: {', '.join(names())})")
    spec = load_vehicle(path, extra=("drivetrain", "profile"))
    raw = load_toml(path)
    table = raw.get("drivetrain", {})
    unknown = set(table) - set(_DRIVETRAIN_KEYS)
    if unknown:
        raise SimEcuError(f"{path}: [drivetrain] unknown key {sorted(unknown)[0]!r}")
    drivetrain = Drivetrain(**table)
    from vehcan.cars import resolve       # the bus contract: vehcan's profile of this car

    try:
        profile = resolve(str(raw.get("profile", name)))
    except Exception as exc:              # noqa: BLE001 - vehcan's ConfigError, one line
        raise SimEcuError(f"{path}: profile: {exc}") from None
    return Car(name=name, title=spec.name, spec=spec, drivetrain=drivetrain, profile=profile)


def estimator_vehicle(spec: VehicleSpec, tyre: TyreCoeffs, *, loaded_radius: float,
                      dynamic_radius: float) -> dict[str, float]:
    """The ``[vehicle]`` figures of a spec sheet: the whole vehicle's mass, CG and yaw inertia
    (sprung mass and the four unsprung corners at the axles, at wheel-centre height), the rest
    as the sheet gives them; the tyre's radii as given (they are the tyre's, not the car's)."""
    m_s, m_u = spec.sprung_mass, spec.unsprung_mass
    mass = m_s + 4.0 * m_u
    wheelbase = spec.wheelbase
    a = (m_s * spec.cg_to_front_axle + 2.0 * m_u * wheelbase) / mass
    h = (m_s * spec.cg_height + 4.0 * m_u * loaded_radius) / mass
    yaw = spec.yaw_inertia + m_s * (spec.cg_to_front_axle - a) ** 2
    for x, track in ((a, spec.track_front), (wheelbase - a, spec.track_rear)):
        yaw += 2.0 * m_u * (x ** 2 + (track / 2.0) ** 2)
    return {"mass_nominal": mass, "sprung_mass_nominal": m_s, "unsprung_mass": m_u,
            "cg_to_front_axle": a, "cg_to_rear_axle": wheelbase - a, "cg_height": h,
            "sprung_cg_height": spec.cg_height, "track_front": spec.track_front,
            "track_rear": spec.track_rear,
            "roll_centre_height_front": spec.roll_centre_height_front,
            "roll_centre_height_rear": spec.roll_centre_height_rear, "yaw_inertia": yaw,
            "roll_inertia": spec.roll_inertia, "pitch_inertia": spec.pitch_inertia,
            "spring_front": spec.spring_front, "spring_rear": spec.spring_rear,
            "damper_front": spec.damper_front, "damper_rear": spec.damper_rear,
            "antiroll_front": spec.antiroll_front, "antiroll_rear": spec.antiroll_rear,
            "tyre_vertical_stiffness": tyre.CZ, "wheel_radius_dynamic": dynamic_radius,
            "wheel_radius_loaded": loaded_radius, "wheel_inertia": spec.wheel_spin_inertia,
            "steering_ratio": spec.steering_ratio, "tyre_unloaded_radius": tyre.R0,
            "drag_area": spec.drag_area}
