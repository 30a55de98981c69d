"""Long video work split into contiguous chunks solved in forked worker processes."""

from __future__ import annotations

import multiprocessing
import os

import numpy as np

_SHARED = None  # the items forked workers read their chunks from (inherited, not sent)


def _run_range(work, start: int, stop: int, *args):
    return work(_SHARED[start:stop], *args)


def chunked(work, items, *args, min_items: int = 240, workers: int | None = None):
    """``work(chunk, *args)`` over contiguous chunks of ``items`` in up to ``workers`` forked
    processes (default: the cores, at most 4), results in order as a list; one call in
    this process for fewer than ``min_items`` items (starting workers costs about a
    second) or where fork is missing. The workers inherit ``items`` (nothing is copied
    to them) and whatever the work loaded before the call."""
    global _SHARED
    from concurrent.futures import ProcessPoolExecutor

    workers = workers or min(4, os.cpu_count() or 1)
    if workers < 2 or len(items) < min_items or "fork" not in multiprocessing.get_all_start_methods():
        return [work(items, *args)]
    bounds = np.linspace(0, len(items), workers + 1).round().astype(int).tolist()
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as pool:
        _SHARED = items
        try:
            jobs = [pool.submit(_run_range, work, a, b, *args) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
            return [j.result() for j in jobs]
        finally:
            _SHARED = None
