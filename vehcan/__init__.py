"""vehcan: vehicle-dynamics estimation (tyre forces, mass, velocity) as a CAN-bus service.

Never imports sim_ecu: the estimator sees only what a real car puts on the bus.
"""
__version__ = "0.1.0"
