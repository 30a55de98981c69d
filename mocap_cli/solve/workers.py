"""Long video work split into contiguous chunks solved in worker processes."""

from __future__ import annotations

import multiprocessing
import os

import numpy as np


def chunked(work, items, *args, min_items: int = 240, workers: int | None = None, start: str = "fork"):
    """``work(chunk, *args)`` over contiguous chunks of ``items`` in up to ``workers``
    processes (default: the cores, at most 4), results in order as a list; one call in
    this process for fewer than ``min_items`` items (starting workers costs about a
    second) or where the ``start`` method is missing. Forked workers share whatever the
    work loaded before the call; ``spawn`` starts clean ones (for libraries that cannot
    start in a fork of a process that has run others' threads)."""
    from concurrent.futures import ProcessPoolExecutor

    workers = workers or min(4, os.cpu_count() or 1)
    if workers < 2 or len(items) < min_items or start not in multiprocessing.get_all_start_methods():
        return [work(items, *args)]
    bounds = np.linspace(0, len(items), workers + 1).round().astype(int)
    chunks = [items[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(start)) as pool:
        return list(pool.map(work, chunks, *[[a] * len(chunks) for a in args]))
