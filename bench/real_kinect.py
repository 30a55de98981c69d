"""Real Kinect v2 recordings of other recorders solved, against what the recordings hold.

1. Every recording in ``tests/data/kinect`` (NTU RGB+D, KinectReader, Kinectron) through
   ``mocap solve REC -o OUT.bvh``: the solved joints against the recording's tracked
   joints after one rigid fit (median and p95 cm; goals 3 and 8), the root's distance
   from the hips across the floor (goal < 0.3 m) and its height (on the floor: 0), the
   farthest body joint from the hips (goal < 1.3 m), rotation channel steps over 90
   degrees in the BVH (goal 0), the stature ``mocap info`` gives, the tracked share, and
   seconds of solving per minute of recording, against ``mocap convert`` of the same
   output to BVH measured in the same run.
2. A folder of ``--clips`` NTU files (default 1000; windows of 60-103 frames cut from the
   real clip, each with 5 mm of noise) through ``mocap batch --format bvh --jobs 2``:
   clips/s (goal >= 20 on 2 cores), against the same batch converting the solved BVH
   files (the same frames) to BVH.

Run: ``python bench/real_kinect.py [--clips 1000]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from formats import bodies  # noqa: E402
from tests.conftest import reference_bvh_positions  # noqa: E402
from tests.test_recordings import NAMES, NTU, RECORDINGS, channel_jumps, kabsch  # noqa: E402

MOCAP = [sys.executable, "-m", "mocap_cli.cli"]
EXTRA: list = []  # more batch options (--no-feet)


def mocap(*args) -> float:
    t = time.perf_counter()
    r = subprocess.run([*MOCAP, *map(str, args)], capture_output=True, text=True)
    if r.returncode:
        raise SystemExit(f"mocap {' '.join(map(str, args))} failed:\n{r.stderr}")
    return time.perf_counter() - t


def measure(path: Path, folder: Path) -> dict:
    out = folder / (path.stem + ".bvh")
    solve_s = min(mocap("solve", path, "-o", out, "--force") for _ in range(2))
    convert_s = min(mocap("convert", out, "-o", folder / "again.bvh", "--force") for _ in range(2))
    names, world, _ = reference_bvh_positions(out)
    world = world / 100.0  # centimetres in the file
    root, hips = world[:, names.index("Root")], world[:, names.index("SpineBase")]
    body = [names.index(n) for n in NAMES]
    rec = bodies.read(path)
    times, cam, states, _, _ = rec.person(0)
    fps = 1.0 / float(np.median(np.diff(reference_bvh_times(out))))
    frames = np.clip(np.round((times - times[0]) * fps).astype(int), 0, len(world) - 1)
    exact = np.abs(frames / fps - (times - times[0])) < 1e-3
    f, j = np.nonzero((states == bodies.TRACKED) & exact[:, None])
    solved_at = world[frames[f], np.array(body)[j]]
    r, t = kabsch(cam[f, j], solved_at)
    err = np.linalg.norm(cam[f, j] @ r.T + t - solved_at, axis=-1) * 100
    info = json.loads(subprocess.run([*MOCAP, "info", out, "--json"], capture_output=True, text=True).stdout)
    duration = float(times[-1] - times[0])
    return {"median_cm": float(np.median(err)), "p95_cm": float(np.percentile(err, 95)),
            "root_across_m": float(np.linalg.norm((root - hips)[:, [0, 2]], axis=-1).max()),
            "root_height_m": float(np.abs(root[:, 1]).max()),
            "farthest_m": float(np.linalg.norm(world[:, body] - hips[:, None], axis=-1).max()),
            "jumps": channel_jumps(out), "stature_m": info["stature_m"],
            "tracked": float(np.mean(states == bodies.TRACKED)),
            "s_per_min": solve_s / duration * 60, "vs_convert": solve_s / convert_s}


def reference_bvh_times(path: Path) -> np.ndarray:
    text = path.read_text()
    frames = int(text.split("Frames:")[1].split()[0])
    step = float(text.split("Frame Time:")[1].split()[0])
    return np.arange(frames) * step


def corpus(folder: Path, clips: int, seed: int = 0) -> None:
    """``clips`` NTU files cut from the real clip (windows of 60-103 frames, 5 mm of noise)."""
    lines = NTU.read_text().split("\n")
    frames, i = [], 1
    for _ in range(int(lines[0])):
        n = int(lines[i])
        frames.append(lines[i:i + 1 + 27 * n])
        i += 1 + 27 * n
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True)
    for k in range(clips):
        n = int(rng.integers(60, len(frames) + 1))
        a = int(rng.integers(0, len(frames) - n + 1))
        out = [str(n)]
        for fr in frames[a:a + n]:
            out += fr[:3]
            for row in fr[3:28]:
                v = row.split()
                xyz = [float(x) + rng.normal(0, 0.005) for x in v[:3]]
                out.append(" ".join([*(f"{x:.7g}" for x in xyz), *v[3:]]))
            out += fr[28:]
        (folder / f"S001C001P001R001A{k:04d}.skeleton").write_text("\n".join(out) + "\n")


def batch_rate(src: Path, out: Path) -> float:
    r = subprocess.run([*MOCAP, "batch", src, "-o", out, "--format", "bvh", "--jobs", "2", *EXTRA], capture_output=True,
                       text=True)
    line = [ln for ln in r.stderr.splitlines() if "files/s" in ln][-1]
    return float(line.split(" files/s")[0].rsplit(" ", 1)[1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", type=int, default=1000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        print(f"{'recording':38} {'median':>6} {'p95':>5} {'root':>5} {'farth':>5} {'jumps':>5} {'tall':>5} "
              f"{'track':>5} {'s/min':>6} {'/conv':>5}")
        for path in RECORDINGS:
            m = measure(path, tmp)
            print(f"{path.name:38} {m['median_cm']:5.2f}c {m['p95_cm']:4.1f}c {m['root_across_m']:4.2f}m "
                  f"{m['farthest_m']:4.2f}m {m['jumps']:5d} {m['stature_m']:4.2f}m {100 * m['tracked']:4.0f}% "
                  f"{m['s_per_min']:6.2f} {m['vs_convert']:5.2f}")
        corpus(tmp / "ntu", args.clips)
        clips = batch_rate(tmp / "ntu", tmp / "solved")
        peer = batch_rate(tmp / "solved", tmp / "converted")
        print(f"batch of {args.clips} NTU clips on 2 processes: {clips:.1f} clips/s (goal >= 20); the same frames as "
              f"BVH converted: {peer:.1f} files/s; solving costs {peer / clips:.2f}x a conversion")


if __name__ == "__main__":
    main()
