"""Recorder load: ``mocap record --simulate`` (two gloves, Kinect, webcam 640x480) in-process,
with the CPU the simulators spend measured apart from the recorder's own.

The simulators' share is the thread CPU time spent inside them: the
emulated USB backend's reads, the Kinect twin's frame synthesis and the
simulated runtime's COM methods (what Kinect20.dll does for us), and the
decoding of the webcam twin's video file (what a real camera does).
Everything else in the process (drivers, JPEG encoding, queues, stream
writing, fsync) is the recorder's. Also reports each stream's rate, gaps and
drops as ``mocap info`` measures them from the take.

Run: ``python bench/record.py [--duration 60]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from devices.sim import glove_usb, kinect, kinect_com  # noqa: E402
from formats import rawtake  # noqa: E402
from mocap_cli import rig  # noqa: E402
from mocap_cli.record import record  # noqa: E402

SIM_CPU = {"seconds": 0.0}
_LOCK = threading.Lock()


def charged(fn):
    """Wrap ``fn`` so the thread CPU time spent in it counts as the simulators'."""
    def wrapper(*args, **kwargs):
        t = time.thread_time()
        try:
            return fn(*args, **kwargs)
        finally:
            with _LOCK:
                SIM_CPU["seconds"] += time.thread_time() - t
    return wrapper


class ChargedCapture:
    """A VideoCapture whose frame decoding (the camera's job) is charged to the simulators."""

    def __init__(self, cap):
        self._cap = cap
        self.read = charged(cap.read)

    def __getattr__(self, name):
        return getattr(self._cap, name)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=60.0)
    args = ap.parse_args()
    glove_usb.GloveBackend.intr_read = charged(glove_usb.GloveBackend.intr_read)
    kinect.KinectTwin.frame = charged(kinect.KinectTwin.frame)
    logged = kinect_com.ComObject._logged
    kinect_com.ComObject._logged = lambda self, name, fn: charged(logged(self, name, fn))
    with tempfile.TemporaryDirectory() as d:
        devices = rig.build([("right", "usb"), ("left", "usb")], True, "0", True, (640, 480), d)
        cam = next(x.driver for x in devices if x.name == "webcam")
        real_open = cam.open

        def open_charged():
            real_open()
            cam._cap = ChargedCapture(cam._cap)

        cam.open = open_charged
        wall0, cpu0 = time.monotonic(), time.process_time()
        manifest = record(Path(d) / "take", devices, duration=args.duration)
        wall, cpu = time.monotonic() - wall0, time.process_time() - cpu0
        info = rawtake.describe_take(rawtake.read_take(Path(d) / "take"))
    recorder = cpu - SIM_CPU["seconds"]
    print(f"simulated take of {wall:.1f} s ({manifest['status']}):")
    print(f"{'stream':14s} {'samples':>8s} {'rate Hz':>8s} {'gaps':>5s} {'drops':>6s} {'errors':>7s}")
    for name, s in info["streams"].items():
        print(f"{name:14s} {s['samples']:8d} {s['rate']:8.2f} {s['gaps']:5d} {s['drops']:6d} {s['errors']:7d}")
    print(f"process CPU {100 * cpu / wall:.1f} % of one core; simulators {100 * SIM_CPU['seconds'] / wall:.1f} %; "
          f"recorder {100 * recorder / wall:.1f} % (goal < 25 %)")


if __name__ == "__main__":
    main()
