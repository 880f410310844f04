"""Boundary checks shared by the parameter classes: each message names the quantity and its unit.

Also the shared pieces of every user-facing message: :func:`shown` formats a value
for a message (plain numbers, long values truncated), and :func:`numerical_guard`
turns a numerical library failure caused by extreme input (overflow, division by
zero, a singular or non-finite matrix) into a :class:`~railstoch.ParameterError`
naming what was being computed.
"""

import contextlib
import functools
import math
import numbers

import numpy as np

from ._errors import ParameterError, RailstochError

#: Longest text of a value echoed in a message [characters]; longer values are cut.
SHOWN_LENGTH = 60

#: Numerical failures that extreme but well-typed input can cause in NumPy, SciPy and
#: python-control: ArithmeticError covers OverflowError, ZeroDivisionError and
#: FloatingPointError; a plain ValueError is what ``math.sqrt`` of a variance rounded
#: below zero and SciPy's checks for non-finite matrices raise. railstoch's own errors
#: are ValueErrors too and pass through unchanged. A RuntimeWarning is one where the
#: caller made the libraries' warnings errors (the command line does).
NUMERICAL_ERRORS = (ArithmeticError, np.linalg.LinAlgError, ValueError, RuntimeWarning)


def shown(value, limit=SHOWN_LENGTH):
    """The text of ``value`` for an error message: numbers as plain floats, long texts cut.

    NumPy scalars are shown as the numbers they are (``nan``, not ``np.float64(nan)``);
    anything whose text is longer than ``limit`` characters is cut with its length.

    Examples
    --------
    >>> shown(np.float64("nan")), shown(-3.0), shown(10**400)
    ('nan', '-3.0', '1.000000e+400 (an integer beyond the float range)')
    >>> shown("x" * 1000, limit=24)
    "'xxxxxx… (1002 characters)"
    """
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        text = str(int(value)) if abs(int(value)) < 10**15 else _big_integer(int(value))
    elif isinstance(value, numbers.Real) and not isinstance(value, bool):
        text = repr(float(value))
    else:
        try:
            text = repr(value)
        except (RecursionError, ValueError):  # deeply nested, or an int too long to print
            text = f"<a nested {type(value).__name__}>"
    if "\n" in text:  # a multi-line repr (an array, a transfer function): the message stays one line
        text = " ".join(text.split())
    return clip(text, limit)


def clip(text, limit=SHOWN_LENGTH):
    """``text``, cut to about ``limit`` characters with its length if it is longer.

    Examples
    --------
    >>> clip("speeds"), clip("1," * 50, limit=30)
    ('speeds', '1,1,1,1,1,1,1… (100 characters)')
    """
    text = str(text)
    if len(text) > limit:
        text = f"{text[:max(limit - 17, 1)]}… ({len(text)} characters)"
    return text


def _big_integer(value):
    try:
        return f"{float(value):g}"
    except OverflowError:
        digits = len(str(abs(value))) if value.bit_length() < 10_000 else None
        if digits is None:
            return "an integer beyond the float range"
        mantissa = str(abs(value))
        sign = "-" if value < 0 else ""
        return f"{sign}{mantissa[0]}.{mantissa[1:7]}e+{digits - 1} (an integer beyond the float range)"


def _number(name, value, unit):
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"`{name}` must be a number [{unit}], got {shown(value)}")
    try:
        value = float(value)
    except OverflowError:  # an integer beyond the float range
        raise ParameterError(f"`{name}` must be finite [{unit}], got {shown(value)}") from None
    if not math.isfinite(value):
        raise ParameterError(f"`{name}` must be finite [{unit}], got {shown(value)}")
    return value


def finite(name, value, unit):
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    return _number(name, value, unit)


def positive(name, value, unit):
    """Return ``value`` as a float, or raise unless it is a finite number > 0."""
    value = _number(name, value, unit)
    if not value > 0:
        raise ParameterError(f"`{name}` must be > 0 [{unit}], got {shown(value)}")
    return value


def nonnegative(name, value, unit):
    """Return ``value`` as a float, or raise unless it is a finite number >= 0."""
    value = _number(name, value, unit)
    if value < 0:
        raise ParameterError(f"`{name}` must be >= 0 [{unit}], got {shown(value)}")
    return value


def count(name, value, *, minimum=1, unit="-"):
    """Return ``value`` as an int, or raise unless it is an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ParameterError(f"`{name}` must be an integer >= {minimum} [{unit}], got {shown(value)}")
    return int(value)


def instance(name, value, kind, description):
    """Return ``value``, or raise naming ``description`` unless it is a ``kind``."""
    if not isinstance(value, kind):
        raise ParameterError(f"`{name}` must be {description}, got {shown(value)} ({type(value).__name__})")
    return value


def real_array(name, value, unit, *, min_size=1, keep_shape=False):
    """``value`` as a 1-D float array of finite numbers, or a one-line error naming ``name``.

    Text, mappings, objects and integers beyond the float range are refused here, not by
    a ``TypeError`` or ``OverflowError`` from NumPy. With ``keep_shape`` the array keeps
    the shape of ``value`` (a number stays 0-d, for broadcasting), ``min_size`` does not
    apply, a bool is refused too, and the messages say "numbers" and "finite".

    Examples
    --------
    >>> real_array("height", [0.0, 1e-3], "m")
    array([0.   , 0.001])
    >>> real_array("height", "x", "m")
    Traceback (most recent call last):
    ...
    railstoch.ParameterError: `height` must be a 1-D array of at least 1 finite number [m], got 'x'
    >>> real_array("speed", [[10.0], [20.0]], "m/s", keep_shape=True).shape
    (2, 1)
    >>> real_array("speed", [10.0, float("inf")], "m/s", keep_shape=True)
    Traceback (most recent call last):
    ...
    railstoch.ParameterError: `speed` must be finite [m/s], got inf
    """
    if keep_shape:
        need = f"numbers [{unit}]"
        refused = (str, bytes, dict, bool)
    else:
        need = f"a 1-D array of at least {min_size} finite number{'s' if min_size != 1 else ''} [{unit}]"
        refused = (str, bytes, dict)
    if isinstance(value, refused) or value is None:
        raise ParameterError(f"`{name}` must be {need}, got {shown(value)}")
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f"`{name}` must be {need}, got {shown(value)}") from None
    if keep_shape:
        if not np.all(np.isfinite(array)):
            raise ParameterError(f"`{name}` must be finite [{unit}], got {shown(array[~np.isfinite(array)].ravel()[0])}")
        return array
    if array.ndim == 0:
        array = array.reshape(1)
    if array.ndim != 1 or array.size < min_size:
        raise ParameterError(f"`{name}` must be {need}, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ParameterError(f"`{name}` must be {need}, got {shown(array[~np.isfinite(array)][0])} among them")
    return array


def names_argument(name, value):
    """``value`` as a list of signal names (str), or a one-line error naming ``name``.

    Examples
    --------
    >>> names_argument("outputs", ("M", "T"))
    ['M', 'T']
    >>> names_argument("outputs", "M")
    Traceback (most recent call last):
    ...
    railstoch.ParameterError: `outputs` must be a sequence of signal names, e.g. ["M", "T"], got 'M'
    """
    wrong = ParameterError(f"`{name}` must be a sequence of signal names, e.g. [\"M\", \"T\"], got {shown(value)}")
    if isinstance(value, (str, bytes)) or value is None:
        raise wrong
    try:
        items = list(value)
    except TypeError:
        raise wrong from None
    if not all(isinstance(item, str) for item in items):
        raise wrong
    return items


def scenario_argument(value, name="scenario"):
    """Return ``value``, or raise naming ``name`` unless it is a :class:`~railstoch.Scenario`.

    The one check of every public function that takes a scenario: ``None`` or a dict
    gives this error, not an ``AttributeError`` from deep inside the model.

    Examples
    --------
    >>> scenario_argument(None)
    Traceback (most recent call last):
    ...
    railstoch.ParameterError: `scenario` must be a railstoch Scenario (load_scenario, default_scenario), got None (NoneType)
    """
    from .scenario import Scenario  # scenario imports the parameter classes, which import this module

    return instance(name, value, Scenario, "a railstoch Scenario (load_scenario, default_scenario)")


def _reason(exc):
    detail = clip(exc.args[-1] if exc.args else type(exc).__name__, 160)
    if isinstance(exc, np.linalg.LinAlgError):
        return f"a matrix is singular or not finite ({detail})"
    if isinstance(exc, ZeroDivisionError):
        return "a quantity underflows to zero and is then divided by"
    if isinstance(exc, ArithmeticError):
        return f"a quantity overflows the float range ({detail})"
    if isinstance(exc, RuntimeWarning):
        return f"a numerical routine reports trouble ({detail})"
    return f"a result is out of its domain or not finite ({detail})"


@contextlib.contextmanager
def numerical_guard(what):
    """Turn a numerical failure inside the block into a one-line :class:`~railstoch.ParameterError`.

    ``what`` says what was being computed (e.g. ``"the covariance at 30 [m/s]"``).
    Extreme but finite input (1e300, 1e-300) is what makes these libraries fail; the
    message says so, so that a unit mistake can be found.

    Examples
    --------
    >>> with numerical_guard("the test quantity"):
    ...     math.exp(1e300)
    Traceback (most recent call last):
    ...
    railstoch.ParameterError: cannot compute the test quantity: a quantity overflows the float range (math range error); check the values for extreme magnitudes (a unit mistake?)
    """
    try:
        yield
    except RailstochError:
        raise
    except NUMERICAL_ERRORS as exc:
        raise ParameterError(
            f"cannot compute {what}: {_reason(exc)}; check the values for extreme magnitudes (a unit mistake?)"
        ) from None


def guarded(what):
    """Decorator form of :func:`numerical_guard` for a public function."""
    def decorate(function):
        @functools.wraps(function)
        def wrapper(*args, **kwargs):
            with numerical_guard(what):
                return function(*args, **kwargs)
        return wrapper
    return decorate
