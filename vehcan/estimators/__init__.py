"""One module per box of the paper's Figure 1. Pure numerics: no CAN, no clock, no files.

Landed so far: the longitudinal-force observer and the roll / pitch angle observers. The vertical,
lateral, mass, slip and velocity modules and the strategy that wires them are still to come (issue 3).
"""
