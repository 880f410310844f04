"""Command-line interface: ``railstoch <command> …``.

User errors (bad file, bad value, unstable system, …) print one line on stderr,
write nothing on stdout and exit with status 2; there is never a traceback for them.
Each command lives in its own module of this package and registers itself in
:data:`COMMANDS`.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .._errors import RailstochError

__all__ = ["main", "UsageError"]

#: Modules of this package that define a command, in the order of ``--help``.
COMMANDS = ("analyze", "sweep", "simulate")


class UsageError(RailstochError):
    """The command line itself is wrong."""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one-line :class:`UsageError`."""

    def error(self, message):
        raise UsageError(f"{message} (see '{self.prog} --help')")


def build_parser():
    parser = _Parser(
        prog="railstoch",
        description="Random dynamic loads in a railway traction drive from vertical track unevenness.",
    )
    parser.add_argument("--version", action="version", version=f"railstoch {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def _version():
    from .. import __version__

    return __version__


def main(argv=None):
    """Entry point of the ``railstoch`` console script; returns the exit status."""
    try:
        args = build_parser().parse_args(argv)
        return args.run(args) or 0
    except RailstochError as exc:
        message = " ".join(str(exc).split())
        print(f"railstoch: error: {message}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader of stdout went away (``railstoch analyze --json | head``): stop quietly,
        # with the status of a process ended by SIGPIPE, and silence the flush at exit.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print("railstoch: interrupted", file=sys.stderr)
        return 130
