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
    # a drivetrain other than in-wheel motors (`vehcan.estimators.drivetrain`): the axle motors'
    # torque at the shaft and each wheel's brake pressure, in the torque group
    "motor_torque_front": ("MotorTorques", "torque"), "motor_torque_rear": ("MotorTorques", "torque"),
    **{f"brake_pressure_{w}": ("MotorTorques", "pressure") for w in WHEELS},
    "brake_pressure_front": ("MotorTorques", "pressure"),
    "brake_pressure_rear": ("MotorTorques", "pressure"),
    "brake_pressure": ("MotorTorques", "pressure"),        # the master cylinder's, one for all
}
GROUPS = ("WheelSpeedsFront", "WheelSpeedsRear", "MotorTorques", "ImuAccel", "ImuRates", "Steering")

#: the brake pressures a car measures: per wheel, per axle, or the master cylinder's alone
BRAKE_INPUTS = {"wheel": tuple(f"brake_pressure_{w}" for w in WHEELS),
                "axle": ("brake_pressure_front", "brake_pressure_rear"),
                "master": ("brake_pressure",)}
#: the motor torque inputs of each drivetrain layout
MOTOR_INPUTS = {"in_wheel": tuple(f"drive_torque_{w}" for w in WHEELS),
                "front_axle": ("motor_torque_front",), "rear_axle": ("motor_torque_rear",)}
_ALL_TORQUE = frozenset(n for group in (BRAKE_INPUTS, MOTOR_INPUTS) for names in group.values()
                        for n in names)


def inputs_of(drivetrain: str, brakes: str = "wheel") -> tuple[str, ...]:
    """The inputs a car of that drivetrain layout has (each mapped or declared absent); its
    brake pressures as ``brakes`` says (an in-wheel car's motors brake: no pressures)."""
    own = MOTOR_INPUTS[drivetrain] + (BRAKE_INPUTS[brakes] if drivetrain != "in_wheel" else ())
    return tuple(n for n in INPUT_NAMES if n not in _ALL_TORQUE or n in own)

#: Inputs a car may lack by design with every estimate still given: a production ESC cluster has
#: yaw rate, a_x and a_y only. Without a_z the strategy takes g (a level road, no heave); without
#: the roll or pitch rate that plane runs on its model alone, its 1-sigma says so
#: (`vehcan.estimators.strategy`). Any other input declared absent leaves its group lost, as the
#: degradation table says.
MODELLED_WHEN_ABSENT = frozenset({"accel_z", "roll_rate", "pitch_rate"})
#: the production sensor set: an ESC cluster's yaw rate, a_x and a_y, and no other IMU channel
PRODUCTION_ABSENT = ("accel_z", "roll_rate", "pitch_rate")
