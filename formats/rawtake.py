"""Raw take directories: a ``take.json`` manifest and one append-only stream per device.

A stream file is a header (``MOCAPRAW``, a format version, a JSON object
naming the stream, its device kind and payload layout) followed by framed
records::

    uint32 body length | uint32 CRC-32 of the body | body
    body = uint64 host time (ns, monotonic) | float64 device time | uint64 sequence | payload

all little-endian. Writers buffer records and flush (with fsync) at least
every ``FLUSH_SECONDS``, so a crash loses at most that much; a torn or
corrupt last record is detected by its length or CRC and dropped.
"""

from __future__ import annotations

import json
import os
import struct
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from formats.atomic import atomic_open
from formats.errors import FormatError
from formats.resolver import resolve

MAGIC = b"MOCAPRAW"
VERSION = 1
MANIFEST = "take.json"
SUFFIX = ".stream"
FLUSH_SECONDS = 0.5
_FILE_HEADER = struct.Struct("<8sHI")  # magic, version, JSON length
_FRAME = struct.Struct("<II")  # body length, CRC-32
_BODY = struct.Struct("<QdQ")  # host ns, device time, sequence
GAP_FACTOR = 2.0  # an interval this many times the median is a gap


class StreamWriter:
    """Appends records to one stream file, flushing at least every ``flush_seconds``."""

    def __init__(self, path, name: str, kind: str, layout: dict | None = None,
                 flush_seconds: float = FLUSH_SECONDS, clock=time.monotonic):
        self.path = Path(path)
        self.flush_seconds, self.clock = flush_seconds, clock
        header = json.dumps({"name": name, "kind": kind, "layout": layout or {}}).encode()
        self._fh = open(self.path, "xb")
        self._fh.write(_FILE_HEADER.pack(MAGIC, VERSION, len(header)) + header)
        self._buffer: list[bytes] = []
        self._last_flush = clock()
        self.sequence = 0
        self.flush()

    def append(self, host_ns: int, device_time: float, payload: bytes, sequence: int | None = None) -> None:
        """Add one sample; ``sequence`` defaults to one more than the last."""
        seq = self.sequence if sequence is None else sequence
        body = _BODY.pack(host_ns, float(device_time), seq) + payload
        self._buffer.append(_FRAME.pack(len(body), zlib.crc32(body)) + body)
        self.sequence = seq + 1
        if self.clock() - self._last_flush >= self.flush_seconds:
            self.flush()

    def flush(self) -> None:
        """Write the buffered records and make them durable (fsync)."""
        if self._buffer:
            self._fh.write(b"".join(self._buffer))
            self._buffer.clear()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._last_flush = self.clock()

    def close(self) -> None:
        if not self._fh.closed:
            self.flush()
            self._fh.close()


@dataclass
class Stream:
    """One stream read back: per-sample arrays and the raw payloads."""

    name: str
    kind: str
    layout: dict
    host_ns: np.ndarray
    device_time: np.ndarray
    sequence: np.ndarray
    payloads: list = field(repr=False)
    dropped_records: int = 0  # records lost to damage: corrupt ones skipped and a torn tail
    problem: str | None = None
    skipped_records: int = 0  # of those, corrupt records skipped mid-stream (their sequence numbers are missing)

    def array(self, dtype, shape=()) -> np.ndarray:
        """Payloads as one array of fixed-size samples, shape (samples, *shape)."""
        dtype = np.dtype(dtype)
        return np.frombuffer(b"".join(self.payloads), dtype=dtype).reshape((len(self.payloads),) + tuple(shape))

    def times(self) -> np.ndarray:
        """Host times in seconds."""
        return self.host_ns.astype(np.float64) * 1e-9


def _record_end(data: bytes, pos: int) -> int | None:
    """The end of the record at ``pos`` when its frame is whole and its CRC matches."""
    if len(data) - pos < _FRAME.size:
        return None
    length, crc = _FRAME.unpack_from(data, pos)
    end = pos + _FRAME.size + length
    if length < _BODY.size or end > len(data) or zlib.crc32(data[pos + _FRAME.size:end]) != crc:
        return None
    return end


RESYNC_WINDOW = 1 << 22  # bytes of candidate starts examined at once when resynchronising
RESYNC_WORK = 4  # CRC bytes checked per byte scanned, beyond RESYNC_FLOOR, before a resync gives up
RESYNC_FLOOR = 64 << 20
SEQUENCE_SPAN = 1 << 32  # a record after a damaged one numbers at most this many more


def _next_record(data: bytes, pos: int, last: tuple[int, int] | None) -> int | None:
    """Where reading resumes after a damaged record at ``pos``: the next offset where a
    valid record starts (a plausible frame, then its CRC), found in one forward pass;
    None when none does. ``last`` (host ns, sequence) of the record before: the next
    one numbers after it and is not older. Candidates are filtered a window of offsets
    at a time with numpy, so a damaged stream reads in about the time of an intact one;
    the CRC work is bounded too, against files made to look like records everywhere."""
    n = len(data)
    lo, stop = pos + 1, n - _FRAME.size - _BODY.size + 1
    work, window = RESYNC_FLOOR, 1 << 16  # the window grows: the next record is usually a record away
    while lo < stop:
        hi = min(stop, lo + window)
        window = min(4 * window, RESYNC_WINDOW)
        m = hi - lo
        at = np.arange(lo, hi)
        length = np.ndarray((m,), "<u4", data, lo, (1,))
        ok = (length >= _BODY.size) & (at + _FRAME.size + length <= n)
        host = np.ndarray((m,), "<u8", data, lo + _FRAME.size, (1,))
        seq = np.ndarray((m,), "<u8", data, lo + _FRAME.size + 16, (1,))
        if last is not None:
            ok &= (host >= last[0]) & (seq > last[1]) & (seq - last[1] <= SEQUENCE_SPAN)
        else:
            ok &= seq < SEQUENCE_SPAN
        work += RESYNC_WORK * m
        for start in lo + np.flatnonzero(ok):
            (size,) = struct.unpack_from("<I", data, start)
            work -= size
            if work < 0:
                return None  # crafted to cost quadratic time: what follows is given up as damaged
            if _record_end(data, int(start)) is not None:
                return int(start)
        lo = hi
    return None


def read_stream(path) -> Stream:
    """Read a stream file. A corrupt record is skipped (reading resumes at the next valid
    record) and counted; a torn tail is dropped and reported; neither is raised."""
    data = Path(path).read_bytes()
    if len(data) < _FILE_HEADER.size or data[:8] != MAGIC:
        raise FormatError(path, "expected a mocap raw stream (it starts with MOCAPRAW)")
    _, version, hlen = _FILE_HEADER.unpack_from(data)
    if version > VERSION:
        raise FormatError(path, f"stream format version {version} is newer than this reader ({VERSION})")
    try:
        header = json.loads(data[_FILE_HEADER.size:_FILE_HEADER.size + hlen])
    except (ValueError, RecursionError):
        raise FormatError(path, "the stream header is not valid JSON") from None
    if not isinstance(header, dict):
        raise FormatError(path, "expected a JSON object as the stream header")
    pos = _FILE_HEADER.size + hlen
    host, dev, seq, payloads = [], [], [], []
    dropped, skipped, problems = 0, 0, []
    n = len(data)
    while pos < n:
        end = _record_end(data, pos)
        if end is None:
            nxt = _next_record(data, pos, (host[-1], seq[-1]) if seq else None)
            if nxt is None:  # nothing valid after it: a torn or corrupt tail
                dropped += 1
                problems.append(f"torn or corrupt last record at byte {pos} ({n - pos} bytes dropped)")
                break
            (s_next,) = struct.unpack_from("<Q", data, nxt + _FRAME.size + 16)
            lost = int(s_next - seq[-1] - 1) if seq and s_next > seq[-1] else 1
            dropped, skipped = dropped + lost, skipped + lost
            problems.append(f"corrupt record at byte {pos}: {lost} record(s) skipped, read on from byte {nxt}")
            pos = nxt
            continue
        h, d, q = _BODY.unpack_from(data, pos + _FRAME.size)
        host.append(h)
        dev.append(d)
        seq.append(q)
        payloads.append(data[pos + _FRAME.size + _BODY.size:end])
        pos = end
    problem = "; ".join(problems[:3]) + (f"; and {len(problems) - 3} more" if len(problems) > 3 else "") or None
    name, kind, layout = header.get("name", Path(path).stem), header.get("kind", "unknown"), header.get("layout", {})
    if not (isinstance(name, str) and isinstance(kind, str) and isinstance(layout, dict)):
        raise FormatError(path, "expected the stream header to name the stream and its kind, and give a layout object")
    return Stream(name, kind, layout,
                  np.array(host, dtype=np.int64), np.array(dev, dtype=np.float64), np.array(seq, dtype=np.uint64),
                  payloads, dropped, problem, skipped)


@dataclass
class Take:
    """A take directory read back: its manifest, the streams that could be read, and what
    is wrong with the others (``problems``: stream name -> missing, unreadable, empty)."""

    path: Path
    manifest: dict
    streams: dict[str, Stream]
    problems: dict[str, str] = field(default_factory=dict)

    @property
    def status(self) -> str:
        """complete, interrupted, disk-full, failed, or killed (the recorder never wrote its end)."""
        status = self.manifest.get("status", "killed")
        return "killed" if status == "recording" else status


_MANIFEST_TYPES = {"streams": dict, "devices": dict, "counts": dict, "performer": dict, "events": list,
                   "status": str, "message": str}


def read_manifest(path) -> dict:
    """The ``take.json`` of the take directory ``path``, its known entries of the right kinds."""
    mpath = Path(path) / MANIFEST
    if not mpath.is_file():
        raise FormatError(path, f"expected a take directory with {MANIFEST}, found none")
    try:
        manifest = json.loads(mpath.read_text())
    except RecursionError:
        raise FormatError(mpath, "expected a JSON manifest (it nests too deep)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise FormatError(mpath, f"expected a JSON manifest ({getattr(e, 'msg', e)})", getattr(e, "lineno", None)) from None
    if not isinstance(manifest, dict):
        raise FormatError(mpath, "expected a JSON object as the manifest")
    for key, kind in _MANIFEST_TYPES.items():
        if key in manifest and not isinstance(manifest[key], kind):
            raise FormatError(mpath, f"expected '{key}' to be a JSON {'object' if kind is dict else kind.__name__}, "
                                     f"found {type(manifest[key]).__name__}")
    for key in ("streams", "devices", "counts"):
        bad = [k for k, v in manifest.get(key, {}).items() if not isinstance(v, dict)]
        if bad:
            raise FormatError(mpath, f"expected each entry of '{key}' to be a JSON object; {bad[0]!r} is not")
    bad = [k for k, v in manifest.get("streams", {}).items() if not isinstance(v.get("file", ""), str)]
    if bad:
        raise FormatError(mpath, f"expected the stream {bad[0]!r} to name its file as a string")
    return manifest


def read_take(path, allow_outside: bool = False) -> Take:
    """A take directory: its manifest and every stream named in it (or found beside it).
    Stream files must lie inside the take directory (symlinks resolved) unless
    ``allow_outside``; one that does not is refused."""
    path = Path(path)
    manifest = read_manifest(path)
    mpath = path / MANIFEST
    named = {name: s.get("file", name + SUFFIX) for name, s in manifest.get("streams", {}).items()}
    for extra in sorted(path.glob(f"*{SUFFIX}")):
        named.setdefault(extra.stem, extra.name)
    files = {name: resolve(mpath, f, root=path, allow_outside=allow_outside, what=f"stream {name!r} is")
             for name, f in named.items()}
    streams, problems = {}, {}
    for name, f in files.items():
        if not f.is_file():
            problems[name] = f"missing: take.json lists {Path(named[name]).name}, which is not there"
            continue
        try:
            streams[name] = read_stream(f)
        except FormatError as e:
            problems[name] = f"unreadable: {e.message}"
            continue
        if not len(streams[name].payloads):
            problems[name] = "empty: the stream holds no samples"
    return Take(path, manifest, streams, problems)


def write_manifest(path, manifest: dict) -> None:
    """Write ``take.json`` atomically (the recorder rewrites it with the final counts)."""
    with atomic_open(Path(path) / MANIFEST, "w") as fh:
        json.dump(manifest, fh, indent=2)


def stream_stats(stream: Stream, counts: dict | None = None) -> dict:
    """samples, rate (Hz), duration (s), gaps, drops, errors of one stream.

    gaps: host intervals (a video file's own) over ``GAP_FACTOR`` x the median; drops: missing
    sequence numbers plus the recorder's own count; errors: the recorder's
    count plus a dropped torn or corrupt record.
    """
    counts = counts or {}
    n = len(stream.host_ns)
    # a video file's frames carry its own times; when the recorder read them says nothing of its rate
    t = np.asarray(stream.device_time, dtype=np.float64) if stream.layout.get("clock") == "file" else stream.times()
    duration = float(t[-1] - t[0]) if n > 1 else 0.0
    dt = np.diff(t)
    gaps = int(np.sum(dt > GAP_FACTOR * np.median(dt))) if n > 2 else 0
    jumps = np.diff(stream.sequence.astype(np.int64))
    missing = int(np.sum(jumps[jumps > 1] - 1)) - stream.skipped_records if n > 1 else 0
    return {
        "kind": stream.kind,
        "samples": n,
        "rate": (n - 1) / duration if duration > 0 else 0.0,
        "duration": duration,
        "gaps": gaps,
        "drops": missing + int(counts.get("drops", 0)),
        "errors": int(counts.get("errors", 0)) + stream.dropped_records,
        **({"problem": stream.problem} if stream.problem else {}),
    }


def describe_take(take: Take) -> dict:
    """``{"format": "take", "status": ..., "duration": s, "streams": {name: stream_stats},
    "problems": {name: what is wrong}}``."""
    counts = take.manifest.get("counts", {})
    streams = {name: stream_stats(s, counts.get(name)) for name, s in take.streams.items()}
    starts = [s.times()[0] for s in take.streams.values() if len(s.host_ns)]
    ends = [s.times()[-1] for s in take.streams.values() if len(s.host_ns)]
    start = take.manifest.get("start_host_ns")
    events = [{"device": str(e.get("device")), "event": str(e.get("event")), "message": str(e.get("message")),
               **({"at_s": (e["time_ns"] - start) * 1e-9} if isinstance(e.get("time_ns"), int)
                  and isinstance(start, int) and e["time_ns"] >= start else {})}
              for e in take.manifest.get("events", []) if isinstance(e, dict)]
    return {"format": "take", "path": str(take.path), "status": take.status,
            "duration": float(max(ends) - min(starts)) if starts else 0.0,
            "devices": take.manifest.get("devices", {}), "streams": streams, "problems": dict(take.problems),
            "events": events}


def device_lines(device: dict) -> list[str]:
    """What ``render_take`` says of a stream's device, from what the manifest keeps of it (a
    hostile manifest's values of other types are left out): a Kinect's face stream; a webcam's
    lens and whether its frames are mirrored."""
    rows = []
    if isinstance(device.get("face"), str):
        frames = device.get("face_frames")
        rows.append(f"  face: {' '.join(device['face'].split())}" +
                    (f" ({frames} faces)" if isinstance(frames, int) else ""))
    fov = device.get("fov_deg")
    lens = f"{fov:.1f} degrees horizontal" if isinstance(fov, (int, float)) and not isinstance(fov, bool) else None
    source = device.get("fov_source")
    lens = lens and lens + (f" ({' '.join(source.split())})" if isinstance(source, str) else "")
    mirrored = "its frames mirrored" if device.get("mirrored") is True else None
    if lens or mirrored:
        rows.append("  camera: " + "; ".join(x for x in (lens, mirrored) if x))
    return rows


def render_take(info: dict) -> str:
    rows = [f"take:     {info['path']}", f"status:   {info['status']}" + (
                " (the recorder was stopped before it wrote the end: at most the last 0.5 s is lost)"
                if info["status"] == "killed" else ""), f"duration: {info['duration']:.3f} s",
            f"{'stream':16s} {'kind':15s} {'samples':>8s} {'rate Hz':>8s} {'gaps':>5s} {'drops':>6s} {'errors':>6s}"]
    for name, s in info["streams"].items():
        rows.append(f"{name:16s} {s['kind']:15s} {s['samples']:8d} {s['rate']:8.2f} {s['gaps']:5d} {s['drops']:6d} "
                    f"{s['errors']:6d}")
        if "problem" in s:
            rows.append(f"  warning: {s['problem']}")
        devices = info.get("devices")
        device = devices.get(name) if isinstance(devices, dict) else None
        rows += device_lines(device) if isinstance(device, dict) else []
    for name, problem in info.get("problems", {}).items():
        rows.append(f"warning: stream {name}: {problem}")
    for e in info.get("events", []):  # devices that failed to start (--keep-going) or failed mid-take
        when = f" at {e['at_s']:.1f} s" if "at_s" in e else ""
        rows.append(f"warning: device {e['device']} {e['event']}{when}: {e['message']}")
    return "\n".join(rows)
