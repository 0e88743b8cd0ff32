"""Physical plausibility of a vehicle configuration: each value in the range of a real road
vehicle, and the values consistent with each other.

The ranges cover passenger cars and light commercial vehicles up to 7.5 t (microcars such as a
Renault Twizy at ~450 kg and 1.7 m wheelbase to long-wheelbase vans at ~4.3 m), so a real car's
spec sheet passes and a slip of unit (mm typed as m, g as kg) or of digits does not. Every check
returns a one-line reason naming the key(s), or '' when the values pass; `vehcan.config` turns a
reason into a `ConfigError`. The functions read a `VehicleConfig` / `SensorConfig` and change
nothing.
"""
from __future__ import annotations

import math

G = 9.81  # m/s^2

#: key -> (lowest, highest, unit) of a single value. 0 is allowed where the low end is 0.
VEHICLE_RANGES: dict[str, tuple[float, float, str]] = {
    "mass_nominal": (300.0, 7500.0, "kg"),
    "sprung_mass_nominal": (200.0, 7000.0, "kg"),
    "unsprung_mass": (10.0, 400.0, "kg"),                  # per corner
    "cg_to_front_axle": (0.2, 4.0, "m"),
    "cg_to_rear_axle": (0.2, 4.0, "m"),
    "cg_height": (0.25, 1.6, "m"),                         # sports car ~0.4, high van ~1.2
    "sprung_cg_height": (0.25, 1.8, "m"),
    "track_front": (0.9, 2.3, "m"),                        # 2.55 m is the EU width limit
    "track_rear": (0.9, 2.3, "m"),
    "roll_centre_height_front": (0.0, 1.0, "m"),
    "roll_centre_height_rear": (0.0, 1.0, "m"),
    "yaw_inertia": (100.0, 6e4, "kg m^2"),
    "roll_inertia": (20.0, 2e4, "kg m^2"),
    "pitch_inertia": (50.0, 6e4, "kg m^2"),
    "spring_front": (2e3, 1e6, "N/m"),                     # wheel rate per corner
    "spring_rear": (2e3, 1e6, "N/m"),
    "damper_front": (100.0, 5e4, "N s/m"),
    "damper_rear": (100.0, 5e4, "N s/m"),
    "antiroll_front": (0.0, 1e6, "N m/rad"),
    "antiroll_rear": (0.0, 1e6, "N m/rad"),
    "tyre_vertical_stiffness": (5e4, 2e6, "N/m"),          # car ~200 kN/m, van ~400 kN/m
    "wheel_radius_dynamic": (0.15, 0.6, "m"),
    "wheel_radius_loaded": (0.15, 0.6, "m"),
    "tyre_unloaded_radius": (0.15, 0.6, "m"),
    "wheel_inertia": (0.1, 30.0, "kg m^2"),
    "steering_ratio": (5.0, 30.0, "1"),
    "drag_area": (0.0, 4.0, "m^2"),                        # Cd A: car 0.5-0.9, high van ~2.5
    "rolling_resistance_coefficient": (0.0, 0.03, "1"),    # tyre label A 0.0065 .. E 0.012
}

#: sensor noise variances: from a navigation-grade unit to a sensor too noisy to use (1-sigma
#: 1e-5 .. 1 rad/s, 1e-5 .. 3 m/s^2, ...); inside the filters' own limits (1e-12 .. 1e3).
SENSOR_RANGES: dict[str, tuple[float, float, str]] = {
    "gyro_var": (1e-10, 1.0, "(rad/s)^2"),
    "accel_var": (1e-10, 10.0, "(m/s^2)^2"),
    "wheel_speed_var": (1e-10, 10.0, "(rad/s)^2"),
    "torque_var": (1e-6, 1e4, "(N m)^2"),
}

# Tolerances of the cross-checks, and why they are what they are:
MASS_SUM_TOLERANCE = 0.05    # sprung + 4 unsprung vs total, share of the total. Which parts count
# as unsprung is a convention (springs, dampers, drive shafts and control arms count about half),
# worth ~20-30 % of the unsprung mass, i.e. ~5 % of a car's total; a wrong figure is far off.
RADIUS_TOLERANCE = 0.03      # loaded <= dynamic <= unloaded, relative: wear and pressure move the
# rolling radius by 1-3 %, and the tread grows a little with speed.
CG_HEIGHT_TOLERANCE = 0.05   # m, cg_height vs the mass-weighted sprung and wheel-centre heights:
# the unsprung corners' CGs sit within a few cm of the wheel centres, and they are ~20 % of the
# mass, so their placement and the mass tolerance move the vehicle CG by ~2 cm at most.
LOAD_SHARE = (0.2, 0.8)      # static load on the front axle, share of the weight
MIN_STABILITY = 0.6          # track / (2 CG height): rollover threshold in g (cars 1.1-1.5, vans ~1)
GYRATION = {"yaw": (0.3, 0.7), "roll": (0.2, 0.8), "pitch": (0.25, 0.7)}   # radius / wheelbase
# (yaw, pitch) or / mean track (roll): a car's are ~0.5 L, ~0.45 t, ~0.45 L
RIDE_HZ = (0.5, 5.0)         # body bounce frequency per axle: cars 1-2 Hz, race cars up to ~5 Hz
DAMPING_RATIO = (0.05, 2.0)  # per axle: cars ~0.2-0.5


def out_of_range(name: str, value: float, ranges: dict[str, tuple[float, float, str]],
                 of: str = "a passenger car or light commercial vehicle") -> str:
    """Why ``value`` of key ``name`` is outside its range (that of ``of``), or ''."""
    lo, hi, unit = ranges[name]
    if lo <= value <= hi:
        return ""
    hint = ""
    if unit == "m" and lo <= value / 1000.0 <= hi:
        hint = f"; SI units: {value:g} mm would be {value / 1000.0:g} m"
    elif unit == "kg" and lo <= value / 1000.0 <= hi:
        hint = f"; SI units: {value:g} g would be {value / 1000.0:g} kg"
    return f"{name} = {value:g} {unit} is outside {lo:g}..{hi:g} {unit}, the range of {of}{hint}"


def sensor_problem(s) -> str:
    """'' if every noise variance of ``s`` (a SensorConfig) is in range, else why not."""
    for name in SENSOR_RANGES:
        why = out_of_range(name, getattr(s, name), SENSOR_RANGES, of="a vehicle sensor's noise")
        if why:
            return why
    return ""


def vehicle_problem(v) -> str:
    """'' if ``v`` (a VehicleConfig) describes a plausible vehicle, else the first reason why not."""
    for name in VEHICLE_RANGES:
        why = out_of_range(name, getattr(v, name), VEHICLE_RANGES)
        if why:
            return why
    for check in (_masses, _layout, _heights, _radii, _inertias, _suspension):
        why = check(v)
        if why:
            return why
    return ""


def _masses(v) -> str:
    m, ms, mu = v.mass_nominal, v.sprung_mass_nominal, v.unsprung_mass
    if ms >= m:
        return (f"sprung_mass_nominal = {ms:g} kg must be less than mass_nominal = {m:g} kg (the "
                "sprung mass is the vehicle without its wheels, uprights and brakes)")
    parts = ms + 4.0 * mu
    if abs(parts - m) > MASS_SUM_TOLERANCE * m:
        return (f"sprung_mass_nominal + 4 x unsprung_mass = {parts:g} kg, but mass_nominal = {m:g} kg: "
                f"they must agree within {MASS_SUM_TOLERANCE:.0%} (unsprung_mass is per corner)")
    return ""


def _layout(v) -> str:
    length = v.wheelbase
    if not 1.5 <= length <= 5.0:
        return (f"cg_to_front_axle + cg_to_rear_axle = {length:g} m is the wheelbase, outside "
                "1.5..5 m (a car's or a van's)")
    front = v.cg_to_rear_axle / length
    lo, hi = LOAD_SHARE
    if not lo <= front <= hi:
        return (f"cg_to_front_axle = {v.cg_to_front_axle:g} m and cg_to_rear_axle = "
                f"{v.cg_to_rear_axle:g} m put {front:.0%} of the weight on the front axle; a "
                f"vehicle carries {lo:.0%}..{hi:.0%} there")
    track = min(v.track_front, v.track_rear)
    stability = track / (2.0 * v.cg_height)
    if stability < MIN_STABILITY:
        return (f"cg_height = {v.cg_height:g} m over a track of {track:g} m: the vehicle would tip "
                f"over at {stability:.2f} g of lateral acceleration (a car's limit is above 1 g, a "
                f"van's ~1 g); check cg_height, track_front and track_rear")
    return ""


def _heights(v) -> str:
    if v.cg_height > v.sprung_cg_height:
        return (f"cg_height = {v.cg_height:g} m is above sprung_cg_height = {v.sprung_cg_height:g} m, "
                "but the unsprung masses below the body can only lower the vehicle's CG")
    parts = v.sprung_mass_nominal + 4.0 * v.unsprung_mass
    expected = (v.sprung_mass_nominal * v.sprung_cg_height
                + 4.0 * v.unsprung_mass * v.wheel_radius_loaded) / parts
    if abs(v.cg_height - expected) > CG_HEIGHT_TOLERANCE:
        return (f"cg_height = {v.cg_height:g} m, but the sprung mass at sprung_cg_height and the "
                f"unsprung masses at the wheel centres (wheel_radius_loaded) put the CG at "
                f"{expected:.3f} m: they must agree within {CG_HEIGHT_TOLERANCE:g} m")
    for name in ("roll_centre_height_front", "roll_centre_height_rear"):
        value = getattr(v, name)
        if value >= v.sprung_cg_height:
            return (f"{name} = {value:g} m must be below sprung_cg_height = {v.sprung_cg_height:g} m "
                    "(the body rolls about an axis below its CG)")
    return ""


def _radii(v) -> str:
    tol = RADIUS_TOLERANCE
    loaded, dynamic, unloaded = v.wheel_radius_loaded, v.wheel_radius_dynamic, v.tyre_unloaded_radius
    if loaded >= unloaded:
        return (f"wheel_radius_loaded = {loaded:g} m must be below tyre_unloaded_radius = "
                f"{unloaded:g} m (a tyre deflects under load)")
    if loaded > dynamic * (1.0 + tol):
        return (f"wheel_radius_loaded = {loaded:g} m exceeds wheel_radius_dynamic = {dynamic:g} m "
                f"by more than {tol:.0%}: loaded <= dynamic <= unloaded")
    if dynamic > unloaded * (1.0 + tol):
        return (f"wheel_radius_dynamic = {dynamic:g} m exceeds tyre_unloaded_radius = {unloaded:g} m "
                f"by more than {tol:.0%}: loaded <= dynamic <= unloaded")
    return ""


def _inertias(v) -> str:
    length = v.wheelbase
    track = 0.5 * (v.track_front + v.track_rear)
    for name, mass, mass_key, ref, ref_name, (lo, hi) in (
            ("yaw_inertia", v.mass_nominal, "mass_nominal", length, "wheelbase", GYRATION["yaw"]),
            ("roll_inertia", v.sprung_mass_nominal, "sprung_mass_nominal", track, "mean track",
             GYRATION["roll"]),
            ("pitch_inertia", v.sprung_mass_nominal, "sprung_mass_nominal", length, "wheelbase",
             GYRATION["pitch"])):
        inertia = getattr(v, name)
        k = math.sqrt(inertia / mass)
        if not lo * ref <= k <= hi * ref:
            return (f"{name} = {inertia:g} kg m^2 with {mass_key} = {mass:g} kg is a radius of "
                    f"gyration of {k:.2f} m = {k / ref:.2f} x the {ref_name} ({ref:.2f} m); a "
                    f"vehicle's is {lo:g}..{hi:g} x")
    ring = v.unsprung_mass * v.tyre_unloaded_radius ** 2
    if v.wheel_inertia > ring:
        return (f"wheel_inertia = {v.wheel_inertia:g} kg m^2 exceeds the whole unsprung_mass at the "
                f"tyre's radius ({ring:.2f} kg m^2), an upper bound for what spins")
    return ""


def _suspension(v) -> str:
    a_s = v.sprung_cg_to_front_axle
    length = v.wheelbase
    k_t = v.tyre_vertical_stiffness
    for axle, spring, damper, share in (("front", v.spring_front, v.damper_front, 1.0 - a_s / length),
                                        ("rear", v.spring_rear, v.damper_rear, a_s / length)):
        corner = 0.5 * share * v.sprung_mass_nominal              # kg of body per corner
        if corner <= 0.0:
            return (f"the sprung CG (from cg_to_front_axle, masses) lies beyond the {axle} axle, "
                    "leaving it no load")
        ride = spring * k_t / (spring + k_t)                      # spring in series with the tyre
        hz = math.sqrt(ride / corner) / (2.0 * math.pi)
        lo, hi = RIDE_HZ
        if not lo <= hz <= hi:
            return (f"spring_{axle} = {spring:g} N/m under {corner:.0f} kg of body per corner is "
                    f"a ride frequency of {hz:.2f} Hz, outside {lo:g}..{hi:g} Hz (spring_* is the "
                    "wheel rate per corner, N/m)")
        zeta = damper / (2.0 * math.sqrt(spring * corner))
        lo, hi = DAMPING_RATIO
        if not lo <= zeta <= hi:
            return (f"damper_{axle} = {damper:g} N s/m with spring_{axle} = {spring:g} N/m is a "
                    f"damping ratio of {zeta:.2f}, outside {lo:g}..{hi:g} (damper_* is per corner, "
                    "at the wheel)")
    return ""


# --------------------------------------------------------------------------------------------
# [tuning.<module>]: each value in the range of what it measures
# --------------------------------------------------------------------------------------------
_S = (0.0, 3600.0, "s")                  # a time: up to an hour of driving
_HZ = (1e-3, 50.0, "Hz")                 # a filter corner: below the 100 Hz loop's Nyquist limit
_MS = (0.0, 100.0, "m/s")                # a speed (360 km/h)
_MS2 = (0.0, 100.0, "m/s^2")             # an acceleration (10 g)
_RADS = (0.0, 20.0, "rad/s")             # a body or steering rate
_RAD = (0.0, 1.6, "rad")                 # an angle (90 deg)
_KG = (0.0, 7500.0, "kg")                # a mass (the heaviest vehicle of VEHICLE_RANGES)
_N = (0.0, 1e5, "N")                     # a tyre force, or (N m) a moment
_NS = (0.0, 1e7, "N/s")                  # a force's rate, or a stiffness (N/rad) or its rate
_MU = (0.0, 3.0, "1")                    # a road friction (race slicks ~1.8)
_SHARE = (0.0, 1.0, "1")                 # a share, a slip ratio, a relative error

#: (module, key) -> (lowest, highest, unit); a key ending in _s or _hz not listed is a time or a
#: frequency; any other float keeps its default's sign within `TUNING_FACTOR` x its default
TUNING_RANGES: dict[tuple[str, str], tuple[float, float, str]] = {
    **{("mass", k): _KG for k in ("prior_std", "restore_std", "max_extra", "max_less")},
    ("mass", "memory_s"): (0.0, math.inf, "s"),           # inf: the learning never forgets
    **{("mass", k): _MS for k in ("min_speed", "start_speed")},
    ("mass", "max_lateral_accel"): _MS2, ("mass", "max_yaw_rate"): _RADS,
    ("mass", "max_steer"): _RAD, ("mass", "max_slip"): _SHARE, ("mass", "converged_rel"): _SHARE,
    ("roll_pitch", "model_moment_std"): _N,
    **{("roll_pitch", k): _RAD for k in ("roll_offset_std", "pitch_offset_std")},
    **{("slip", k): _MU for k in ("peak_friction_nominal", "peak_friction_low", "lowest_road_mu")},
    **{("slip", k): _SHARE for k in ("slip_limit", "initial_slip_std", "max_valid_std",
                                    "offset_std", "fz_rel_std", "slope_rel_std")},
    ("slip", "min_speed"): _MS, ("slip", "min_fz"): _N, ("slip", "torque_noise_std"): _N,
    ("slip", "accel_model_std"): _MS2, ("slip", "max_dt"): (1e-3, 10.0, "s"),
    ("velocity", "max_wheel_accel"): _MS2, ("velocity", "max_accel_deviation"): _MS2,
    ("velocity", "hold_time"): _S, ("velocity", "max_slip"): _SHARE,
    **{("velocity_aided", k): _MS2 for k in ("bias_prior_std", "lateral_bias_std",
                                            "max_accel_mismatch", "peak_accel_mismatch")},
    **{("velocity_aided", k): _MS for k in ("slip_min_speed", "standstill_speed", "std_abs",
                                           "slide_speed_std", "peak_speed_gain")},
    ("velocity_aided", "sideslip_std"): _RAD,
    **{("velocity_aided", k): _SHARE for k in ("std_rel", "max_rolling_slip",
                                              "max_slip_correction", "slip_residual",
                                              "unknown_slip_std", "slide_ratio")},
    **{("lateral_force", k): _N for k in ("yaw_moment_noise", "initial_force_std",
                                         "max_force_std")},
    **{("lateral_force", k): _NS for k in ("lateral_force_rate_max", "yaw_moment_rate_max",
                                          "stiffness_std", "stiffness_rate_max")},
    ("lateral_force", "sigma_alpha"): _RAD, ("lateral_force", "slip_rate_vx_min"): _MS,
    ("lateral_force", "split_friction"): _MU,
    **{("plausibility", k): _MS2 for k in ("max_horizontal_accel", "max_vertical_accel",
                                          "rest_max_horizontal_accel")},
    ("plausibility", "min_vertical_accel"): (-100.0, 100.0, "m/s^2"),
    **{("plausibility", k): _RADS for k in ("max_roll_pitch_rate", "max_yaw_rate",
                                           "rest_max_yaw_rate")},
    ("plausibility", "max_steer_rate"): (0.0, 100.0, "rad/s"),    # of the steering wheel
    ("plausibility", "max_road_wheel_angle"): _RAD, ("plausibility", "steer_tolerance"): _RAD,
    **{("plausibility", k): _MS for k in ("max_speed", "rest_speed", "frozen_speed",
                                         "speed_tolerance", "speed_drift")},
    ("plausibility", "max_friction"): _MU,
    **{("imu_bias", k): _RAD for k in ("roll_excursion", "pitch_excursion")},
    ("imu_bias", "gyro_bias_std"): _RADS, ("imu_bias", "standstill_omega"): _RADS,
    ("imu_bias", "accel_z_bias_std"): _MS2, ("imu_bias", "max_ay"): _MS2,
    ("imu_bias", "min_speed"): _MS,
    ("brake_gain", "min_brake_force"): _N, ("brake_gain", "max_ay"): _MS2,
    ("brake_gain", "max_scale_error"): _SHARE,
    **{("friction", k): _MU for k in ("prior", "prior_std", "max_valid_std", "road_rate_std")},
    ("friction", "speed_std"): _MS, ("friction", "min_speed"): _MS,
    ("friction", "force_std"): _N, ("friction", "min_load"): _N,
    ("friction", "max_sideslip_accel"): _MS2, ("friction", "max_dt"): (1e-3, 10.0, "s"),
    ("supervisor", "force_abs"): _N, ("supervisor", "accel_std"): _MS2,
    ("mass_check", "rel_tolerance"): _SHARE,
}
TUNING_FACTOR = 100.0


def tuning_range(module: str, key: str, default) -> tuple[float, float, str] | None:
    """The range of [tuning.<module>] ``key`` (None: not a number, or no default to judge by)."""
    if (module, key) in TUNING_RANGES:
        return TUNING_RANGES[module, key]
    if key.endswith("_s"):
        return _S
    if key.endswith("_hz"):
        return _HZ
    if isinstance(default, bool) or not isinstance(default, (int, float)) or not math.isfinite(default):
        return None
    if default > 0:
        return (0.0, TUNING_FACTOR * default, f"(at most {TUNING_FACTOR:g} x the default {default:g})")
    if default < 0:
        return (TUNING_FACTOR * default, 0.0, f"(at most {TUNING_FACTOR:g} x the default {default:g})")
    return None


def tuning_problem(module: str, key: str, value, default) -> str:
    """'' if ``value`` of [tuning.<module>] ``key`` is in its range (`tuning_range`), else why not."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return ""
    limits = tuning_range(module, key, default)
    if math.isinf(value) and (limits is None or not math.isinf(limits[1])):
        return f"{key} = {value} must be a finite number"
    if limits is None or limits[0] <= value <= limits[1]:
        return ""
    lo, hi, unit = limits
    if unit.startswith("("):
        return f"{key} = {value:g} is outside {lo:g}..{hi:g} {unit}"
    if unit == "1":                  # a ratio: no unit to show
        return f"{key} = {value:g} is outside {lo:g}..{hi:g}"
    return f"{key} = {value:g} {unit} is outside {lo:g}..{hi:g} {unit}"
