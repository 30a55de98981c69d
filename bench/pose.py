"""A body from Kinect colour + depth: how fast a take solves, against real time.

Records ``--seconds`` (default 60) of the simulated colour + depth Kinect with the real
recorder (``mocap record --simulate --kinect-mode rgbd``: 1920 x 1080 colour and
512 x 424 depth at 30 Hz), then times ``mocap solve`` of it (MediaPipe Pose in worker
processes, each landmark lifted with the registered depth, the Kinect body solver) and
prints the solve's time as a fraction of the take's duration (goal: <= 1, real time
or faster, on the 2-core machine), with the pose step's per-frame cost measured in the
same run in one process for comparison.

Run: ``python bench/pose.py [--seconds 60]`` (needs the ``pose`` extra).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0)
    args = ap.parse_args()
    mocap = [sys.executable, "-m", "mocap_cli.cli"]
    with tempfile.TemporaryDirectory() as d:
        take = Path(d) / "rgbd"
        subprocess.run(mocap + ["record", "-o", str(take), "--simulate", "--kinect-mode", "rgbd",
                                "--duration", str(args.seconds)], check=True, capture_output=True)
        from devices import freenect2
        from formats import rawtake
        from mocap_cli.solve import pose

        t = rawtake.read_take(take)
        stream = t.streams["kinect-rgbd"]
        frames = len(stream.payloads)
        duration = frames / 30.0
        print(f"recorded {frames} colour + depth frames ({duration:.1f} s of take, "
              f"{sum(len(p) for p in stream.payloads) / 1e6:.0f} MB)")
        sample = stream.payloads[:60]
        start = time.perf_counter()
        pose._estimate(sample, freenect2.split, t.manifest["devices"]["kinect-rgbd"]["camera"])
        per_frame = (time.perf_counter() - start) / len(sample)
        print(f"pose + lifting in one process: {per_frame * 1e3:.1f} ms per frame "
              f"({per_frame * 30:.2f} x real time on one core)")
        start = time.perf_counter()
        subprocess.run(mocap + ["solve", str(take), "-o", str(Path(d) / "body.usdc")], check=True,
                       capture_output=True)
        took = time.perf_counter() - start
    print(f"mocap solve: {took:.1f} s for {duration:.1f} s of take = {took / duration:.2f} x real time "
          f"(goal <= 1.0)")


if __name__ == "__main__":
    main()
