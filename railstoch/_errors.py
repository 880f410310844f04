"""Exception hierarchy of railstoch.

Every error a user can cause derives from :class:`RailstochError`, itself a
:class:`ValueError`, and its message names the offending quantity with its unit,
so that the command-line tool can print it as a single line.
"""

__all__ = [
    "RailstochError",
    "ParameterError",
    "SpectrumError",
    "SignalError",
    "StabilityError",
    "ScenarioError",
]


class RailstochError(ValueError):
    """Base class of every error caused by the user's input."""


class ParameterError(RailstochError):
    """A physical parameter is out of its admissible range."""


class SpectrumError(RailstochError):
    """A track spectrum is unknown, ill-formed or not realisable."""


class SignalError(RailstochError):
    """A model does not honour the signal-name contract."""


class StabilityError(RailstochError):
    """The linear system is not asymptotically stable, so it has no stationary state."""


class ScenarioError(RailstochError):
    """A scenario file or its contents are invalid."""
