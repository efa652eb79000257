"""Progress bars of the long commands (sweep, video, figures, validate): tqdm on stderr.

Drawn only when stderr is a terminal unless asked for, with the count done, the rate and the
time left; nothing is printed otherwise, so logs and pipes stay clean.
"""

from __future__ import annotations

import sys
from typing import TextIO

__all__ = ["Bar", "FORMAT", "add_progress_flags"]

FORMAT = ("{desc}: {percentage:3.0f}%|{bar:24}| {n_fmt}/{total_fmt} {unit} "
          "[{elapsed} elapsed, {remaining} left, {rate_fmt}]")


class Bar:
    """A tqdm bar on stderr counting ``unit`` up to ``total``.

    Args:
      total: The count at the end.
      desc: What is counted, at the start of the line ("sweep", "video").
      unit: The unit, plural ("points", "frames").
      enabled: Draw at all; None: only if ``stream`` is a terminal.
      stream: Where to draw (default stderr).
    """

    def __init__(self, total: float, *, desc: str, unit: str, enabled: bool | None = None,
                 stream: TextIO | None = None):
        from tqdm import tqdm

        stream = sys.stderr if stream is None else stream
        if enabled is None:
            enabled = bool(getattr(stream, "isatty", lambda: False)())
        self.enabled = enabled
        self._bar = tqdm(total=total, desc=desc, unit=unit, file=stream, disable=not enabled, bar_format=FORMAT,
                         mininterval=0.1, dynamic_ncols=True, leave=True)

    def update(self, n: float = 1) -> None:
        """Counts ``n`` more done."""
        if self.enabled:
            self._bar.update(n)

    def set(self, done: float) -> None:
        """Sets the count done (a fraction of a unit shows a batch in progress)."""
        if self.enabled:
            self._bar.update(done - self._bar.n)
            if float(done).is_integer():
                self._bar.n = int(done)

    def write(self, line: str, *, file: TextIO | None = None) -> None:
        """Prints a line (stdout by default) without breaking the bar."""
        if self.enabled:
            self._bar.write(line, file=sys.stdout if file is None else file)
        else:
            print(line, file=sys.stdout if file is None else file)

    def close(self) -> None:
        self._bar.close()

    def __enter__(self) -> "Bar":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def add_progress_flags(parser) -> None:
    """Adds --progress / --no-progress to a subcommand (default: a bar only when stderr is a terminal)."""
    bar = parser.add_mutually_exclusive_group()
    bar.add_argument("--progress", dest="progress", action="store_true", default=None,
                     help="draw the progress bar even when stderr is not a terminal")
    bar.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
