"""Progress bars that redraw on a terminal and write a line now and then in a log.

Run outside a terminal (a log file, CI, ``python -m xview.results run``), a bar
that redraws at every update writes thousands of ``\\r`` frames into the log.
There the bars here redraw at most once a minute, and Lightning's once an epoch.
"""

from __future__ import annotations

import sys

from lightning.pytorch.callbacks import TQDMProgressBar

#: Seconds between two redraws of a bar in a log.
LOG_EVERY_S = 60.0


def interactive() -> bool:
    """Whether stderr, where the bars draw, is a terminal."""
    return bool(getattr(sys.stderr, "isatty", lambda: False)())


def bar(iterable=None, **kwargs):
    """A tqdm bar (its keywords), redrawn at most every :data:`LOG_EVERY_S` seconds where stderr is not a terminal."""
    from tqdm import tqdm

    if not interactive():
        kwargs.setdefault("mininterval", LOG_EVERY_S)
        kwargs.setdefault("ascii", True)
    return tqdm(iterable, **kwargs)


class ProgressBar(TQDMProgressBar):
    """Lightning's bar on a terminal (redrawn every ``refresh_rate`` batches); in a log, once at the end of each epoch."""

    def __init__(self, refresh_rate: int = 10, leave: bool = False):
        super().__init__(refresh_rate=refresh_rate if interactive() else 10**9, leave=leave)
