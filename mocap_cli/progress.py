"""Progress on long work: a bar on a terminal, silence in pipes."""

from __future__ import annotations

import contextlib
import sys

import click

MIN_ITEMS = 2000  # shorter jobs finish before a bar is worth drawing


@contextlib.contextmanager
def progress(label: str, total: int, stream=None):
    """Yield ``update(done)`` for work of ``total`` items (frames).

    Draws a click progress bar on ``stream`` (stderr) only when it is a
    terminal and the job is long; otherwise ``update`` does nothing.
    """
    stream = stream or sys.stderr
    if total < MIN_ITEMS or not stream.isatty():
        yield lambda done: None
        return
    with click.progressbar(length=total, label=label, file=stream) as bar:
        shown = 0

        def update(done: int) -> None:
            nonlocal shown
            bar.update(done - shown)
            shown = done

        yield update
