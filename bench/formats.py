"""Every format's speed, size and memory, measured against peers in the same run.

1. BVH parsing of CMU 01_03 (3.4 MB, 4,511 frames): ``formats.read`` against
   bvh 0.3 (``Bvh(text)``), bvhio (``readAsBvh``) and the floor, a bare numpy
   split of the MOTION block into floats.
2. Read and write of every format on one motion (CMU 01_03 retargeted onto the
   performer: 4,511 frames x 123 joints), best of ``--repeat``, interleaved so
   machine noise hits every format alike; ``.anim`` against the BVH reader and
   writer (goal: <= 1.5x both).
3. File sizes against the payload a consumer needs (frames x joints x 32 B:
   a quatf, a float3 and a float confidence; goal for ``.usdc``: <= 1.3x).
4. Peak memory (the child process's max RSS) of ``mocap convert`` of a long
   performer ``.anim`` (``--long-frames``, default 27,000) to BVH, against the
   take's ``Motion`` arrays (goal: <= 2x of them + 200 MB), and of ``mocap
   filter`` of it.

Run: ``python bench/formats.py [--repeat 3] [--long-frames 27000]``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import formats  # noqa: E402
from formats import skeletons  # noqa: E402
from mocap_cli.retarget import retarget  # noqa: E402
from timing import interleaved  # noqa: E402  (bench/timing.py)

CMU = ROOT / "tests" / "data" / "bvh" / "assimp_01_03.bvh"
EXTS = ("anim", "bvh", "usda", "usdc")


def numpy_floor(path: Path) -> None:
    """The least a BVH reader must do: split the MOTION block into floats."""
    text = path.read_bytes()
    block = text[text.index(b"Frame Time:"):].split(b"\n", 1)[1]
    np.array(block.split(), dtype=np.float64)


def bvh_peers(repeat: int) -> None:
    import bvh
    import bvhio

    runs = {"mocap formats.read": lambda: formats.read(CMU), "numpy split floor": lambda: numpy_floor(CMU),
            "bvh 0.3 Bvh(text)": lambda: bvh.Bvh(CMU.read_text()), "bvhio readAsBvh": lambda: bvhio.readAsBvh(str(CMU))}
    t = interleaved(runs, repeat)
    ours = t["mocap formats.read"]
    print(f"1. Parsing {CMU.name} ({CMU.stat().st_size / 1e6:.1f} MB), best of {repeat}:")
    for name, secs in t.items():
        print(f"   {name:22s} {secs * 1e3:8.1f} ms   {secs / ours:5.2f}x our time")


def per_format(motion, d: Path, repeat: int) -> None:
    paths = {ext: d / f"m.{ext}" for ext in EXTS}
    writes = interleaved({ext: (lambda p=p: formats.write(p, motion)) for ext, p in paths.items()}, repeat)
    reads = interleaved({ext: (lambda p=p: formats.read(p)) for ext, p in paths.items()}, repeat)
    payload = motion.frames * len(motion.skeleton) * 32
    print(f"2./3. One motion, {motion.frames:,} frames x {len(motion.skeleton)} joints (payload "
          f"{payload / 1e6:.1f} MB), best of {repeat}:")
    print(f"   {'format':6s} {'read':>9s} {'write':>9s} {'read/bvh':>9s} {'write/bvh':>9s} {'MB':>7s} {'/payload':>9s}")
    for ext in EXTS:
        size = paths[ext].stat().st_size
        print(f"   {ext:6s} {reads[ext]:8.3f}s {writes[ext]:8.3f}s {reads[ext] / reads['bvh']:8.2f}x "
              f"{writes[ext] / writes['bvh']:8.2f}x {size / 1e6:7.1f} {size / payload:8.2f}x")
    print("   goals: .anim read and write <= 1.5x BVH's; .usdc <= 1.3x the payload")


def long_anim(motion, frames: int, path: Path) -> int:
    """``motion`` repeated to ``frames`` frames, written as .anim; the bytes of its Motion arrays."""
    reps = -(-frames // motion.frames)
    idx = np.tile(np.arange(motion.frames), reps)[:frames]
    step = float(np.median(np.diff(motion.times)))
    long = motion.replace(times=np.arange(frames) * step, rotations=motion.rotations[idx],
                          translations=motion.translations[idx], confidence=motion.confidence[idx])
    formats.write(path, long)
    back = formats.read(path)
    return back.rotations.nbytes + back.translations.nbytes + back.confidence.nbytes + back.times.nbytes


def max_rss(code: str) -> int:
    """Peak resident memory (bytes) of a child Python running ``code``: its VmHWM (the
    child's own high-water mark; ru_maxrss would count the parent's from before exec)."""
    report = "\nprint([l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1])"
    out = subprocess.run([sys.executable, "-c", code + report], check=True, capture_output=True, text=True)
    return int(out.stdout.split()[-1]) * 1024  # kB


def retimed(source: Path, path: Path, how: str) -> None:
    """``source`` with its times printed to 6 decimals (``six``: what a recorder with a
    real clock writes) or moved by 3 ms of jitter (``jitter``: truly irregular)."""
    import re

    text = source.read_text()
    times = np.array([float(t) for t in re.findall(r"time:([0-9.]+)", text)])
    if how == "jitter":
        times = np.sort(times + np.random.default_rng(0).normal(0.0, 0.003, len(times)))
    new = iter(f"time:{t:.6f}" for t in times)
    path.write_text(re.sub(r"time:[0-9.]+", lambda _: next(new), text))


def peak_memory(motion, frames: int, d: Path) -> None:
    source, target = d / "long.anim", d / "long.bvh"
    arrays = long_anim(motion, frames, source)
    interpreter = max_rss("import numpy, scipy, formats.anim, formats.bvh, mocap_cli.cli")
    print(f"4. mocap convert of a {frames:,}-frame .anim ({source.stat().st_size / 1e6:.0f} MB) -> BVH; Motion "
          f"arrays {arrays / 1e6:.0f} MB; interpreter with numpy, scipy and the formats {interpreter / 1e6:.0f} MB")
    for how in ("exact", "six", "jitter"):
        src = source if how == "exact" else d / f"long_{how}.anim"
        if how != "exact":
            retimed(source, src, how)
        t = time.perf_counter()
        peak = max_rss("from mocap_cli.cli import main\ntry:\n    main(['convert', %r, %r, '--force'])\n"
                       "except SystemExit:\n    pass" % (str(src), str(target)))
        secs = time.perf_counter() - t
        if not target.exists():
            raise SystemExit("the conversion failed")
        what = {"exact": "times as written", "six": "times to 6 decimals (regular within 1 % of a frame)",
                "jitter": "3 ms of clock jitter (irregular: resampled in blocks)"}[how]
        print(f"   {what}: {secs:.1f} s, peak RSS {peak / 1e6:.0f} MB, peak / (2 x arrays + 200 MB) = "
              f"{peak / (2 * arrays + 200e6):.2f} (goal <= 1); (peak - interpreter) / arrays = "
              f"{(peak - interpreter) / arrays:.2f}")
        target.unlink()
    t = time.perf_counter()
    peak = max_rss("from mocap_cli.cli import main\ntry:\n    main(['filter', %r, '-o', %r, '--method', 'savgol'])\n"
                   "except SystemExit:\n    pass" % (str(source), str(d / "smooth.anim")))
    print(f"   mocap filter --method savgol of it: {time.perf_counter() - t:.1f} s, peak RSS {peak / 1e6:.0f} MB "
          f"({(peak - interpreter) / arrays:.2f}x the arrays above the interpreter)")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--long-frames", type=int, default=27_000)
    args = ap.parse_args()
    bvh_peers(args.repeat)
    motion = retarget(formats.read(CMU), skeletons.performer())
    with tempfile.TemporaryDirectory() as d:
        per_format(motion, Path(d), args.repeat)
        peak_memory(motion, args.long_frames, Path(d))


if __name__ == "__main__":
    main()
