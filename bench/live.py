"""mocap live on the simulated rig: latency, send rates and CPU, against recording alone.

Runs ``mocap live --simulate --record`` and ``mocap record --simulate`` (gloves, Kinect body
frames and webcam, or without the webcam with ``--no-webcam``; the same twins) for
``--seconds`` each in a child process, the live one sending
to a receiver on 127.0.0.1 that timestamps every datagram. Prints, from the live run's own
summary and the receiver: body bundles per second (goal: the body's 30 Hz), finger bundles
per second (goal: the gloves' 75 Hz each), the latency from a body frame's arrival to its
packet (goal: <= 15 ms median, <= 40 ms p99), drops in the take (goal: 0), and the CPU
share of one core of each run, over the whole run and steady (from ``SETTLE`` s after its
start to a second before its end: what a long session costs; goal: <= 30 % for live), with
their ratio. With ``--rgbd`` the
Kinect alone in colour + depth (no SDK: the body found by MediaPipe in its own process, at
the rate it keeps up with; the goals are the SDK body's).

Run: ``python bench/live.py [--seconds 10] [--no-webcam | --rgbd [--pose-model lite|full|heavy]]``
(``--pose-model``: MediaPipe's landmark model for that body, installed for the run as the tests
install it, ``tests/pose_models.py``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import resource
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mocap_cli.commands.common import POSE_MODELS  # noqa: E402
from tests import pose_models  # noqa: E402

SETTLE = 8.0  # s from a run's start after which its CPU counts as steady (start-up is 3-5 s of CPU)
RIG = ["--glove", "right", "--glove", "left", "--webcam", "0"]  # with --kinect: the live rig of --simulate


def tree_cpu(pid: int) -> float:
    """CPU seconds so far of process ``pid`` and every process under it (Linux's /proc)."""
    tick = os.sysconf("SC_CLK_TCK")
    stats = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # ended meanwhile
        stats[int(stat.parent.name)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / tick)
    tree = {pid}
    for _ in range(4):  # children, grandchildren, ...
        tree |= {p for p, (parent, _) in stats.items() if parent in tree}
    return sum(stats[p][1] for p in tree if p in stats)


def child_cpu(args: list[str], seconds: float) -> tuple[float, float, float, subprocess.CompletedProcess]:
    """(CPU seconds, wall seconds, steady CPU share, result) of ``python -m mocap_cli.cli
    ARGS`` running for ``seconds``; the steady share is the CPU of it and its processes
    from ``SETTLE`` s after its start to a second before its end, over that time: what a
    long session costs, without the start-up (interpreters, imports, the face model)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "mocap_cli.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(SETTLE)
    t0, c0 = time.perf_counter(), tree_cpu(proc.pid)
    time.sleep(max(seconds - SETTLE - 1.0, 1.0))
    t1, c1 = time.perf_counter(), tree_cpu(proc.pid)
    out, err = proc.communicate()
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall, (c1 - c0) / (t1 - t0), subprocess.CompletedProcess(args, proc.returncode, out, err)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--no-webcam", action="store_true", help="gloves and Kinect only (no face)")
    ap.add_argument("--rgbd", action="store_true", help="the Kinect alone, colour + depth")
    ap.add_argument("--pose-model", choices=POSE_MODELS, default="full",
                    help="MediaPipe's landmark model for the colour + depth body")
    args = ap.parse_args()
    if args.pose_model != "full" and not args.rgbd:
        ap.error("--pose-model is for the colour + depth body: give --rgbd")
    with pose_models.installed(args.pose_model) if args.pose_model != "full" else contextlib.nullcontext():
        measure(args)


def measure(args) -> None:
    """Both runs, and what the module's docstring says they print."""
    extra = ["--glove", "right", "--glove", "left", "--kinect"] if args.no_webcam else []
    mode = "rgbd" if args.rgbd else "body"
    extra = ["--kinect-mode", "rgbd", "--pose-model", args.pose_model] if args.rgbd else extra
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    port = sock.getsockname()[1]
    arrivals: list[tuple[float, int]] = []
    stop = threading.Event()

    def receive():
        while not stop.is_set():
            try:
                data, _ = sock.recvfrom(65536)
            except socket.timeout:
                continue
            arrivals.append((time.perf_counter(), data.count(b"/VMC/Ext/Bone/Pos")))

    thread = threading.Thread(target=receive, daemon=True)
    thread.start()
    with tempfile.TemporaryDirectory() as tmp:
        seconds = f"{args.seconds:g}"
        live_cpu, live_wall, live_steady, live = child_cpu(["live", "--simulate", *extra, "--vmc", f"127.0.0.1:{port}",
                                                            "--record", str(Path(tmp) / "live"), "--duration", seconds],
                                                           args.seconds)
        rec_cpu, rec_wall, rec_steady, rec = child_cpu(["record", "--simulate", *([] if args.rgbd else extra or RIG),
                                                        "--kinect", "--kinect-mode", mode, "-o", str(Path(tmp) / "rec"),
                                                        "--duration", seconds], args.seconds)
        stop.set()
        thread.join()
        manifest = json.loads((Path(tmp) / "live" / "take.json").read_text())
    if live.returncode or rec.returncode:
        sys.exit(f"a run failed:\n{live.stderr}\n{rec.stderr}")
    body = [t for t, n in arrivals if n > 30]
    fingers = [t for t, n in arrivals if 0 < n <= 30]
    summary = re.search(r"latency ([\d.]+) ms median, ([\d.]+) ms p99", live.stderr)
    span = manifest["duration"]
    drops = sum(c["drops"] for c in manifest["counts"].values())
    print(f"body bundles      {len(body) / span:7.2f} /s   (goal 30)")
    print(f"finger bundles    {len(fingers) / span:7.2f} /s   (goal 150: two gloves at 75 Hz)")
    if summary:
        print(f"latency           {float(summary[1]):7.2f} ms median, {float(summary[2]):.2f} ms p99   (goal 15, 40)")
    print(f"take drops        {drops:7d}      (goal 0)")
    print(f"CPU, live         {100 * live_cpu / live_wall:7.1f} % of one core, start-up included")
    print(f"CPU, record alone {100 * rec_cpu / rec_wall:7.1f} % of one core, start-up included")
    print(f"steady CPU, live  {100 * live_steady:7.1f} % of one core (goal <= 30 %), after the first {SETTLE:g} s")
    print(f"steady, record    {100 * rec_steady:7.1f} % of one core")
    print(f"live / record     {live_cpu / rec_cpu:7.2f}")


if __name__ == "__main__":
    main()
