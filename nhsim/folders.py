"""What an output folder already holds: a command refuses to mix its files into another's.

``nhsim run`` writes a run folder (``metrics.json``, ``trajectory.npz``, ``plot.png``, ...),
``nhsim sweep`` a sweep folder (``results.csv``, ``sweep.json``, ``drift_vs_*.png``), ``nhsim
figures`` its figures. A sweep or figures into a run folder (or the other way round) would leave a
folder whose files describe different things; it is refused before any work, in one line.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["KINDS", "RUN_FILES", "SWEEP_FILES", "check_output_folder", "kind_of"]

RUN_FILES = ("metrics.json", "trajectory.npz")  # the files that make a folder a run's
SWEEP_FILES = ("sweep.json", "results.csv")  # the files that make a folder a sweep's
KINDS = {"run": RUN_FILES, "sweep": SWEEP_FILES}


def kind_of(path: str | os.PathLike) -> tuple[str, str] | None:
    """(kind, the file that shows it) of what ``path`` holds: "run" or "sweep"; None for a folder
    that holds neither (or does not exist, or is no folder)."""
    path = Path(path)
    if not path.is_dir():
        return None
    for kind, files in KINDS.items():
        for name in files:
            if os.path.lexists(path / name):
                return kind, name
    return None


def check_output_folder(path: str | os.PathLike, *, command: str, flag: str = "--out") -> None:
    """Refuses an output folder that holds another command's output, before any work runs.

    Args:
      path: The output folder (it need not exist).
      command: What is about to write there: "run", "sweep" or "figures"; a folder of its own
        kind is fine (a run replaces a run, a sweep resumes a sweep).
      flag: How the message names the folder (the CLI option).

    Raises:
      ValueError: one line naming the folder, what it holds and what to do.
    """
    found = kind_of(path)
    if found is None or found[0] == command:
        return
    kind, name = found
    raise ValueError(f"{flag} {path} holds a {kind} ({name}): nhsim {command} would mix its files into it; "
                     "give another folder")
