"""Several Kinects fused: accuracy against the truth and time, against each sensor alone.

Three virtual Kinects (``tests/kinect_room.py``: noise growing with depth, hidden joints
inferred and pulled, sides swapped while the performer's back is turned, dropouts, each
its own clock, start and place) record real optical mocap; the fused solve and each
sensor's own solve are compared with the truth after one rigid fit over the clip.

    python bench/fusion.py [--seconds 30] [--repeat 3]

Prints, per take: each sensor alone and fused (mean per joint, p95, frames with the sides
swapped; over the frames some sensor saw, as no fusion can know the others), the offsets'
error in frames, the fused / best-single error ratio (goal <= 0.7,
and <= 50 mm), and the fused solve's time as a ratio of one single-sensor solve measured
in the same run (goal: three 30 s recordings in <= 10 s).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mocap_cli.solve import fusion  # noqa: E402
from mocap_cli.solve.engine import ready  # noqa: E402
from mocap_cli.solve.recording import solve_recording  # noqa: E402
from mocap_cli.solve.take import to_origin  # noqa: E402
from tests.kinect_room import NAMES, ROOM, at, room_recordings, seen  # noqa: E402
from tests.test_fusion import error  # noqa: E402
from tests.test_recordings import kabsch  # noqa: E402
from timing import interleaved  # noqa: E402  (bench/timing.py)

TAKES = {"CMU 01_01 (jumps, turns)": ROOT / "tests/data/bvh/assimp_01_01.bvh",
         "Bandai-Namco dance": ROOT / "tests/data/bvh/bandai_dataset-1_dance-short_normal_001.bvh",
         "OptiTrack walk, 180 turn": ROOT / "tests/data/bvh/optitrack_turning_right_180.bvh"}


def joints(motion) -> np.ndarray:
    _, wp = motion.world()
    return wp[:, motion.skeleton.indices(NAMES)]


def p95(got, want, mask) -> float:
    got, want = got[mask], want[mask]
    r, t = kabsch(got.reshape(-1, 3), want.reshape(-1, 3))
    return float(np.percentile(np.linalg.norm(got @ r.T + t - want, axis=-1), 95))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="seconds of each take (default 30)")
    ap.add_argument("--repeat", type=int, default=3, help="timing runs, the best kept (default 3)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        for title, bvh in TAKES.items():
            folder = Path(d) / bvh.stem
            folder.mkdir()
            paths, recs, (tt, tp) = room_recordings(folder, bvh, args.seconds)
            print(f"{title}: {tt[-1]:.1f} s, three sensors of {', '.join(str(len(r['times'])) for r in recs)} frames")
            singles = []
            for k, path in enumerate(paths):
                m = ready(to_origin(solve_recording(path)))
                take_t = ROOM[k].start + m.times / (1 + ROOM[k].drift_ppm * 1e-6)
                want, mask = at(tt, tp, take_t), seen(recs, take_t)
                mean, swapped = error(joints(m), want, mask)
                singles.append(mean)
                print(f"  sensor {k} alone: mean {1000 * mean:.1f} mm, p95 {1000 * p95(joints(m), want, mask):.0f} mm, "
                      f"sides swapped in {swapped} of {mask.sum()} frames")
            fused = ready(to_origin(fusion.solve_fused(paths)))
            report = fused.meta["solve"]["body"]["fusion"]
            take_t = ROOM[0].start + report["start_s"] + fused.times
            want, mask = at(tt, tp, take_t), seen(recs, take_t)
            mean, swapped = error(joints(fused), want, mask)
            print(f"  fused: mean {1000 * mean:.1f} mm, p95 {1000 * p95(joints(fused), want, mask):.0f} mm, sides "
                  f"swapped in {swapped} of {mask.sum()} frames; {mean / min(singles):.2f} x the best sensor alone "
                  f"(goal <= 0.70, <= 50 mm)")
            for k in (1, 2):
                s = report["sensors"][k]
                print(f"  sensor {k}: offset error {(s['offset_s'] - ROOM[k].offset_to(ROOM[0])[0]) * 30:+.3f} frames, "
                      f"residual {s['residual_mm']:.1f} mm")
            best = interleaved({"one": lambda: solve_recording(paths[0]), "three": lambda: fusion.solve_fused(paths)},
                               args.repeat)
            one, three = best["one"], best["three"]
            print(f"  time: fused {three:.2f} s = {three / one:.1f} x one sensor's solve ({one:.2f} s) in this run "
                  f"(goal: three {args.seconds:g} s recordings in <= 10 s)")


if __name__ == "__main__":
    main()
