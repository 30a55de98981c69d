"""Files made to hurt, against honest files of the same size measured in the same run.

1. Every case of ``tests/hostile.py`` through ``mocap info`` in a child process: its
   peak resident memory against the goal (2x the case's bytes + 200 MB), and its
   time against ``mocap info`` of a valid file of the same format and about the
   same size (goal: no hostile case slower than its honest twin); where the case
   is hostile by its structure (100,000 nodes, 3,000 key sets), the twin has that
   structure too (the same nodes as siblings, the same channels keyed together).
2. A raw stream of ``--stream-mb`` (default 1024) MB with one bit flipped in one
   record's length field, read against the intact stream (goal: within 1.5x).

Run: ``python bench/hostile.py [--stream-mb 1024] [--cases NAME ...]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import formats  # noqa: E402
from formats import rawtake, skeletons  # noqa: E402
from tests import hostile  # noqa: E402
from timing import best  # noqa: E402  (bench/timing.py)

MB = 1 << 20


def child(args, base: Path) -> tuple[float, int, int]:
    """(seconds, peak resident bytes, exit code) of ``mocap ARGS`` in the limited child."""
    peak = base / "peak.txt"
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", hostile.RUNNER, *map(str, args)], capture_output=True,
                       env={**os.environ, "MOCAP_PEAK_FILE": str(peak)}, timeout=600)
    return time.perf_counter() - t, int(peak.read_text()) * 1024 if peak.exists() else 0, r.returncode


def honest(kind: str, size: int, folder: Path) -> Path:
    """A valid file of ``kind`` (its extension) of about ``size`` bytes, written by mocap."""
    if kind == "take":
        d = folder / "take"
        d.mkdir()
        (d / "glove-right.stream").write_bytes(hostile.stream_bytes(max(size // 96, 10), 64))
        (d / "take.json").write_text('{"status": "complete", "streams": {"glove-right": {}}}')
        return d
    per_frame = {"bvh": 1000, "anim": 6000, "gltf": 1400, "glb": 1000, "fbx": 700, "usda": 5000}[kind]
    sk = skeletons.performer() if kind == "anim" else skeletons.kinect_v2()
    frames = max(2, size // per_frame)
    motion = skeletons.rest_motion(sk, frames)
    rng = np.random.default_rng(0)
    from formats import rotations as rot

    motion = motion.replace(rotations=rot.exp(rng.normal(0, 0.2, (frames, len(sk), 3))))
    path = folder / f"honest.{kind}"
    formats.write(path, motion)
    return path


def flat_rig(folder: Path) -> Path:
    """gltf-deep-chain's honest twin of the same structure: its 100,000 joints as siblings."""
    import json

    src = hostile.build("gltf-deep-chain", folder)
    doc = json.loads(src.read_text())
    for j, n in enumerate(doc["nodes"]):
        n.pop("children", None)
        if j == 0:
            n["children"] = list(range(1, len(doc["nodes"])))
    src.write_text(json.dumps(doc))
    return src


def shared_times(folder: Path) -> Path:
    """gltf-sparse-times' honest twin: the same 3,000 channels, keyed at one set of times."""
    import json

    src = hostile.build("gltf-sparse-times", folder)
    doc = json.loads(src.read_text())
    for sampler in doc["animations"][0]["samplers"]:
        sampler["input"] = 1
    src.write_text(json.dumps(doc))
    return src


STRUCTURAL = {"gltf-deep-chain": flat_rig, "gltf-sparse-times": shared_times}


def kind_of(src: Path) -> str:
    return "take" if src.is_dir() else src.suffix.lstrip(".")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stream-mb", type=int, default=1024)
    ap.add_argument("--cases", nargs="*", default=list(hostile.CASES))
    a = ap.parse_args()
    print(f"{'case':28s} {'size MB':>8s} {'peak MB':>8s} {'goal MB':>8s} {'secs':>6s} {'honest':>7s} {'ratio':>6s}")
    worst = 0.0
    for name in a.cases:
        with tempfile.TemporaryDirectory() as d:
            base = Path(d)
            src = hostile.build(name, base)
            size = sum(f.stat().st_size for f in (base / "case").rglob("*") if f.is_file() and not f.is_symlink())
            secs, peak, code = child(["info", src], base)
            assert code == 2, f"{name}: exit {code}"
            (base / "honest").mkdir()
            twin = STRUCTURAL[name](base / "honest") if name in STRUCTURAL else honest(kind_of(src), size,
                                                                                        base / "honest")
            ref = min(child(["info", twin], base)[0] for _ in range(2))
            goal = 2 * size + 200 * MB
            worst = max(worst, secs / ref)
            print(f"{name:28s} {size / MB:8.2f} {peak / MB:8.0f} {goal / MB:8.0f} {secs:6.2f} {ref:7.2f} "
                  f"{secs / ref:6.2f}{'  OVER' if peak > goal else ''}")
    print(f"slowest hostile case against its honest twin: {worst:.2f}x (goal <= 1)")
    with tempfile.TemporaryDirectory() as d:
        payload = 100_000  # a colour frame's size
        records = a.stream_mb * MB // (payload + 32)
        intact, damaged = Path(d) / "intact.stream", Path(d) / "damaged.stream"
        intact.write_bytes(hostile.stream_bytes(records, payload))
        damaged.write_bytes(hostile.stream_bytes(records, payload, flip=records // 3))
        t_intact = best(lambda: rawtake.read_stream(intact), 2)
        t_damaged = best(lambda: rawtake.read_stream(damaged), 2)
        s = rawtake.read_stream(damaged)
        print(f"raw stream of {a.stream_mb} MB ({records} records): intact {t_intact:.2f} s, one flipped length bit "
              f"{t_damaged:.2f} s = {t_damaged / t_intact:.2f}x (goal <= 1.5); {len(s.payloads)} records read, "
              f"{s.skipped_records} skipped")


if __name__ == "__main__":
    main()
