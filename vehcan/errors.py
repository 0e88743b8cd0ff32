"""vehcan's error classes: start-up and usage errors carry a message a person can act on."""


class VehcanError(Exception):
    """Base class of every error vehcan raises on purpose."""


def require_positive_fields(config) -> None:
    """Raise a `VehcanError` naming the first field of the dataclass ``config`` that is not a
    finite positive number (a bool is not one)."""
    import math
    from dataclasses import fields

    for f in fields(config):
        value = getattr(config, f.name)
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value) or value <= 0.0):
            raise VehcanError(f"{type(config).__name__}.{f.name} = {value!r} must be a positive number")
