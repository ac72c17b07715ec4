"""Progress of long loops, reported through a callback that the caller fills.

Numerical code takes ``progress: ProgressCallback | None`` and calls it as
``progress(done, total)`` after each unit of work; it never draws anything itself. The
command line passes a tqdm bar (:func:`workbench.cli.common.progress_bar`).

Examples
--------
>>> seen = []
>>> report(lambda done, total: seen.append((done, total)), 2, 5)
>>> report(None, 3, 5)  # no callback: nothing happens
>>> seen
[(2, 5)]
"""

from __future__ import annotations

from typing import Callable, Optional

__all__ = ["ProgressCallback", "report"]

#: ``progress(done, total)``: ``done`` units of ``total`` finished.
ProgressCallback = Callable[[int, int], None]


def report(progress: Optional[ProgressCallback], done: int, total: int) -> None:
    """Call ``progress(done, total)`` if there is a callback."""
    if progress is not None:
        progress(done, total)
