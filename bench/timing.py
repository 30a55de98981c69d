"""Timing helpers the benchmarks share: the best of several runs, interleaved rounds."""

from __future__ import annotations

import time


def best(fn, repeat: int) -> float:
    """The shortest of ``repeat`` runs of ``fn()``, in seconds."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def interleaved(runs: dict, repeat: int) -> dict:
    """Best time of each callable, the rounds interleaved (machine noise hits every one alike)."""
    out = {name: float("inf") for name in runs}
    for _ in range(repeat):
        for name, fn in runs.items():
            out[name] = min(out[name], best(fn, 1))
    return out
