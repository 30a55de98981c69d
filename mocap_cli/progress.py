"""Progress on long work: a bar on a terminal, silence in pipes."""

from __future__ import annotations

import contextlib
import sys
import time

import click

MIN_ITEMS = 2000  # shorter jobs finish before a bar is worth drawing


@contextlib.contextmanager
def progress(label: str, total: int, stream=None, min_items: int = MIN_ITEMS, unit: str | None = None):
    """Yield ``update(done)`` for work of ``total`` items (frames, or ``unit``s).

    Draws a click progress bar with the time left on ``stream`` (stderr) only when it
    is a terminal and the job has ``min_items`` or more; otherwise ``update`` does
    nothing. With ``unit``, the bar also shows the rate (``unit``/s).
    """
    stream = stream or sys.stderr
    if total < min_items or not stream.isatty():
        yield lambda done: None
        return
    start = time.perf_counter()

    def rate(_item):
        secs = time.perf_counter() - start
        return f"{bar.pos / secs:.1f} {unit}/s" if unit and secs > 0 and bar.pos else ""

    with click.progressbar(length=total, label=label, file=stream, show_eta=True,
                           item_show_func=rate if unit else None) as bar:
        shown = 0

        def update(done: int) -> None:
            nonlocal shown
            bar.update(done - shown)
            shown = done

        yield update
