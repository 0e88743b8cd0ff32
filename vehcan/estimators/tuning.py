"""The [tuning.<module>] sections of the configuration: which dataclass each one overrides."""
from __future__ import annotations

from .brake_gain import BrakeGainConfig
from .friction import FrictionConfig
from .imu_bias import ImuBiasConfig
from .lateral_force import LateralForceConfig
from .longitudinal_force import ForceObserverConfig
from .mass_config import MassConfig
from .plausibility import PlausibilityConfig
from .roll_pitch import AngleObserverConfig
from .sensor_noise import SensorNoiseConfig
from .slip import SlipConfig
from .mass_check import MassCheckConfig
from .supervisor import SupervisorConfig
from .velocity import VelocityConfig
from .velocity_aided import AidedVelocityConfig

TUNING_SECTIONS = {"longitudinal_force": ForceObserverConfig, "roll_pitch": AngleObserverConfig,
                   "mass": MassConfig, "slip": SlipConfig, "velocity": VelocityConfig,
                   "velocity_aided": AidedVelocityConfig,
                   "lateral_force": LateralForceConfig, "plausibility": PlausibilityConfig,
                   "sensor_noise": SensorNoiseConfig, "imu_bias": ImuBiasConfig,
                   "brake_gain": BrakeGainConfig, "friction": FrictionConfig,
                   "supervisor": SupervisorConfig, "mass_check": MassCheckConfig}
