"""Writing result directories all or nothing, and a plain progress bar.

Every command that writes files (``analyze --out``, ``simulate``, ``sweep``) stages
them in a temporary directory next to the target and moves them into place only
when all are complete, so that a user error or a failure leaves nothing partial.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import tempfile
from pathlib import Path

from ._errors import ParameterError

__all__ = ["check_output_directory", "staged_directory", "ProgressBar"]


def check_output_directory(directory, *, error=ParameterError):
    """Check that files can be written into ``directory``; return it as a Path.

    Raises ``error`` if ``directory`` exists and is not a directory, or if its
    parent does not exist.
    """
    target = Path(directory)
    if target.exists() and not target.is_dir():
        raise error(f"`--out` {target} exists and is not a directory")
    parent = target.absolute().parent
    if not parent.is_dir():
        raise error(f"`--out` {target}: the parent directory {parent} does not exist")
    return target


@contextlib.contextmanager
def staged_directory(directory, *, error=ParameterError):
    """Yield a staging directory whose files end up in ``directory``, all or nothing.

    On normal exit the staged files replace their namesakes in ``directory``
    (created if absent, with the usual permissions); on any exception the staging
    directory is removed and ``directory`` is left as it was. An ``OSError`` is
    reported as ``error`` naming ``--out``.
    """
    target = check_output_directory(directory, error=error)
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.absolute().parent))
        umask = os.umask(0)
        os.umask(umask)
        staging.chmod(0o777 & ~umask)  # mkdtemp makes it 0700; results are ordinary directories
    except OSError as exc:
        raise error(f"`--out` {target}: cannot create a directory there ({exc.strerror or exc})") from None
    try:
        yield staging
        if target.exists():
            for item in sorted(staging.iterdir()):
                os.replace(item, target / item.name)
            staging.rmdir()
        else:
            os.replace(staging, target)
    except OSError as exc:
        shutil.rmtree(staging, ignore_errors=True)
        raise error(f"`--out` {target}: cannot write the results ({exc.strerror or exc})") from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


class ProgressBar:
    """A one-line progress bar on stderr, shown only when stderr is a terminal.

    Parameters
    ----------
    total : int
        Number of items (steps, cases).
    label : str
        What is counted, e.g. ``"steps"``.
    enabled : bool, optional
        Force the bar on or off; by default on when the stream is a terminal.
    stream : file, optional
        Where to draw; ``sys.stderr`` by default.
    """

    def __init__(self, total, label, *, enabled=None, stream=None):
        self.stream = stream or sys.stderr
        isatty = getattr(self.stream, "isatty", lambda: False)
        self.enabled = isatty() if enabled is None else enabled
        self.total = max(int(total), 1)
        self.label = label
        self.done = 0
        self.shown = -1

    def update(self, count):
        self.done += count
        if not self.enabled:
            return
        percent = min(100, int(100 * self.done / self.total))
        if percent != self.shown:
            self.shown = percent
            bar = "#" * (percent * 30 // 100)
            self.stream.write(f"\r[{bar:<30}] {percent:3d} % of {self.total} {self.label}")
            self.stream.flush()

    def close(self):
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
