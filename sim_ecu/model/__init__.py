"""The 14-DOF vehicle: state layout, right-hand side and fixed-step integration."""
from .state import S, O, U_IN, N_STATES, N_OUT, N_INPUTS
from .rhs import f, evaluate

__all__ = ["S", "O", "U_IN", "N_STATES", "N_OUT", "N_INPUTS", "f", "evaluate"]
