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
    shown = 0  # items done so far (click calls item_show_func already when the bar opens)

    def rate(_item):
        secs = time.perf_counter() - start
        return f"{shown / secs:.1f} {unit}/s" if secs > 0 and shown else ""

    with click.progressbar(length=total, label=label, file=stream, show_eta=True,
                           item_show_func=rate if unit else None) as bar:
        def update(done: int) -> None:
            nonlocal shown
            bar.update(done - shown)
            shown = done

        yield update
