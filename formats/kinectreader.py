"""Microsoft KinectReader CSV (the LabanotationSuite's recorder): one body per line.

A line is the sensor's ``RelativeTime`` (100-ns ticks, no epoch), then for each
of the 25 joints in the SDK's order ``X,Y,Z,state`` (camera space in metres;
0 not tracked, 1 inferred, 2 tracked), and a trailing comma; lines end in CR LF.
It keeps one body and no orientations.
"""

from __future__ import annotations

import io

import numpy as np

from formats.bodies import JOINTS, from_lists, read_text
from formats.errors import FormatError

FIELDS = 1 + 4 * JOINTS
TICKS = 1e7  # per second


def looks_like(head: bytes) -> bool:
    first = head.split(b"\n", 1)[0].strip().rstrip(b",").split(b",")
    if len(first) != FIELDS or not first[0].strip().isdigit():
        return False
    try:
        values = [float(x) for x in first[1:]]
    except ValueError:
        return False
    return all(v in (0.0, 1.0, 2.0) for v in values[3::4])


def parse(path):
    text = read_text(path)
    lines = [ln.strip().rstrip(",") for ln in text.splitlines()]
    keep = [k for k, ln in enumerate(lines) if ln]
    for k in keep:
        if lines[k].count(",") != FIELDS - 1:
            raise FormatError(path, f"expected {FIELDS} values (a time and 25 joints of X, Y, Z, state), found "
                                    f"{lines[k].count(',') + 1}", k + 1)
    try:
        values = np.loadtxt(io.StringIO("\n".join(lines[k] for k in keep)), delimiter=",", dtype=np.float64, ndmin=2)
    except ValueError as e:
        raise FormatError(path, f"expected numbers ({e})") from None
    joints = values[:, 1:].reshape(-1, JOINTS, 4)
    times = (values[:, 0] - values[0, 0]) / TICKS
    frames = [{"0": (j[:, :3], j[:, 3].astype(np.int8), None)} for j in joints]
    return from_lists(times, frames, path, False, {"clock": "the sensor's RelativeTime", "warnings": []})
