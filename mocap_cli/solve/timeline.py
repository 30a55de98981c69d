"""One timeline for every stream: device clocks mapped to the host clock, tracks resampled.

A device's own clock is mapped to the host's by a straight line under
(device time, host time): USB and driver scheduling only ever delay a
sample, so the line is the lower envelope of the arrivals, the one that
lies below every sample and is closest to them on average (the linear
programme of one-way delay estimation, solved exactly on the lower convex
hull). Host arrival jitter, even bursts of it under load, therefore does
not become motion jitter, and a device clock's offset and drift are
absorbed. Per-device latency offsets (seconds) are then added.
"""

from __future__ import annotations

import numpy as np

from formats import rotations as rot
from formats import skeletons
from formats.motion import Motion, interpolate


def _lower_hull(x: np.ndarray, y: np.ndarray) -> list[int]:
    """Indices of the lower convex hull of points sorted by x (Andrew's monotone chain)."""
    hull: list[int] = []
    for k in range(len(x)):
        while len(hull) >= 2:
            i, j = hull[-2], hull[-1]
            if (x[j] - x[i]) * (y[k] - y[i]) - (y[j] - y[i]) * (x[k] - x[i]) > 0:
                break
            hull.pop()
        hull.append(k)
    return hull


def clock_fit(host_s: np.ndarray, device: np.ndarray) -> tuple[float, float]:
    """(slope, intercept) with host ~ slope * device + intercept: the line below every
    sample that minimises the mean delay above it (times in seconds)."""
    host_s = np.asarray(host_s, dtype=np.float64)
    device = np.asarray(device, dtype=np.float64)
    ok = np.isfinite(device) & np.isfinite(host_s)
    if ok.sum() < 3 or np.ptp(device[ok]) <= 0:
        raise ValueError("the device time does not advance")
    order = np.lexsort((host_s[ok], device[ok]))
    d, h = device[ok][order], host_s[ok][order]
    x, y = d - d[0], h - h[0]  # small numbers for the hull's cross products
    hull = np.array(_lower_hull(x, y))
    k = int(np.clip(np.searchsorted(x[hull], x.mean()), 1, len(hull) - 1))
    i, j = hull[k - 1], hull[k]
    slope = (y[j] - y[i]) / (x[j] - x[i])
    return float(slope), float(h[0] + y[i] - slope * x[i] - slope * d[0])


STEP_S = 1e-6  # a sample's time after one that went back: just after the one before


def increasing(t: np.ndarray) -> np.ndarray:
    """``t`` with every time that does not come after the one before moved just after it,
    so no device clock that went back reaches the solver."""
    t = np.asarray(t, dtype=np.float64).copy()
    for k in np.flatnonzero(np.diff(t) <= 0) + 1:
        t[k] = max(t[k], t[k - 1] + STEP_S)
    return t


def stream_times(stream, offset: float = 0.0) -> tuple[np.ndarray, dict]:
    """Host-clock times (s) of a stream's samples from its device clock (falling back to the
    host stamps when the device time does not advance), plus what the fit found. A file's
    clock (``layout["clock"] == "file"``: a video's frame times) is exact: only its offset to
    the host is found (the earliest arrival; a recorder's lag only delays)."""
    host = stream.times()
    device = np.asarray(stream.device_time, dtype=np.float64)
    if stream.layout.get("clock") == "file" and len(device) and np.all(np.isfinite(device)):
        intercept = float(np.min(host - device))
        return increasing(device + intercept) + offset, {"clock": "file", "slope": 1.0, "intercept": intercept,
                                                         "offset_s": offset}
    try:
        slope, intercept = clock_fit(host, device)
    except ValueError:
        return increasing(host) + offset, {"clock": "host", "offset_s": offset}
    t = slope * device + intercept
    jitter = float(np.std(host - t))
    return increasing(t) + offset, {"clock": "device", "slope": slope, "intercept": intercept,
                                    "arrival_jitter_ms": 1000 * jitter, "offset_s": offset}


GAP_INTERVALS = 2.5  # a track's samples this many median intervals apart leave a gap between them


def merge(tracks, times: np.ndarray, skeleton) -> Motion:
    """The performer at ``times``: each track's joints slerped from its own times; joints no
    track covers stay at rest with confidence 0. Outside a track's span, and inside a gap
    of its samples (``GAP_INTERVALS`` of its median interval: a body lost, a stream that
    stalled), confidence 0."""
    F, J = len(times), len(skeleton)
    rots = np.broadcast_to(skeleton.rest, (F, J, 4)).copy()
    trans = np.broadcast_to(skeleton.offsets, (F, J, 3)).copy()
    conf = np.zeros((F, J), dtype=np.float32)
    for tr in tracks:
        if len(tr.times) == 0:
            continue
        r, t, c = interpolate(tr.times, times, tr.rotations, tr.translations, tr.confidence)
        outside = (times < tr.times[0] - 1e-9) | (times > tr.times[-1] + 1e-9)
        if len(tr.times) > 2:
            step = np.diff(tr.times)
            k = np.clip(np.searchsorted(tr.times, times, side="right"), 1, len(tr.times) - 1)
            on_sample = np.abs(times - tr.times[k - 1]) <= 1e-9
            outside |= (step[k - 1] > GAP_INTERVALS * np.median(step)) & ~on_sample
        c = np.where(outside[:, None], 0.0, c)
        rots[:, tr.joints] = rot.normalize(r)
        if t is not None:
            trans[:, tr.joints] = t
        conf[:, tr.joints] = c
    return Motion(skeleton, times, rots, trans, conf, skeletons.performer_groups(skeleton))


def uniform(start: float, end: float, fps: float) -> np.ndarray:
    n = int(np.floor((end - start) * fps + 1e-6)) + 1
    return start + np.arange(n) / fps
