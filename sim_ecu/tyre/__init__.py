"""Magic Formula 6.1 tyre (steady-state combined slip) and its transient contact-patch model."""
from .mf61 import mf_forces, rolling_resistance_moment, effective_rolling_radius

__all__ = ["mf_forces", "rolling_resistance_moment", "effective_rolling_radius"]
