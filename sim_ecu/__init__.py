"""sim_ecu: the plant (14-DOF vehicle, Magic Formula tyres, sensors, manoeuvres) and its ECU.

The plant never uses vehcan's estimators or models; only test-bench code (validation, HIL scoring)
runs vehcan, as the device under test.
"""
__version__ = "0.1.0"
