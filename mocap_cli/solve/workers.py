"""Long video work split into contiguous chunks solved in forked worker processes."""

from __future__ import annotations

import multiprocessing
import os

import numpy as np

_SHARED = None  # the items forked workers read their chunks from (inherited, not sent)
_DONE = None  # items done, counted across the workers (a shared integer), or
_REPORT = None  # the progress callback of work done in this process


def advance(n: int = 1) -> None:
    """Count ``n`` more items done, for the progress of ``chunked``'s caller."""
    if _DONE is not None:
        with _DONE.get_lock():
            _DONE.value += n
    elif _REPORT is not None:
        _REPORT(n)


def _run_range(work, start: int, stop: int, *args):
    return work(_SHARED[start:stop], *args)


def chunked(work, items, *args, min_items: int = 240, workers: int | None = None, progress=None):
    """``work(chunk, *args)`` over contiguous chunks of ``items`` in up to ``workers`` forked
    processes (default: the cores, at most 4), results in order as a list; one call in
    this process for fewer than ``min_items`` items (starting workers costs about a
    second) or where fork is missing. The workers inherit ``items`` (nothing is copied
    to them) and whatever the work loaded before the call. ``progress(done)`` hears of
    the items the work counts with ``advance``."""
    global _SHARED, _DONE, _REPORT
    from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait

    workers = workers or min(4, os.cpu_count() or 1)
    done = 0

    def report(n):
        nonlocal done
        done += n
        if progress:
            progress(done)

    if workers < 2 or len(items) < min_items or "fork" not in multiprocessing.get_all_start_methods():
        _REPORT = report
        try:
            return [work(items, *args)]
        finally:
            _REPORT = None
    bounds = np.linspace(0, len(items), workers + 1).round().astype(int).tolist()
    ctx = multiprocessing.get_context("fork")
    with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        _SHARED, _DONE = items, ctx.Value("q", 0)
        try:
            jobs = [pool.submit(_run_range, work, a, b, *args) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
            while True:
                finished, pending = wait(jobs, timeout=0.5, return_when=FIRST_EXCEPTION)
                if progress:
                    progress(_DONE.value)
                if not pending or any(j.exception() for j in finished):
                    break
            return [j.result() for j in jobs]
        finally:
            _SHARED = _DONE = None
