"""The estimator's inputs by name, and the groups they travel in on vehcan's own bus.

Shared by the configuration (``[sensors] absent``), the signal map (`vehcan.can.signal_map`) and
the strategy. No imports: everything may use it.
"""
from __future__ import annotations

WHEELS = ("FL", "FR", "RL", "RR")

#: input name -> (group, quantity). A group is the vehcan input message the input travels in on
#: vehcan's own bus; the degradation table (`vehcan.degradation`) is written per group.
INPUT_NAMES: dict[str, tuple[str, str]] = {
    **{f"wheel_speed_{w}": ("WheelSpeedsFront" if w[0] == "F" else "WheelSpeedsRear", "wheel_speed")
       for w in WHEELS},
    **{f"drive_torque_{w}": ("MotorTorques", "torque") for w in WHEELS},
    "steering_wheel_angle": ("Steering", "angle"),
    "accel_x": ("ImuAccel", "acceleration"), "accel_y": ("ImuAccel", "acceleration"),
    "accel_z": ("ImuAccel", "acceleration"),
    "roll_rate": ("ImuRates", "angular_rate"), "pitch_rate": ("ImuRates", "angular_rate"),
    "yaw_rate": ("ImuRates", "angular_rate"),
}
GROUPS = ("WheelSpeedsFront", "WheelSpeedsRear", "MotorTorques", "ImuAccel", "ImuRates", "Steering")

#: Inputs a car may lack by design with every estimate still given: a production ESC cluster has
#: yaw rate, a_x and a_y only. Without a_z the strategy takes g (a level road, no heave); without
#: the roll or pitch rate that plane runs on its model alone, its 1-sigma says so
#: (`vehcan.estimators.strategy`). Any other input declared absent leaves its group lost, as the
#: degradation table says.
MODELLED_WHEN_ABSENT = frozenset({"accel_z", "roll_rate", "pitch_rate"})
#: the production sensor set: an ESC cluster's yaw rate, a_x and a_y, and no other IMU channel
PRODUCTION_ABSENT = ("accel_z", "roll_rate", "pitch_rate")
