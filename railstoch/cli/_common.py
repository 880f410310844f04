"""Argument helpers shared by the commands."""

from __future__ import annotations

import math

import numpy as np

from .._errors import ParameterError, RailstochError
from .._validate import positive, shown
from ..quantities import csv_header  # noqa: F401 (the one CSV header style, here for the commands)
from ..scenario import default_scenario, load_scenario
from ..study import sweep
from ._warnings import quiet


#: Most values one ``--speeds`` or ``--vary`` range may hold [-].
MAX_VALUES = 10_000_000


def add_force_argument(parser):
    parser.add_argument(
        "--force", action="store_true",
        help="replace an existing non-empty output directory (one holding files only) as a whole",
    )


def add_scenario_argument(parser):
    parser.add_argument(
        "scenario", nargs="?", default=None, metavar="SCENARIO",
        help="scenario TOML file (SI units); the embedded default scenario if omitted",
    )


def scenario_from(args, speeds=None):
    """The one scenario of a command: its file, or the embedded default; with ``speeds`` [m/s]
    (a ``--speeds`` that replaces the file's) checked at those speeds, not at the file's."""
    path = args.scenario if hasattr(args, "scenario") else (args.scenarios[0] if args.scenarios else None)
    return default_scenario() if path is None else load_scenario(path, speeds=speeds)


def parse_values(text, name, unit):
    """Parse ``a,b,c`` or ``start:stop:step`` (stop included) into a tuple of floats.

    Examples
    --------
    >>> parse_values("10:40:10", "speeds", "m/s")
    (10.0, 20.0, 30.0, 40.0)
    >>> parse_values("5,7.5", "speeds", "m/s")
    (5.0, 7.5)
    """
    text = text.strip()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError
            start, stop, step = (float(p) for p in parts)
        else:
            values = tuple(float(p) for p in text.split(","))
            if not all(math.isfinite(v) for v in values):
                raise ValueError
            return values
    except ValueError:
        raise ParameterError(
            f"`{name}` must be 'a,b,c' or 'start:stop:step' [{unit}], got {shown(text)}"
        ) from None
    if not all(math.isfinite(v) for v in (start, stop, step)) or step <= 0 or stop < start:
        raise ParameterError(
            f"`{name}` range needs finite start <= stop and step > 0 [{unit}], got {shown(text)}"
        )
    span = (stop - start) / step
    if not math.isfinite(span) or span > MAX_VALUES:
        raise ParameterError(f"`{name}` range {shown(text)} has more than {MAX_VALUES} values [{unit}]")
    count = int(math.floor(span * (1 + 1e-12) + 1e-9)) + 1
    if count > MAX_VALUES:
        raise ParameterError(f"`{name}` range has {count} values [{unit}]; at most {MAX_VALUES}")
    return tuple(float(v) for v in start + step * np.arange(count))


def parse_speeds(text):
    """Speeds [m/s] from a ``--speeds`` argument, each > 0."""
    return tuple(positive("speeds", v, "m/s") for v in parse_values(text, "speeds", "m/s"))


def parse_names(text, name, known, *, always=()):
    """The names of a comma list such as ``--outputs u,T,M``, each one of ``known``, in order,
    without repeats, with the names ``always`` added at the end when missing.

    Examples
    --------
    >>> parse_names("u, T,u", "outputs", {"u": "m", "T": "N", "M": "N m"}, always=("M",))
    ('u', 'T', 'M')
    """
    names = [item.strip() for item in str(text).split(",") if item.strip()]
    for item in names:
        if item not in known:
            raise ParameterError(f"unknown `{name}` entry {shown(item)}; from {', '.join(known)}")
    return tuple(dict.fromkeys(names + list(always)))


def parse_vary(items, fields, unknown, *, refuse=None, validate=None):
    """``{field: values}`` from the ``--vary FIELD=VALUES`` arguments.

    ``fields`` maps the fields that may vary to their units; ``unknown(name)`` is the error
    for any other name. ``refuse(name)`` may raise for a field that exists but cannot vary,
    ``validate(name, values)`` for values out of range, before anything runs.
    """
    vary = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(f"--vary needs FIELD=VALUES, got {shown(item)}")
        if name == "speed":
            raise ParameterError("give the speeds [m/s] with --speeds, not --vary")
        if refuse is not None:
            refuse(name)
        if name not in fields:
            raise unknown(name)
        if name in vary:
            raise ParameterError(f"--vary {name} [{fields[name]}] is given twice")
        vary[name] = parse_values(text, name, fields[name])
        if validate is not None:
            validate(name, vary[name])
    return vary


def run_sweep_call(scenario, speeds, vary, args, outputs, sink, limit, messages):
    """:func:`railstoch.sweep` of a command's grid into ``sink`` (its warnings ``messages`` already
    reported), a Dask scheduler that cannot be used being one line naming ``--scheduler``."""
    try:
        with quiet(messages):
            sweep(scenario, speeds, vary, outputs=outputs, k=args.k, chunk_size=args.chunk_size, progress=None,
                  scheduler=args.scheduler, sink=sink, max_cases=limit)
    except RailstochError:
        raise
    except (OSError, TimeoutError, ValueError, MemoryError) as exc:  # e.g. a port that is no scheduler's
        if args.scheduler is None:
            raise
        raise ParameterError(f"--scheduler {shown(args.scheduler)}: cannot use the Dask scheduler "
                             f"({type(exc).__name__}: {exc})") from None
