"""The estimators' kernels: interpreted and compiled give the same numbers, bit for bit
(vehcan.filters.jit), and the compiled fsum is math.fsum."""
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from vehcan.estimators.strategy import Strategy
from vehcan.estimators.types import SensorSample
from vehcan.estimators.velocity import _fsum_port
from vehcan.filters import jit

WHEELS = ("FL", "FR", "RL", "RR")
FIELDS = ("fx", "fy", "fz", "slip", "fy_std", "slip_std", "mass", "vx", "vx_baseline", "roll",
          "pitch", "fx_valid", "fy_valid", "fz_valid", "slip_valid", "vx_valid", "roll_valid")


def _strategy(compiled: bool) -> Strategy:
    was = jit.compiled_in_use()
    assert jit.use_compiled(compiled) == compiled
    try:
        return Strategy()
    finally:
        jit.use_compiled(was)


def test_compiled_kernels_give_the_interpreted_results_bit_for_bit(run_manoeuvre):
    c = run_manoeuvre("dlc-dry", 3).columns
    plain, fast = _strategy(False), _strategy(True)
    assert fast.lateral._kernel is not plain.lateral._kernel       # really two implementations
    rng = np.random.default_rng(3)
    for k in range(len(c["t"])):
        omega = np.array([c[f"omega_m_{w}"][k] for w in WHEELS])
        omega_valid = np.ones(4, bool)
        if k % 97 == 0:                                 # now and then a wheel drops out
            omega_valid[rng.integers(4)] = False
        sample = SensorSample(t=float(c["t"][k]), torque=np.array([c[f"T_m_{w}"][k] for w in WHEELS]),
                              omega=omega, omega_valid=omega_valid,
                              steer_wheel_angle=float(c["delta_sw_m"][k]),
                              accel=np.array([c["ax_m"][k], c["ay_m"][k], c["az_m"][k]]),
                              gyro=np.array([c["wx_m"][k], c["wy_m"][k], c["wz_m"][k]]),
                              gyro_valid=k % 389 != 0)
        a, b = plain.step(sample, 0.01), fast.step(sample, 0.01)
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=f"{name} at {k}")
    assert plain.lateral.resets == fast.lateral.resets and plain.slip.resets == fast.slip.resets


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False), max_size=6))
def test_the_fsum_port_is_math_fsum(values):
    assert _fsum_port(values) == math.fsum(values)


def test_the_fsum_port_on_cancelling_sums():
    for values in ([1e16, 1.0, -1e16], [0.1] * 4, [1.0, 1e-16, 1e-16, -1.0], [], [5e-324, 5e-324]):
        assert _fsum_port(list(values)) == math.fsum(values)
