"""Error classes of the plant side. The CLI prints them as one line and exits non-zero."""


class SimEcuError(Exception):
    """Base class: a start-up or usage error with a message a person can act on."""


class ParameterError(SimEcuError):
    """A parameter or coefficient file is missing, malformed or has a wrong unit."""


class ManoeuvreError(SimEcuError):
    """An unknown manoeuvre or a malformed manoeuvre definition."""
