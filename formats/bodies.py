"""Kinect v2 body recordings of other recorders, as the arrays a Kinect body stream gives.

NTU RGB+D ``.skeleton`` files (``formats/ntu.py``), Microsoft's KinectReader CSV
(``formats/kinectreader.py``) and Kinectron JSON (``formats/kinectron.py``) each read
into one ``Bodies``: per frame and person, the 25 joints in the SDK's order, in
camera space (metres; X to the sensor's left, Y up, Z away from it), their
tracking states and, where the recorder kept them, the SDK's joint orientations.
``mocap solve`` turns one person of it into the performer exactly as it does a
take's body stream. A recording is known by its content, not its name.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from formats.errors import FormatError

JOINTS = 25
NOT_TRACKED, INFERRED, TRACKED = 0, 1, 2
RECORDERS = {  # name -> (module, what it is)
    "ntu": ("formats.ntu", "NTU RGB+D skeleton file"),
    "kinectreader": ("formats.kinectreader", "Microsoft KinectReader CSV"),
    "kinectron": ("formats.kinectron", "Kinectron JSON recording"),
}


@dataclass
class Bodies:
    """Kinect v2 bodies a recorder kept: ``P`` people over ``F`` frames."""

    times: np.ndarray  # (F,) seconds, increasing
    ids: list  # (P,) tracking ids, as text (the SDK's are 64-bit)
    present: np.ndarray  # (F, P) bool: the person is in the frame
    positions: np.ndarray  # (F, P, 25, 3) camera space, metres
    states: np.ndarray  # (F, P, 25) 0 not tracked, 1 inferred, 2 tracked
    orientations: np.ndarray | None = None  # (F, P, 25, 4) w, x, y, z, camera space; all zeros: none
    floor: np.ndarray | None = None  # (F, 4) floor clip planes (nx, ny, nz, d); zeros where none was kept
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        F = len(self.times)
        if self.floor is None:
            self.floor = np.zeros((F, 4))

    @property
    def frames(self) -> int:
        return len(self.times)

    def people(self) -> list[dict]:
        """Each person (in ``person`` order: the longest in the recording first): its id, the
        frames it is in, and the share of its joint samples tracked."""
        out = []
        for p in self.order():
            inside = self.present[:, p]
            tracked = float(np.mean(self.states[inside, p] == TRACKED)) if inside.any() else 0.0
            out.append({"id": self.ids[p], "frames": int(inside.sum()), "tracked": tracked,
                        "first_s": float(self.times[inside][0] - self.times[0]) if inside.any() else None})
        return out

    def order(self) -> list[int]:
        """People by the frames they are in, most first (ties: who came first)."""
        firsts = [int(np.argmax(self.present[:, p])) for p in range(len(self.ids))]
        return sorted(range(len(self.ids)), key=lambda p: (-int(self.present[:, p].sum()), firsts[p]))

    def person(self, index: int = 0):
        """(times, positions (F, 25, 3), states (F, 25), orientations (F, 25, 4) or None, floor
        planes (F, 4)) of person ``index`` (``people``' order), over the frames it is in."""
        order = self.order()
        if not order:
            raise FormatError(self.meta.get("source"), "the recording holds no body")
        if not 0 <= index < len(order):
            raise FormatError(self.meta.get("source"), f"--person {index}: the recording holds "
                                                      f"{len(order)} {'person' if len(order) == 1 else 'people'} "
                                                      f"(0 to {len(order) - 1})")
        p = order[index]
        inside = self.present[:, p]
        o = self.orientations[inside, p] if self.orientations is not None else None
        return self.times[inside], self.positions[inside, p], self.states[inside, p], o, self.floor[inside]


def sniff(path) -> str | None:
    """The recorder whose file ``path`` is (a key of ``RECORDERS``), by its content; None."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(1 << 16)
    except OSError:
        return None
    for name, (module, _) in RECORDERS.items():
        if importlib.import_module(module).looks_like(head):
            return name
    return None


def read(path, recorder: str | None = None) -> Bodies:
    """The bodies of a recording; ``recorder`` as ``sniff`` names it (default: sniffed)."""
    name = recorder or sniff(path)
    if name is None:
        raise FormatError(path, "not a Kinect body recording this version reads ("
                                + ", ".join(what for _, what in RECORDERS.values()) + ")")
    bodies = importlib.import_module(RECORDERS[name][0]).parse(path)
    bodies.meta.update(recorder=name, recorder_name=RECORDERS[name][1], source=str(path))
    return bodies


def frame_rate(times: np.ndarray) -> tuple[float, int]:
    """(rate in Hz: one over the mean of the intervals within half and 1.5 times the median
    one, frames missing: the intervals longer than 1.5 median ones, counted in whole
    intervals); (0, 0) for fewer than two frames."""
    if len(times) < 2:
        return 0.0, 0
    step = np.diff(times)
    median = float(np.median(step))
    if median <= 0:
        return 0.0, 0
    normal = step[(step >= 0.5 * median) & (step <= 1.5 * median)]
    long = step[step > 1.5 * median]
    return 1.0 / float(np.mean(normal)), int(np.sum(np.round(long / median) - 1))


def describe(bodies: Bodies) -> dict:
    """What ``mocap info`` says of a recording."""
    t = bodies.times
    rate, missing = frame_rate(t)
    return {"format": "kinect-bodies", "recorder": bodies.meta.get("recorder"),
            "recorder_name": bodies.meta.get("recorder_name"), "path": bodies.meta.get("source"),
            "frames": bodies.frames, "duration": float(t[-1] - t[0]) if len(t) > 1 else 0.0,
            "fps": rate, "missing_frames": missing, "clock": bodies.meta.get("clock"),
            "orientations": bodies.orientations is not None, "states": bodies.meta.get("states", "the SDK's"),
            "people": bodies.people(), "warnings": list(bodies.meta.get("warnings", []))}


def render(info: dict) -> str:
    gaps = f", {info['missing_frames']} missing" if info["missing_frames"] else ""
    rows = [("file", info["path"]), ("format", f"{info['recorder_name']} (Kinect v2 bodies)"),
            ("frames", f"{info['frames']} over {info['duration']:.3f} s ({info['fps']:.4g} fps{gaps}; "
                       f"{info['clock']})"),
            ("joints", f"25 (the SDK's), {'with' if info['orientations'] else 'without'} orientations; "
                       f"tracking states: {info['states']}")]
    for k, p in enumerate(info["people"]):
        rows.append(("person", f"{k}: id {p['id']}, {p['frames']} frames, {100 * p['tracked']:.1f} % of its joints "
                               "tracked" + (" (solved by default)" if k == 0 else "")))
    rows += [("warning", w) for w in info["warnings"]]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k + ':':<{width + 1}} {v}" for k, v in rows)


def check_count(value: int, most: int, what: str, path, line: int | None = None) -> int:
    """A count read from a file, refused past what such a file can hold (before any allocation)."""
    if not 0 <= value <= most:
        raise FormatError(path, f"expected {what} from 0 to {most}, found {value}", line)
    return value


def from_lists(times, frames: list[dict], path, orientations: bool, meta: dict) -> Bodies:
    """A ``Bodies`` from per-frame dicts of id -> (positions (25, 3), states (25,), orientations
    (25, 4) or None), each person's slot kept in order of first appearance."""
    ids: list = []
    for fr in frames:
        for i in fr:
            if i not in ids:
                ids.append(i)
    F, P = len(frames), len(ids)
    present = np.zeros((F, P), dtype=bool)
    pos = np.zeros((F, P, JOINTS, 3))
    states = np.zeros((F, P, JOINTS), dtype=np.int8)
    orient = np.zeros((F, P, JOINTS, 4)) if orientations else None
    slot = {i: k for k, i in enumerate(ids)}
    for f, fr in enumerate(frames):
        for i, (p, s, o) in fr.items():
            k = slot[i]
            present[f, k], pos[f, k], states[f, k] = True, p, s
            if orient is not None and o is not None:
                orient[f, k] = o
    times = np.asarray(times, dtype=np.float64)
    if F > 1 and not np.all(np.diff(times) > 0):
        k = int(np.flatnonzero(np.diff(times) <= 0)[0]) + 1
        raise FormatError(path, f"expected times that increase; frame {k} is at {times[k]:g} s after {times[k - 1]:g} s")
    if not np.all(np.isfinite(pos)) or (orient is not None and not np.all(np.isfinite(orient))):
        raise FormatError(path, "expected finite joint positions and orientations")
    return Bodies(times, [str(i) for i in ids], present, pos, states, orient, None, meta)


def read_text(path) -> str:
    """A recording's text (UTF-8; a UTF-16 file with its mark too)."""
    from formats.text import as_utf8, check_text

    data = as_utf8(Path(path).read_bytes(), path)
    check_text(data, path)
    return data.decode("utf-8", "replace")
