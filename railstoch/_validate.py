"""Boundary checks shared by the parameter classes: each message names the quantity and its unit."""

import math
import numbers

from ._errors import ParameterError


def _number(name, value, unit):
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"`{name}` must be a number [{unit}], got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f"`{name}` must be finite [{unit}], got {value!r}")
    return value


def finite(name, value, unit):
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    return _number(name, value, unit)


def positive(name, value, unit):
    """Return ``value`` as a float, or raise unless it is a finite number > 0."""
    value = _number(name, value, unit)
    if not value > 0:
        raise ParameterError(f"`{name}` must be > 0 [{unit}], got {value!r}")
    return value


def nonnegative(name, value, unit):
    """Return ``value`` as a float, or raise unless it is a finite number >= 0."""
    value = _number(name, value, unit)
    if value < 0:
        raise ParameterError(f"`{name}` must be >= 0 [{unit}], got {value!r}")
    return value
