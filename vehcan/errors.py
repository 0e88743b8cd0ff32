"""vehcan's error classes: start-up and usage errors carry a message a person can act on."""


class VehcanError(Exception):
    """Base class of every error vehcan raises on purpose."""
