"""The scenario vocabulary's public API (what the campaign runner uses).

    Param, Family, FAMILIES       named, parametrised test families  (sim_ecu.families)
    Scenario and its parts        driver, road, payloads, tyres, sensors  (sim_ecu.scenario)
    run_scenario(scenario, seed)  plant + sensors -> SimResult

Example::

    from sim_ecu.scenarios import FAMILIES, run_scenario
    sc = FAMILIES["brake-in-turn-iso7975"].build(speed_kmh=70, mu=0.6, payload_kg=300,
                                                  payload_x=-1.9, payload_y=0.3)
    result = run_scenario(sc, seed=0)          # result.columns: the simulate() names + new ones
    row = sc.describe()                        # every parameter, flattened

See docs/plant.md, "Scenario vocabulary".
"""
from .families import COMMON, FAMILIES, Family, Param, linear_car, steer_for
from .params import Payload
from .scenario import (Driver, DriverPhase, MuZone, Road, Scenario, SlopePoint, SteerSegment, Tyres,
                       run_scenario, scenario_from_manoeuvre)
from .sensors import SensorModel, SensorNoise

__all__ = ["COMMON", "FAMILIES", "Family", "Param", "Scenario", "run_scenario", "Driver",
           "DriverPhase", "SteerSegment", "Road", "MuZone", "SlopePoint", "Tyres", "Payload",
           "SensorModel", "SensorNoise", "scenario_from_manoeuvre", "linear_car", "steer_for"]
