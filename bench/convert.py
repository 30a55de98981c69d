"""Conversion speed, measured against peers in the same run.

1. Parse CMU 01_03 (3.4 MB, 4511 frames x 96 channels) with ``formats.read``
   (which also builds quaternions and FK-ready arrays), with bvh 0.3
   (``Bvh(text)``) and with bvhio (``readAsBvh``); print the ratios.
2. BVH -> USDC of the same file, frames per second.
3. ``.anim`` write and read of a long performer take (default 100,000
   frames of all 123 joints), frames per second.

Run: ``python bench/convert.py [--repeat 5] [--anim-frames 100000]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import formats  # noqa: E402
from formats import rotations as rot  # noqa: E402
from mocap_cli import skeletons  # noqa: E402
from formats.motion import Motion  # noqa: E402

CMU = ROOT / "tests" / "data" / "bvh" / "assimp_01_03.bvh"


def timed(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def peers(repeat):
    import bvh
    import bvhio

    runs = {
        "mocap formats.read": lambda: formats.read(CMU),
        "bvh 0.3 Bvh(text)": lambda: bvh.Bvh(CMU.read_text()),
        "bvhio readAsBvh": lambda: bvhio.readAsBvh(str(CMU)),
    }
    for fn in runs.values():  # warm imports and caches
        fn()
    results = {name: [] for name in runs}
    for _ in range(repeat):  # interleaved, so machine noise hits every parser alike
        for name, fn in runs.items():
            results[name].append(timed(fn, 1))
    return {name: statistics.median(v) for name, v in results.items()}


def long_take(frames: int) -> Motion:
    """A performer take with every joint animated (smooth random curves)."""
    sk = skeletons.performer()
    rng = np.random.default_rng(0)
    times = np.cumsum(rng.uniform(1 / 40, 1 / 25, frames))
    phase = rng.uniform(0, 2 * np.pi, (len(sk), 3))
    rots = np.empty((frames, len(sk), 4))
    for start in range(0, frames, 10000):
        t = times[start:start + 10000, None, None]
        rots[start:start + 10000] = rot.exp(0.4 * np.sin(1.7 * t + phase))
    trans = np.broadcast_to(sk.offsets, (frames, len(sk), 3)).copy()
    return Motion(sk, times, rots, trans, None, skeletons.performer_groups(sk), {"format": "bench"})


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--anim-frames", type=int, default=100_000)
    args = ap.parse_args()

    t = peers(args.repeat)
    ours = t["mocap formats.read"]
    print(f"Parsing {CMU.name} ({CMU.stat().st_size / 1e6:.1f} MB), median of {args.repeat}:")
    for name, secs in t.items():
        print(f"  {name:22s} {secs * 1e3:8.1f} ms   {secs / ours:5.1f}x our time")
    print(f"  speed-up vs bvh 0.3: {t['bvh 0.3 Bvh(text)'] / ours:.1f}x (goal 5x); "
          f"vs bvhio: {t['bvhio readAsBvh'] / ours:.1f}x (goal 8x)")

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        motion = formats.read(CMU)
        secs = timed(lambda: formats.write(d / "cmu.usdc", motion), 1)
        print(f"BVH -> USDC: {motion.frames} frames x {len(motion.skeleton)} joints in {secs:.2f} s "
              f"= {motion.frames / secs:,.0f} frames/s ({(d / 'cmu.usdc').stat().st_size / 1e6:.1f} MB)")

        take = long_take(args.anim_frames)
        path = d / "take.anim"
        secs = timed(lambda: formats.write(path, take), 1)
        size = path.stat().st_size / 1e6
        print(f".anim write: {take.frames:,} frames x {len(take.skeleton)} joints in {secs:.1f} s "
              f"= {take.frames / secs:,.0f} frames/s ({size:,.0f} MB)")
        secs = timed(lambda: formats.read(path), 1)
        print(f".anim read:  {take.frames:,} frames in {secs:.1f} s = {take.frames / secs:,.0f} frames/s "
              f"({size / secs:.0f} MB/s)")


if __name__ == "__main__":
    main()
