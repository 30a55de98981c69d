"""Kinectron JSON recordings (the browser Kinect v2 server's "record skeleton"): a list of
body frames, each ``{"trackingId", "bodyIndex", "tracked", "joints": [25 x {"cameraX",
"cameraY", "cameraZ", "orientationX", ..., "orientationW", ...}], "record_timestamp"}``
with ``record_timestamp`` in milliseconds from the recording's start. Kinectron keeps
no per-joint tracking state: every joint of a tracked body is taken as tracked.
Several people are several frames at one timestamp.
"""

from __future__ import annotations

import json

import numpy as np

from formats.bodies import JOINTS, TRACKED, from_lists, read_text
from formats.errors import FormatError

AXES = ("cameraX", "cameraY", "cameraZ")
QUATERNION = ("orientationW", "orientationX", "orientationY", "orientationZ")


def looks_like(head: bytes) -> bool:
    start = head.lstrip()[:1]
    return start in (b"[", b"{") and b'"cameraX"' in head and (b'"joints"' in head or b'"record_timestamp"' in head)


def parse(path):
    try:
        doc = json.loads(read_text(path))
    except RecursionError:
        raise FormatError(path, "not a Kinectron recording (its JSON nests too deep)") from None
    except ValueError as e:
        raise FormatError(path, f"not a Kinectron recording ({e})") from None
    if isinstance(doc, dict):
        doc = doc.get("frames") or doc.get("bodies") or [doc]
    if not isinstance(doc, list) or not doc:
        raise FormatError(path, "expected a Kinectron recording: a list of body frames")
    if all(isinstance(x, dict) and "cameraX" in x and "joints" not in x for x in doc):
        raise FormatError(path, "this is a Kinectron joint recording (one joint per frame), not bodies: record "
                                "the skeleton to solve a body")
    by_time: dict = {}
    try:
        for k, body in enumerate(doc):
            joints = body["joints"]
            if not isinstance(joints, list) or len(joints) != JOINTS:
                raise FormatError(path, f"body frame {k}: expected {JOINTS} joints, found "
                                        f"{len(joints) if isinstance(joints, list) else type(joints).__name__}")
            if body.get("tracked") is False:
                continue
            p = np.array([[float(j[a]) for a in AXES] for j in joints])
            q = np.array([[float(j.get(a, 0.0)) for a in QUATERNION] for j in joints])
            t = float(body["record_timestamp"]) / 1000.0
            by_time.setdefault(t, {})[str(body.get("trackingId", body.get("bodyIndex", 0)))] = (
                p, np.full(JOINTS, TRACKED, dtype=np.int8), q)
    except (KeyError, TypeError, ValueError) as e:
        if isinstance(e, FormatError):
            raise
        raise FormatError(path, f"expected Kinectron body frames with joints and a record_timestamp ({e!r})") from None
    times = sorted(by_time)
    return from_lists(np.array(times) - times[0], [by_time[t] for t in times], path, True,
                      {"clock": "Kinectron's record_timestamp", "warnings": [],
                       "states": "none kept (every joint of a tracked body taken as tracked)"})
