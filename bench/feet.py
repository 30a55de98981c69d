"""The feet step on long takes, against peers measured in the same run.

A 10-minute take (``--minutes``) is built by repeating a real walk (PyMO's AV_8Walk,
120 fps, 23 joints) and, at 30 fps, the performer retargeted from it (57 joints). Each goes
through ``mocap_cli.feet.feet`` on one core (goal: <= 10 s for 10 minutes), against, in the
same run, a Butterworth filter of the same take and the forward kinematics of every frame
(the floor of anything that looks at world poses).

Run: ``python bench/feet.py [--minutes 10] [--repeat 2]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import formats  # noqa: E402
from formats import skeletons  # noqa: E402
from mocap_cli import feet, steps  # noqa: E402
from timing import interleaved  # noqa: E402  (bench/timing.py)

WALK = ROOT / "tests" / "data" / "bvh" / "pymo_AV_8Walk.bvh"


def repeated(motion, minutes: float):
    """``motion`` repeated for ``minutes``, each copy walking on from where the last ended."""
    n = int(np.ceil(minutes * 60 / (motion.times[-1] - motion.times[0] + 1 / motion.fps)))
    rate = motion.fps
    root = int(np.flatnonzero(motion.skeleton.parents < 0)[0])
    step = motion.translations[-1, root] - motion.translations[0, root]
    step[1] = 0.0
    trans = np.tile(motion.translations, (n, 1, 1))
    trans[:, root] += np.repeat(np.arange(n), motion.frames)[:, None] * step
    frames = n * motion.frames
    return motion.replace(times=np.arange(frames) / rate, rotations=np.tile(motion.rotations, (n, 1, 1)),
                          translations=trans, confidence=np.tile(motion.confidence, (n, 1)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    walk = formats.read(WALK)
    takes = {"AV_8Walk, 120 fps": walk,
             "performer, 30 fps": steps.Retarget(skeletons.performer(face=False))(walk.resample(30.0))}
    print(f"{'take':22} {'frames':>7} {'feet s':>7} {'filter s':>8} {'FK s':>6} {'feet/filter':>11} {'feet/FK':>7}")
    for name, motion in takes.items():
        long = repeated(motion, args.minutes)
        filt = steps.Filter("butterworth")
        t = interleaved({"feet": lambda: feet.feet(long), "filter": lambda: filt(long), "fk": long.world},
                        args.repeat)
        print(f"{name:22} {long.frames:7d} {t['feet']:7.2f} {t['filter']:8.2f} {t['fk']:6.2f} "
              f"{t['feet'] / t['filter']:11.2f} {t['feet'] / t['fk']:7.2f}")
    print(f"goal: a {args.minutes:g}-minute take in <= {args.minutes:g} s on one core")


if __name__ == "__main__":
    main()
