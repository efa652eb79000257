"""Progress bars of the long commands (sweep, video, figures, validate): tqdm on stderr.

Drawn only when stderr is a terminal unless asked for, with the count done, the rate and the
time left; nothing is printed otherwise, so logs and pipes stay clean. The count done and the
total are written alike: whole things (points, frames, figures) as whole numbers, the count done
rounded down (a batch in progress moves the bar, not the count); a float total (simulated
seconds) and the count done with the same decimals, e.g. "1.3/2.5 s".
"""

from __future__ import annotations

import math
import sys
from typing import TextIO

__all__ = ["Bar", "FORMAT", "add_progress_flags", "count_text", "decimals"]

FORMAT = ("{desc}: {percentage:3.0f}%|{bar:24}| {count} {unit} "
          "[{elapsed} elapsed, {remaining} left, {rate_fmt}]")


def decimals(total: float) -> int | None:
    """Decimals a count of ``total`` is written with: None for whole things (an int total), else
    those of ``total`` (at least 1, at most 3)."""
    if isinstance(total, int):
        return None
    for d in (1, 2, 3):
        if abs(round(total, d) - total) < 1e-9 * max(1.0, abs(total)):
            return d
    return 3


def count_text(done: float, total: float) -> str:
    """"DONE/TOTAL" as the bar writes it: e.g. 3/16 (whole things), 1.3/2.5 (seconds)."""
    d = decimals(total)
    if d is None:
        return f"{math.floor(done + 1e-9):d}/{total:d}"
    shown = math.floor(done * 10 ** d + 1e-6) / 10 ** d  # rounded down: never more done than is
    return f"{shown:.{d}f}/{total:.{d}f}"


class Bar:
    """A tqdm bar on stderr counting ``unit`` up to ``total``.

    Args:
      total: The count at the end: an int counts whole things, a float a quantity (seconds).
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
        self.total = total

        class _Counted(tqdm):
            @property
            def format_dict(inner):  # noqa: N805 - tqdm's instance
                d = super().format_dict
                return {**d, "count": count_text(d["n"], total)}

        self._bar = _Counted(total=total, desc=desc, unit=unit, file=stream, disable=not enabled, bar_format=FORMAT,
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
