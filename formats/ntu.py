"""NTU RGB+D ``.skeleton`` files (the ROSE Lab's Kinect v2 body corpus): the bodies of one clip.

Layout, one value group per line: the frame count; per frame the number of bodies
(0 when the sensor saw nobody); per body a line of ten values (its tracking id,
a 64-bit integer of 17 digits, clipped edges, hand confidences and states,
restricted, lean x and y, tracking state), the joint count (25), and 25 joint
lines ``x y z depthX depthY colorX colorY qw qx qy qz state`` (camera space in
metres, the depth and colour image positions, the SDK's joint orientation
w-first, the tracking state). The files hold no times: frame k is at k / 30 s.
"""

from __future__ import annotations

import numpy as np

from formats.bodies import JOINTS, check_count, from_lists, read_text
from formats.errors import FormatError

RATE = 30.0
MAX_BODIES = 6  # the SDK tracks six at most


def looks_like(head: bytes) -> bool:
    """A frame count, a body count, then a body's info line (ten values, a tracking id of 15
    or more digits first) or, for a frame without bodies, the next count."""
    lines = head.split(b"\n", 5)
    if len(lines) < 3:
        return False
    try:
        frames, bodies = int(lines[0]), int(lines[1])
    except ValueError:
        return False
    if frames < 1 or bodies < 0:
        return False
    if bodies == 0:
        return lines[2].strip().isdigit()
    info = lines[2].split()
    return len(info) == 10 and info[0].isdigit() and len(info[0]) >= 15


def parse(path):
    lines = read_text(path).splitlines()
    try:
        declared = check_count(int(lines[0]), len(lines), "a frame count", path, 1)
    except (ValueError, IndexError):
        raise FormatError(path, "expected the frame count on the first line", 1) from None
    i = 1
    layout = []  # per frame: [(body id, first joint line index), ...]
    try:
        for f in range(declared):
            n = check_count(int(lines[i]), MAX_BODIES, "a body count", path, i + 1)
            i += 1
            bodies = []
            for _ in range(n):
                info = lines[i].split()
                if len(info) != 10 or not info[0].isdigit():
                    raise FormatError(path, f"expected a body's ten values (its id first), found {lines[i][:40]!r}",
                                      i + 1)
                if lines[i + 1].strip() != str(JOINTS):
                    raise FormatError(path, f"expected {JOINTS} joints, found {lines[i + 1].strip()[:20]!r}", i + 2)
                bodies.append((info[0], i + 2))
                i += 2 + JOINTS
            layout.append(bodies)
    except IndexError:
        raise FormatError(path, f"the file ends inside frame {len(layout)} of {declared}", len(lines)) from None
    except ValueError:
        raise FormatError(path, f"expected a body count, found {lines[i][:20]!r}", i + 1) from None
    rows = [k for bodies in layout for _, first in bodies for k in range(first, first + JOINTS)]
    words = " ".join(lines[k] for k in rows).split()
    if len(words) != 12 * len(rows):
        bad = next(k for k in rows if len(lines[k].split()) != 12)
        raise FormatError(path, f"expected 12 values on a joint line, found {len(lines[bad].split())}", bad + 1)
    try:
        values = np.array(words, dtype=np.float64).reshape(len(rows), 12)
    except ValueError:
        bad = next(k for k in rows if not _numbers(lines[k]))
        raise FormatError(path, f"expected numbers on a joint line, found {lines[bad][:40]!r}", bad + 1) from None
    frames, at = [], 0
    for bodies in layout:
        frame = {}
        for body_id, _ in bodies:
            v = values[at:at + JOINTS]
            at += JOINTS
            frame[body_id] = (v[:, 0:3], v[:, 11].astype(np.int8), v[:, 7:11])  # orientation w, x, y, z
        frames.append(frame)
    warnings = [] if i >= len(lines) or not any(s.strip() for s in lines[i:]) else \
        [f"{path}:{i + 1}: text after the {declared} frames the first line declares; not read"]
    return from_lists(np.arange(len(frames)) / RATE, frames, path, True,
                      {"clock": "frame k at k / 30 s (the files hold no times)", "warnings": warnings})


def _numbers(line: str) -> bool:
    try:
        [float(x) for x in line.split()]
        return True
    except ValueError:
        return False
