"""One module per box of the paper's Figure 1. Pure numerics: no CAN, no clock, no files.

Beside them: the learnt quantities (road friction, IMU offsets and noise, brake gain), the checks
(plausibility, supervisor, mass against the journey) and the strategy that wires them all.
"""
