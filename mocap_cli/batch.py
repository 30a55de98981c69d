"""Batch conversion: many sources through the same pipeline steps, on local processes
or a Dask distributed cluster, with one JSON record per source.

The driver holds jobs and records, never motions: each job (``Job``) is read,
processed and written by ``run_one`` wherever it runs, which returns a small
record dict. ``BatchLog`` appends the records to ``OUTDIR/batch.jsonl`` as they
arrive, so a killed batch keeps what it finished, and ``--resume`` finds it.
"""

from __future__ import annotations

import errno
import fnmatch
import functools
import glob
import hashlib
import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator

LOG_NAME = "batch.jsonl"
WINDOW_PER_WORKER = 4  # jobs in flight per worker: enough to keep it busy, few enough to keep the driver small


@dataclass(frozen=True)
class Options:
    """What is done to every source; its ``digest`` tells a resumed batch whether an
    earlier record was made the same way."""

    ext: str  # the output format's extension, with the dot
    retarget: str | None = None  # a target as ``--to`` takes it
    filter: str | None = None  # a method of mocap_cli.filters
    filter_params: tuple = ()  # (name, value) pairs
    limits: bool = False
    fps: float | None = None
    units: str | None = None
    up: str | None = None
    allow_outside: bool = False  # the sources may read files outside their folders
    feet: bool | None = None  # the feet step: None on for recordings (solved as 'mocap solve' does) only

    def digest(self) -> str:
        options = asdict(self)
        for name, unset in (("allow_outside", False), ("feet", None)):
            if options[name] == unset:  # the digests of batches made before the option stay as they were
                del options[name]
        return hashlib.sha1(json.dumps(options, sort_keys=True, default=str).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Job:
    """One source to its target. The target is written over when there: the driver
    submits only jobs whose output did not exist before the batch (or ``--force``), so
    what is there is an earlier attempt of this batch (a lost worker's)."""

    source: str
    target: str
    options: Options


def find_sources(patterns: Iterable[str], readable: Callable[[Path], bool], outside: list | None = None,
                 allow_outside: bool = False) -> list[tuple[Path, Path]]:
    """(source, path relative to its folder) for files, folders (searched recursively for
    every ``readable`` file) and glob patterns (``**`` for any folders), in sorted order,
    each source once. Symlinks in a folder are followed only where they stay inside it
    (unless ``allow_outside``; the others are added to ``outside``), each real folder
    once, so a symlink loop ends."""
    found: dict[Path, Path] = {}
    outside = [] if outside is None else outside
    for pattern in patterns:
        p = Path(pattern)
        if p.is_dir():
            for f in walk(p, outside=None if allow_outside else outside):
                if readable(f):
                    found.setdefault(f.resolve(), f.relative_to(p))
        elif p.is_file():
            found.setdefault(p.resolve(), Path(p.name))
        else:
            base = _fixed_part(pattern)
            rest = Path(pattern).parts[len(base.parts):]
            match = _matcher(rest)
            matches = [f for f in walk(base, None if "**" in rest else len(rest), None if allow_outside else outside)
                       if match(f.relative_to(base).parts)]
            if not matches:
                raise FileNotFoundError(f"{pattern}: no such file, folder or matching files")
            for f in matches:
                if readable(f):
                    found.setdefault(f.resolve(), f.relative_to(base))
    return sorted(((s, r) for s, r in found.items()), key=lambda sr: str(sr[1]))


def walk(folder: Path, depth: int | None = None, outside: list | None = None) -> Iterator[Path]:
    """Every file under ``folder`` (``depth``: at most that many names below it), in
    sorted order; symlinks followed, every real folder visited once. With ``outside`` (a
    list), a symlink whose target lies outside ``folder`` is not followed but added to it."""
    seen: set[tuple[int, int]] = set()
    root = Path(folder).resolve()

    def visit(d: Path, level: int) -> Iterator[Path]:
        try:
            st = d.stat()
            entries = sorted(os.scandir(d), key=lambda e: e.name)
        except OSError:
            return
        if (st.st_dev, st.st_ino) in seen:
            return
        seen.add((st.st_dev, st.st_ino))
        for e in entries:
            try:
                if outside is not None and e.is_symlink() and not Path(e.path).resolve().is_relative_to(root):
                    outside.append(Path(e.path))
                elif e.is_dir():
                    if depth is None or level + 1 < depth:
                        yield from visit(Path(e.path), level + 1)
                elif e.is_file():
                    yield Path(e.path)
            except (OSError, RuntimeError):  # a dangling link, a loop of links, a file gone meanwhile
                continue

    yield from visit(Path(folder), 0)


def _matcher(parts: tuple[str, ...]) -> Callable[[tuple[str, ...]], bool]:
    """Whether a relative path's names match glob names ``parts``: ``*``, ``?`` and
    ``[...]`` within a name (not a leading dot, as glob), ``**`` for any folders."""
    def name_ok(pat: str, name: str) -> bool:
        return fnmatch.fnmatchcase(name, pat) and (pat.startswith(".") or not name.startswith("."))

    def match(names: tuple[str, ...]) -> bool:
        @functools.lru_cache(maxsize=None)
        def at(i: int, k: int) -> bool:  # parts[i:] against names[k:]
            if i == len(parts):
                return k == len(names)
            if parts[i] == "**":
                return at(i + 1, k) or (k < len(names) and not names[k].startswith(".") and at(i, k + 1))
            return k < len(names) and name_ok(parts[i], names[k]) and at(i + 1, k + 1)
        return at(0, 0)

    return match


def _fixed_part(pattern: str) -> Path:
    """The folder part of a glob pattern before its first wildcard."""
    parts = []
    for part in Path(pattern).parts:
        if glob.has_magic(part):
            break
        parts.append(part)
    return Path(*parts) if parts else Path(".")


def plan(sources: list[tuple[Path, Path]], outdir: Path, options: Options) -> list[Job]:
    """A job per source, its output at ``outdir/<relative path>`` with the new extension;
    ValueError when two sources would write the same output."""
    jobs = [Job(str(s), str((outdir / rel).with_suffix(options.ext)), options) for s, rel in sources]
    seen: dict[str, str] = {}
    for job in jobs:
        if job.target in seen:
            raise ValueError(f"{seen[job.target]} and {job.source} would both be written to {job.target}; "
                             "give their folders as separate batches or rename one")
        seen[job.target] = job.source
    return jobs


# -- one job, wherever it runs ------------------------------------------------------


@functools.lru_cache(maxsize=8)
def target_skeleton(spec: str):
    """The retargeting target of ``--to``, loaded once per process."""
    from mocap_cli.targets import load_target

    return load_target(spec)


def steps_for(options: Options, solving: bool = False) -> list:
    """The pipeline steps of ``options``, the same the single-file commands use
    (``solving``: for a recording solved first, whose feet are locked by default)."""
    from mocap_cli import steps

    out = []
    if options.retarget:
        skeleton, meta = target_skeleton(options.retarget)
        out.append(steps.Retarget(skeleton, None, meta))
    if options.filter:
        out.append(steps.Filter(options.filter, None, dict(options.filter_params)))
    if options.limits:
        out.append(steps.Limits())
    if options.feet or (options.feet is None and solving):
        out.append(steps.Feet())
    if options.fps:
        out.append(steps.Resample(options.fps))
    return out


def _worker() -> str:
    """The Dask worker's name when on one (distributed is then loaded), else the process."""
    if "distributed" in sys.modules:
        from distributed import get_worker

        try:
            w = get_worker()
            return str(w.name if w.name is not None else w.address)
        except ValueError:  # not inside a Dask task
            pass
    return f"process {os.getpid()}"


def error_line(e: BaseException, source: str) -> str:
    """The one line a failure is reported by, as the CLI words it: ``FILE:LINE: message``
    where the error knows its place, else the source and the message; a bug says it is one."""
    from devices.errors import DeviceError
    from formats.errors import FormatError
    from mocap_cli.errors import InputError, message

    text = message(e)
    if not isinstance(e, (FormatError, DeviceError, InputError, OSError, ImportError, ValueError)):
        text = f"internal error, a bug in mocap: {type(e).__name__}: {text}"
    return text if text.startswith(source) else f"{source}: {text}"


def warm_up(options: Options) -> None:
    """Import what ``run_one`` will need for ``options`` (and build its steps' tables);
    not pxr, whose threads a forked process must not inherit."""
    import formats.anim  # noqa: F401
    import formats.bvh  # noqa: F401
    import scipy.ndimage  # noqa: F401
    from mocap_cli import retarget, steps  # noqa: F401
    from mocap_cli.solve import recording  # noqa: F401

    steps_for(options)
    if options.filter in ("butterworth", "savgol"):
        import scipy.signal  # noqa: F401


def run_one(job: Job) -> dict:
    """Read, process and write one source; a record of what happened, never an exception."""
    import formats
    from formats import skeletons
    from mocap_cli import steps
    from mocap_cli.solve import recording

    start = time.perf_counter()
    record = {"source": job.source, "target": job.target, "status": "ok", "error": None,
              "options": job.options.digest(), "worker": _worker()}
    try:
        target = Path(job.target)
        opts = job.options
        solving = recording.is_recording(job.source)
        if solving:  # a Kinect body recording: solved as 'mocap solve' does
            motion = recording.solved(job.source)
        else:
            motion = formats.read(job.source, units=opts.units, up=opts.up, allow_outside=opts.allow_outside)
        motion = steps.run(steps_for(opts, solving), motion)
        if opts.ext == ".anim" and not skeletons.is_performer(motion.skeleton):
            motion = steps.Retarget(skeletons.performer())(motion)  # as convert does: .anim holds the performer
        target.parent.mkdir(parents=True, exist_ok=True)
        formats.write(target, motion)
    except Exception as e:  # one file's failure is its record, never the batch's end
        record.update(status="failed", error=error_line(e, job.source))
    record["seconds"] = round(time.perf_counter() - start, 4)
    return record


# -- the log ------------------------------------------------------------------------


class BatchLog:
    """``OUTDIR/batch.jsonl``: one JSON object per line, appended and flushed per record."""

    def __init__(self, outdir: Path):
        self.path = Path(outdir) / LOG_NAME

    def last_records(self, statuses: tuple[str, ...] | None = None) -> dict[str, dict]:
        """The last record of each source (of those ``statuses``); a line cut off by a
        killed batch is ignored."""
        out: dict[str, dict] = {}
        if not self.path.exists() or self.path.is_symlink():
            return out
        for line in self.path.read_text(errors="replace").splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(r, dict) and "source" in r and (statuses is None or r.get("status") in statuses):
                out[r["source"]] = r
        return out

    def __enter__(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:  # never through a symlink: a planted link would make the batch write another file
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
        except OSError as e:
            if e.errno == errno.ELOOP:
                raise OSError(e.errno, "is a symlink; batch records are never written through one: remove it",
                              str(self.path)) from None
            raise
        self._fh = open(fd, "a", encoding="utf-8")
        if self._fh.tell() and not self.path.read_bytes().endswith(b"\n"):
            self._fh.write("\n")  # a line cut off by a killed batch stays alone on its line
        return self

    def write(self, record: dict) -> None:
        self._fh.write(json.dumps(record, sort_keys=True) + "\n")
        self._fh.flush()

    def __exit__(self, *exc):
        self._fh.close()


def remove_partials(jobs: list[Job]) -> int:
    """Remove what killed writes left beside the jobs' targets (a lost Dask worker's, a
    SIGKILLed batch's); only while no job is running. Returns how many."""
    from formats.atomic import partial_files

    removed = 0
    for job in jobs:
        for part in partial_files(job.target):
            part.unlink(missing_ok=True)
            removed += 1
    return removed


def _record(job: Job, status: str, error: str | None = None) -> dict:
    return {"source": job.source, "target": job.target, "status": status, "error": error,
            "options": job.options.digest(), "worker": None, "seconds": 0.0}


def started(job: Job) -> dict:
    """The record written before a job is handed out: its output, if one appears, is this
    batch's own (a Ctrl-C or a SIGKILL may come before the job's own record)."""
    return _record(job, "started")


def triage(jobs: list[Job], log: BatchLog, resume: bool, force: bool) -> tuple[list[Job], list[dict]]:
    """The jobs to run, and the records of those not run. An output that exists is
    replaced with ``force``; with ``resume`` it is ``skipped`` when its last record is
    ``ok`` with the same options and redone when it is ``started`` (an interrupted
    batch's), judged by the last ``ok`` or ``started`` record (a failed job wrote
    nothing); any other existing output is never replaced: a ``failed`` record says why
    and what would. Temporary files of writes a killed batch cut off are removed."""
    remove_partials(jobs)  # writes a killed batch cut off
    last = log.last_records(("ok", "started"))  # what made each output: a failed job wrote nothing
    todo, settled = [], []
    for job in jobs:
        r = last.get(job.source)
        same = bool(r) and r.get("options") == job.options.digest() and r.get("target") in (None, job.target)
        status = r.get("status") if same else None
        if not Path(job.target).exists() or force or (resume and status == "started"):
            todo.append(job)
        elif resume and status == "ok":
            settled.append(_record(job, "skipped"))
        else:
            why = {"ok": "--resume keeps it, --force replaces it",
                   "started": "an interrupted batch's: --resume redoes it, --force replaces it"}.get(
                       status, "not made by a batch with these options; --force replaces it")
            settled.append(_record(job, "failed", f"{job.source}: {job.target}: the output exists; {why}"))
    return todo, settled


# -- runners: each yields records as jobs finish -----------------------------------------


def _ignore_interrupts() -> None:
    """In a worker process: Ctrl-C is the driver's to handle (it drains the jobs running)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_local(jobs: list[Job], workers: int, submitted: Callable[[Job], None] = lambda job: None) -> Iterator[dict]:
    """On ``workers`` processes (1: in this process), each one file at a time;
    ``submitted(job)`` is called before a job is handed out. On Ctrl-C no job is handed
    out any more, the jobs running finish and yield their records, then
    KeyboardInterrupt goes on."""
    if workers <= 1:
        for job in jobs:
            submitted(job)
            yield run_one(job)
        return
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    if jobs:
        warm_up(jobs[0].options)
    # forked workers start with the modules the driver has loaded: no second of imports each
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    pending = iter(jobs)

    def submit(pool, n):
        out = set()
        for job in _take(pending, n):
            submitted(job)
            out.add(pool.submit(run_one, job))
        return out

    with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context(method),
                             initializer=_ignore_interrupts) as pool:
        running = submit(pool, workers * WINDOW_PER_WORKER)
        try:
            while running:
                done, running = wait(running, return_when=FIRST_COMPLETED)
                running |= submit(pool, len(done))
                for future in done:
                    yield future.result()
        except KeyboardInterrupt:
            for future in running:
                future.cancel()  # not started yet: its output never appears
            for future in wait(running).done:
                if not future.cancelled():
                    yield future.result()
            raise


def run_dask(jobs: list[Job], address: str, tls: tuple[str, str, str] | None = None,
             submitted: Callable[[Job], None] = lambda job: None) -> Iterator[dict]:
    """On a running Dask distributed cluster at ``address``. Dask reschedules the jobs of
    a worker that is lost; results stream back as they complete. ``tls``: (CA file,
    client certificate, client key) for a ``tls://`` scheduler; without it, Dask's own
    security settings (``distributed.comm.tls.*`` in its config) apply."""
    try:
        from distributed import Client, as_completed
        from distributed.security import Security
    except ImportError:
        raise ImportError("--scheduler needs Dask: pip install 'mocap-cli[dask]'") from None
    security = Security(tls_ca_file=tls[0], tls_client_cert=tls[1], tls_client_key=tls[2],
                        require_encryption=True) if tls else None
    try:
        client = Client(address, timeout="10s", security=security)
    except TypeError as e:  # Dask's word for a tls:// address without TLS settings
        raise OSError(f"--scheduler {address}: no TLS settings to connect with (give --tls-ca-file and --tls-cert, "
                      f"or Dask's distributed.comm.tls configuration): {e}") from None
    except (OSError, TimeoutError) as e:
        raise OSError(f"--scheduler {address}: no Dask scheduler answers there ({e})") from None
    with client:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        pending = iter(jobs)

        def submit(job):
            submitted(job)
            return client.submit(run_one, job, pure=False)

        futures = as_completed([submit(job) for job in _take(pending, workers * WINDOW_PER_WORKER)])
        for future in futures:
            yield future.result()
            for job in _take(pending, 1):
                futures.add(submit(job))


def _take(it: Iterator, n: int) -> list:
    out = []
    for _ in range(n):
        try:
            out.append(next(it))
        except StopIteration:
            break
    return out
