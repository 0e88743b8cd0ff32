"""Tuning of the mass estimator (`vehcan.estimators.mass`): a frozen, keyword-only dataclass, each
field with its unit and, where it is not obvious, the reason for its value; overridden from
[tuning.mass] of the configuration (`vehcan.config`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import VehcanError


@dataclass(frozen=True, kw_only=True)
class MassConfig:
    # Hz: the high-pass only has to remove what varies slowly: rolling resistance (constant), grade
    # (changes over ~100 m, i.e. > 10 s at these speeds), accelerometer bias (drifts over minutes);
    # drag is modelled. 0.1 Hz (time constant 1.6 s) keeps ~1.5 s of an acceleration step's new
    # level, three times the old 0.3 Hz: the noise variance and the relative weight of the pitch
    # transient at the step both fall with that length.
    highpass_hz: float = 0.1
    # Hz: well below the body's pitch resonance (~1.5-2 Hz), where the 1-DOF pitch observer and the
    # rigid-body balance are least right; an acceleration step's information lies below 1 Hz.
    lowpass_hz: float = 1.0
    min_speed: float = 2.0          # m/s, no update below
    start_speed: float = 2.0        # m/s, the band-pass (re)starts only above
    # s the straight-line conditions must hold before the band-pass restarts: the observer's lag
    # (2 zeta / w_n = 16 ms at 20 Hz) carries the steering phase's F_y sin(delta) into the first
    # samples after the wheels are straight; 0.1 s is six of those time constants.
    start_delay_s: float = 0.1
    baseline_s: float = 0.2         # s averaged for the band-pass's starting point (see step)
    max_lateral_accel: float = 0.5  # m/s^2
    max_yaw_rate: float = 0.05      # rad/s
    max_steer: float = 0.01         # rad, road-wheel
    max_slip: float = 0.15          # 1: beyond the friction peak the wheel is no longer in the linear range
    min_excitation: float = 0.05    # m/s^2, |band-passed a_x| below this carries no information
    gate_filter_hz: float = 1.0     # Hz: low-pass on yaw rate and a_y before the gates; the gyro's
                                    # 0.1 rad/s noise would otherwise trip a 0.05 rad/s gate at random
    prior_std: float = 400.0        # kg, 1-sigma of the nominal mass as a prior
    # kg, the least 1-sigma a restored estimate starts a restart with (`restore`): the saved value
    # is then worth about two longitudinal events of new data (one gives ~10 kg), so a wrong saved
    # value (another load, forged or replayed frames) is corrected within the journey instead of
    # being locked in by an RLS that does not forget; and it is published as not converged until
    # the new data confirms it.
    restore_std: float = 25.0
    # s: a gap in the inputs (a lost frame, a silent bus, an implausible reading) up to this long is
    # bridged: the band-pass holds its state and, once the inputs are back, goes on from there, so
    # an event whose step falls into the gap (the brake onset during a silent bus) still counts
    # (see step). Longer gaps restart it at the next straight-line phase.
    max_bridge_s: float = 1.0
    # s after an input returns before its samples are used again: the force observer restarts from
    # the measured speed and settles in ~4 / (zeta w_n) = 32 ms at 20 Hz; three times that
    bridge_settle_s: float = 0.1
    memory_s: float = math.inf      # s of updates, RLS forgetting time constant; inf: none
    max_extra: float = 700.0        # kg above nominal (the paper's saturation)
    max_less: float = 300.0         # kg below nominal
    converged_rel: float = 0.01     # 1, the estimate is converged while 1-sigma < this x mass
    release_updates_s: float = 0.25  # s of updates before the estimate replaces the prior: the
                                     # first few samples of an event swing the RLS, and the swing
                                     # would feed back through the vertical loads and radii
    restart_standstill_s: float = 30.0  # s below min_speed: a new journey, the payload may differ
    model_error: float = 0.001      # 1, relative 1-sigma of the errors that are not noise (docstring)

    def __post_init__(self) -> None:
        if not (0.01 <= self.highpass_hz < self.lowpass_hz <= 10.0):
            raise VehcanError("mass filter needs 0.01 <= highpass_hz < lowpass_hz <= 10 Hz")
        for name in ("min_speed", "start_speed", "start_delay_s", "baseline_s", "max_lateral_accel",
                     "max_yaw_rate", "max_steer", "max_slip", "min_excitation", "prior_std",
                     "max_extra", "max_less", "converged_rel", "restart_standstill_s",
                     "gate_filter_hz", "memory_s", "release_updates_s", "model_error",
                     "restore_std", "max_bridge_s", "bridge_settle_s"):
            if not getattr(self, name) > 0:
                raise VehcanError(f"mass config {name} must be positive")
