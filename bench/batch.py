"""``mocap batch`` on a generated corpus, against itself on one process and on Dask.

1. A corpus of ``--files`` BVH files (default 300) of mixed length (0.5-4 s),
   cut from the shipped CMU clip, converted to BVH with ``--jobs 1`` and
   ``--jobs 2``: files/s, the speed-up (goal >= 1.7x on 2 cores) and the
   per-file overhead (wall time x workers - the time inside the conversions,
   per file; goal < 50 ms).
2. The same through a local Dask cluster (a scheduler and two one-thread
   workers started here on 127.0.0.1): files/s and its overhead against
   ``--jobs 2``.
3. The driver's peak memory (VmHWM) for 200 and 2,000 tiny files with
   ``--jobs 2`` (goal: flat).

Run: ``python bench/batch.py [--files 300]``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import formats  # noqa: E402

CMU = ROOT / "tests" / "data" / "bvh" / "assimp_01_01.bvh"
TINY = ROOT / "tests" / "data" / "bvh" / "bvhio_example.bvh"
HWM = "\nprint([l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1])"


def corpus(folder: Path, files: int) -> None:
    clip = formats.read(CMU)
    rng = np.random.default_rng(0)
    for i in range(files):
        length = rng.uniform(0.5, 4.0)
        start = rng.uniform(0, clip.duration - length)
        sub = folder / f"d{i % 10}"
        sub.mkdir(parents=True, exist_ok=True)
        formats.write(sub / f"take_{i:04d}.bvh", clip.slice(start, start + length))


def batch(source: Path, out: Path, *extra: str) -> tuple[float, list[dict], int]:
    """Wall seconds, the records and the driver's peak memory (bytes) of one batch."""
    shutil.rmtree(out, ignore_errors=True)
    code = (f"from mocap_cli.cli import main\ntry:\n    main(['batch', {str(source)!r}, '-o', {str(out)!r}, "
            f"'--format', 'bvh', *{list(extra)!r}])\nexcept SystemExit:\n    pass" + HWM)
    t = time.perf_counter()
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    secs = time.perf_counter() - t
    recs = [json.loads(line) for line in (out / "batch.jsonl").read_text().splitlines()]
    if any(r["status"] != "ok" for r in recs):
        raise SystemExit(f"a file failed: {next(r for r in recs if r['status'] != 'ok')}")
    return secs, recs, int(run.stdout.split()[-1]) * 1024


def halves_at_once(d: Path) -> float:
    """Wall time of two separate one-process batches over half the corpus each, run at the
    same time: what two cores give this workload with no pool at all."""
    for k in (0, 1):
        half = d / f"half{k}"
        for p in sorted((d / "src").rglob("*.bvh"))[k::2]:
            (half / p.parent.name).mkdir(parents=True, exist_ok=True)
            shutil.copy(p, half / p.parent.name / p.name)
    t = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-m", "mocap_cli.cli", "batch", str(d / f"half{k}"), "-o",
                               str(d / f"half_out{k}"), "--format", "bvh", "--jobs", "1"], stderr=subprocess.DEVNULL)
             for k in (0, 1)]
    for p in procs:
        p.wait()
    return time.perf_counter() - t


def overhead_ms(secs: float, recs: list[dict], workers: int) -> float:
    return (secs * workers - sum(r["seconds"] for r in recs)) / len(recs) * 1e3


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def dask_cluster(workdir: Path):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", str(port), "--no-dashboard"], stderr=subprocess.DEVNULL)]
    for name in ("w1", "w2"):
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                       "--name", name, "--host", "127.0.0.1", "--no-dashboard",
                                       "--local-directory", str(workdir / name)], stderr=subprocess.DEVNULL))
    from distributed import Client

    with Client(address, timeout="30s") as client:
        client.wait_for_workers(2, timeout=60)
        client.run(lambda: __import__("mocap_cli.batch") and __import__("formats.bvh"))  # warm imports, as --jobs
    return address, procs


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--files", type=int, default=300)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        corpus(d / "src", args.files)
        one, recs1, _ = batch(d / "src", d / "one", "--jobs", "1")
        two, recs2, _ = batch(d / "src", d / "two", "--jobs", "2")
        same = all((d / "one" / p.relative_to(d / "two")).read_bytes() == p.read_bytes()
                   for p in (d / "two").rglob("*.bvh"))
        print(f"1. {args.files} files of 0.5-4 s (CMU 01_01 cuts), BVH -> BVH:")
        print(f"   --jobs 1: {one:6.2f} s, {args.files / one:6.1f} files/s, overhead {overhead_ms(one, recs1, 1):5.1f} ms/file")
        print(f"   --jobs 2: {two:6.2f} s, {args.files / two:6.1f} files/s, overhead {overhead_ms(two, recs2, 2):5.1f} ms/file")
        print(f"   speed-up {one / two:.2f}x (goal >= 1.7x); outputs identical: {same}")
        ceiling = halves_at_once(d)
        print(f"   the machine's own ceiling: two independent --jobs 1 batches of half the files each, at once: "
              f"{ceiling:6.2f} s = {one / ceiling:.2f}x")
        address, procs = dask_cluster(d)
        try:
            dk, recsd, _ = batch(d / "src", d / "dask", "--scheduler", address)
        finally:
            for p in procs:
                p.kill()
                p.wait()
        same = all((d / "one" / p.relative_to(d / "dask")).read_bytes() == p.read_bytes()
                   for p in (d / "dask").rglob("*.bvh"))
        workers = sorted({r["worker"] for r in recsd})
        print(f"2. Dask, 2 workers on 127.0.0.1: {dk:6.2f} s, {args.files / dk:6.1f} files/s, overhead "
              f"{overhead_ms(dk, recsd, 2):5.1f} ms/file ({dk / two:.2f}x --jobs 2's time); workers {workers}; "
              f"outputs identical: {same}")
        peaks = {}
        for n in (200, 2000):
            tiny = d / f"tiny{n}"
            for i in range(n):
                (tiny / f"d{i % 20}").mkdir(parents=True, exist_ok=True)
                shutil.copy(TINY, tiny / f"d{i % 20}" / f"t{i:05d}.bvh")
            _, _, peaks[n] = batch(tiny, d / f"tiny_out{n}", "--jobs", "2")
        print(f"3. driver peak memory, --jobs 2: 200 files {peaks[200] / 1e6:.0f} MB, 2,000 files "
              f"{peaks[2000] / 1e6:.0f} MB ({peaks[2000] / peaks[200]:.2f}x; goal: flat)")


if __name__ == "__main__":
    main()
