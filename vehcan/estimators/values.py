"""The values passed between the strategy's boxes and out of it, by name.

`Strategy` steps in two parts (see its ``chain_values``): the chain (every module but the leaf,
lateral force) gives a `ChainStep`, the leaf completes it into the flat `VALUE_FIELDS` tuple that
throughput jobs write (replay's CSV) and `estimates` turns into `Estimates`. Both parts and their
hand-over are named here, once; the tests hold `ChainStep`, `complete` and `VALUE_FIELDS` together.
"""
from __future__ import annotations

import math
import operator
from typing import NamedTuple

import numpy as np

from .types import Estimates, SensorSample
from .uncertainty import LateralBudget

WHEELS = ("FL", "FR", "RL", "RR")
NAN4 = (math.nan,) * 4

#: The road friction's outputs (`vehcan.estimators.friction`): the vehicle's, then per axle
FRICTION_FIELDS = tuple(f"mu{a}{s}" for s in ("", "_valid", "_std") for a in ("", "_front", "_rear"))

#: The outputs of `Strategy.step_values`, in order: the sample time, the per-wheel values (four
#: each, FL FR RL RR) and the scalars of `Estimates`, then their validity flags, then the 1-sigma
#: values and the mass's converged flag, then the road friction's.
VALUE_FIELDS = (("t",) + tuple(f"{q}_{w}" for q in ("fx", "fy", "fz", "slip") for w in WHEELS)
                + ("mass", "vx", "vx_baseline", "roll", "pitch")
                + tuple(f"{q}_{w}_valid" for q in ("fx", "fy", "fz", "slip") for w in WHEELS)
                + ("mass_valid", "vx_valid", "vx_baseline_valid", "roll_valid", "pitch_valid")
                + tuple(f"{q}_{w}_std" for q in ("fx", "fy", "fz", "slip") for w in WHEELS)
                + ("mass_std", "vx_std", "roll_std", "pitch_std", "mass_converged")
                + FRICTION_FIELDS)


class LateralInputs(NamedTuple):
    """What the lateral-force module (the leaf) takes from the chain, in the order of
    `LateralForceEstimator.step_values`."""

    ay: float                 # m/s^2, road-frame lateral specific force
    yaw_rate: float           # rad/s
    vx: float                 # m/s, the published longitudinal velocity
    delta: tuple              # (4,) rad, road-wheel angles (rear 0)
    fx: tuple                 # (4,) N, the longitudinal forces used (0 where invalid)
    fz: tuple                 # (4,) N, the vertical loads
    mass: float               # kg
    ok: bool                  # every input of the module valid
    dt: float                 # s
    road: float = math.nan    # the road friction mu-hat while valid, else NaN (`friction`)


class ChainStep(NamedTuple):
    """One step of the chain: every output but the leaf's, published form (the values NaN where
    their flag is off; the mass and the 1-sigmas as they are, their flags say), with the leaf's
    inputs and the IMU noise the leaf's filter is to use."""

    lateral: LateralInputs
    t: float
    fx: tuple
    fz: tuple
    slip: tuple
    mass: float
    vx: float
    vx_baseline: float
    roll: float
    pitch: float
    fx_valid: tuple
    fz_valid: tuple
    slip_valid: tuple
    mass_valid: bool
    vx_valid: bool
    vx_baseline_valid: bool
    roll_valid: bool
    pitch_valid: bool
    fx_std: tuple
    fz_std: tuple
    slip_std: tuple
    mass_std: float
    vx_std: float
    roll_std: float
    pitch_std: float
    mass_converged: bool
    friction: tuple           # the values of FRICTION_FIELDS, in order
    noise: tuple              # (a_y variance, yaw-rate variance): the leaf UKF's R
    fy_budget: LateralBudget  # what the leaf's 1-sigma adds to its filter's (`uncertainty`)


def complete(c: ChainStep, fy: tuple, fy_ok: bool, fy_std: tuple) -> tuple:
    """The `VALUE_FIELDS` tuple of a chain step and the leaf's lateral forces (NaN where not
    ``fy_ok``), their common flag and 1-sigmas."""
    fy_valid = (fy_ok,) * 4
    return (c.t, *c.fx, *fy, *c.fz, *c.slip, c.mass, c.vx, c.vx_baseline, c.roll, c.pitch,
            *c.fx_valid, *fy_valid, *c.fz_valid, *c.slip_valid, c.mass_valid, c.vx_valid,
            c.vx_baseline_valid, c.roll_valid, c.pitch_valid,
            *c.fx_std, *fy_std, *c.fz_std, *c.slip_std, c.mass_std, c.vx_std, c.roll_std,
            c.pitch_std, c.mass_converged,
            *c.friction)


def sample_row(s: SensorSample) -> tuple:
    """A sample as `Strategy.chain_values` takes it: (t, torque, omega, steer_wheel_angle, accel,
    gyro, torque_valid, omega_valid, steer_valid, accel_valid, gyro_valid, brake_torque,
    imu_fresh), the arrays as lists of Python floats / bools, the form the step works on."""
    return (s.t, _floats(s.torque), _floats(s.omega), s.steer_wheel_angle, _floats(s.accel),
            _floats(s.gyro), _bools(s.torque_valid), _bools(s.omega_valid), s.steer_valid,
            s.accel_valid, s.gyro_valid, _floats(s.brake_torque), _bools(s.imu_fresh))


#: the all-missing sample a silent bus is stepped over as (``Strategy.step``)
NOTHING_ROW = (math.nan, NAN4, NAN4, math.nan, (math.nan,) * 3, (math.nan,) * 3, (False,) * 4,
               (False,) * 4, False, False, False, (0.0,) * 4, (False,) * 6)


# -- `Estimates` from a `VALUE_FIELDS` tuple, by name ------------------------------------------------
_INDEX = {name: i for i, name in enumerate(VALUE_FIELDS)}
_FLOAT_ARRAYS = ("fx", "fy", "fz", "slip", "fx_std", "fy_std", "fz_std", "slip_std")
_FLAG_ARRAYS = ("fx_valid", "fy_valid", "fz_valid", "slip_valid")


def _wheel_names(array: str) -> tuple[str, ...]:
    """'fy_std' -> ('fy_FL_std', ..., 'fy_RR_std'): an `Estimates` array's `VALUE_FIELDS` names."""
    quantity, _, suffix = array.partition("_")
    return tuple(f"{quantity}_{w}" + (f"_{suffix}" if suffix else "") for w in WHEELS)


_PER_WHEEL = {n for array in _FLOAT_ARRAYS + _FLAG_ARRAYS for n in _wheel_names(array)}
_SCALARS = tuple(n for n in VALUE_FIELDS if n not in _PER_WHEEL)
_take_floats = operator.itemgetter(*(_INDEX[n] for a in _FLOAT_ARRAYS for n in _wheel_names(a)))
_take_flags = operator.itemgetter(*(_INDEX[n] for a in _FLAG_ARRAYS for n in _wheel_names(a)))
_take_scalars = operator.itemgetter(*(_INDEX[n] for n in _SCALARS))


def estimates(v: tuple) -> Estimates:
    """`Estimates` from a `VALUE_FIELDS` tuple, by name: the per-wheel arrays are views of one
    float and one flag array (two arrays built instead of ten)."""
    out = np.array(_take_floats(v))
    flags = np.array(_take_flags(v), dtype=bool)
    arrays = {name: out[4 * i:4 * i + 4] for i, name in enumerate(_FLOAT_ARRAYS)}
    arrays.update({name: flags[4 * i:4 * i + 4] for i, name in enumerate(_FLAG_ARRAYS)})
    return Estimates(**dict(zip(_SCALARS, _take_scalars(v))), **arrays)


_F8, _B1 = np.dtype(float), np.dtype(bool)


def _floats(values) -> list[float]:
    """A sample's array as a list of Python floats (``np.asarray(values, float).tolist()``; an
    array of float64, what ingest gives, is listed directly)."""
    if type(values) is np.ndarray and values.dtype is _F8:
        return values.tolist()
    return np.asarray(values, float).tolist()


def _bools(values) -> list[bool]:
    """A sample's flags as a list of Python bools (``np.asarray(values, bool).tolist()``)."""
    if type(values) is np.ndarray and values.dtype is _B1:
        return values.tolist()
    return np.asarray(values, bool).tolist()
