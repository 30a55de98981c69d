"""FBX animation curves: each key's tangents from its flags and data, and the curve's value
at any time.

An ``AnimationCurve`` holds key times (ticks), values, and per key a flag word and four
floats (``KeyAttrDataFloat``: right slope, next key's left slope, two tangent weights
packed as 16-bit ten-thousandths, velocities). A segment from key ``k`` to ``k + 1``
follows key ``k``'s interpolation: constant (key ``k``'s value, or the next one's with
``CONSTANT_NEXT``), linear, or a cubic Bezier in (time, value) whose inner control
points sit a weight (default 1/3) of the segment's length from each key along its slope
(value per second). Slopes of *user* tangents are the stored ones; *auto* tangents are
computed from the neighbouring keys as Maya and MotionBuilder define them (the stored
right slope is then an auto bias, in percent; ``TIME_INDEPENDENT`` takes the slope
through the neighbours, otherwise it blends that with the two one-sided slopes;
``CLAMP`` flattens a key equal to a neighbour and ``CLAMP_PROGRESSIVE`` keeps the
curve from overshooting them). TCB tangents are read as auto ones. Values are held
before the first key and after the last.
"""

from __future__ import annotations

import numpy as np

TICKS = 46186158000  # FBX time units per second (FBX 7; a file may say otherwise: ``fbx._Scene.ticks``)
CONSTANT, LINEAR, CUBIC = 0x2, 0x4, 0x8
CONSTANT_NEXT, TANGENT_USER = 0x100, 0x400
CLAMP, TIME_INDEPENDENT, CLAMP_PROGRESSIVE = 0x1000, 0x2000, 0x4000
WEIGHTED_RIGHT, WEIGHTED_NEXT_LEFT = 0x1000000, 0x2000000
THIRD = 1.0 / 3.0


def _auto(t, v, tp, vp, tn, vn, wl, wr, bias, flags, has_prev, has_next):
    """Auto-tangent slopes of keys (arrays); ``bias`` the auto bias of each side asked for."""
    with np.errstate(divide="ignore", invalid="ignore"):
        both = has_prev & has_next
        dp, dn = np.where(has_prev, t - tp, 1.0), np.where(has_next, tn - t, 1.0)
        left, right = (v - vp) / dp, (vn - v) / dn
        through = np.where(both, (vn - vp) / (dp + dn), np.where(has_prev, left, right))
        blend = np.where(both, 0.5 * through + 0.5 * (left * (dn / (dp + dn)) + right * (dp / (dp + dn))), through)
        timed = (flags & TIME_INDEPENDENT) == 0
        s = np.where(timed, blend, through)
        weight = np.abs(bias) / 100.0
        target = np.where(bias > 0, right, left)
        biased = both & timed & (weight > 1e-4)
        delta = target - s
        s = np.where(biased, s * (1.0 - weight) + target * weight, s)
        extra = weight - 5.0
        sign = np.where(both, np.sign(np.where(np.abs(delta) > 1e-5, delta, bias)), np.sign(bias))
        s = np.where(timed & (extra > 0), s + np.maximum(extra, 0.0) ** 2 * sign * 40.0, s)
        clamp = ((flags & CLAMP) != 0) & (np.where(both, np.minimum(np.abs(vp - v), np.abs(vn - v)),
                                                   np.where(has_prev, np.abs(vp - v), np.abs(vn - v))) <= 0.0)
        s = np.where(clamp, 0.0, s)
        progressive = (flags & CLAMP_PROGRESSIVE) != 0
        sg = np.where(s >= 0, 1.0, -1.0)
        max_l = np.where(wl * dp > 0, sg * (v - vp) / (wl * dp), 0.0)
        max_r = np.where(wr * dn > 0, sg * (vn - v) / (wr * dn), 0.0)
        limit = np.minimum(np.where(max_l > 0, max_l, 0.0), np.where(max_r > 0, max_r, 0.0))
        s = np.where(progressive & both, sg * np.minimum(np.abs(s), limit), s)
        s = np.where(progressive & ~both, 0.0, s)
    return np.where(has_prev | has_next, np.nan_to_num(s), 0.0)


def tangents(seconds: np.ndarray, values: np.ndarray, flags: np.ndarray, data: np.ndarray):
    """Per key: (right slope, right weight, left slope, left weight), slopes in value per second."""
    n = len(seconds)
    f = flags.astype(np.int64) & 0xFFFFFFFF
    packed = data[:, 2].astype(np.float32).view(np.uint32).astype(np.int64)
    wr = np.where((f & WEIGHTED_RIGHT) != 0, (packed & 0xFFFF) * 1e-4, THIRD)
    nwl = np.where((f & WEIGHTED_NEXT_LEFT) != 0, (packed >> 16) * 1e-4, THIRD)
    idx = np.arange(n)
    has_prev, has_next = idx > 0, idx < n - 1
    tp, vp = seconds[np.maximum(idx - 1, 0)], values[np.maximum(idx - 1, 0)]
    tn, vn = seconds[np.minimum(idx + 1, n - 1)], values[np.minimum(idx + 1, n - 1)]
    with np.errstate(divide="ignore", invalid="ignore"):
        linear = np.where(has_next, np.nan_to_num((vn - values) / (tn - seconds)), 0.0)
    constant = (f & CONSTANT) != 0
    cubic = ((f & CUBIC) != 0) & ~constant
    auto = cubic & ((f & TANGENT_USER) == 0)
    plain = ~cubic  # linear, constant and unknown: tangents along the segment, weights 1/3
    sr = np.where(cubic, data[:, 0], np.where(constant, 0.0, linear))
    nsl = np.where(cubic, data[:, 1], np.where(constant, 0.0, linear))
    wr, nwl = np.where(plain, THIRD, wr), np.where(plain, THIRD, nwl)
    sl = np.concatenate([[0.0], nsl[:-1]])  # a key's left slope comes from the key before
    wl = np.concatenate([[THIRD], nwl[:-1]])
    if np.any(auto):
        one = np.abs(sl + sr) <= 1e-4
        common = _auto(seconds, values, tp, vp, tn, vn, wl, wr, sr, f, has_prev, has_next)
        left = _auto(seconds, values, tp, vp, tn, vn, wl, wr, -sl, f, has_prev, has_next)
        edge = ~(has_prev & has_next)
        first = ~has_prev & has_next
        sl_auto = np.where(one | first, common, left)
        sr_auto = np.where(one | first, common, np.where(edge, left, common))
        sl, sr = np.where(auto, sl_auto, sl), np.where(auto, sr_auto, sr)
    return sr, wr, sl, wl


def _bezier_parameter(x1: np.ndarray, x2: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The u in [0, 1] where the Bezier (0, x1, x2, 1) reaches x (bisection; x(u) increases)."""
    lo, hi = np.zeros_like(x), np.ones_like(x)
    for _ in range(40):
        u = 0.5 * (lo + hi)
        w = 1.0 - u
        xu = 3.0 * w * w * u * x1 + 3.0 * w * u * u * x2 + u ** 3
        below = xu < x
        lo, hi = np.where(below, u, lo), np.where(below, hi, u)
    return 0.5 * (lo + hi)


def evaluate(times: np.ndarray, values: np.ndarray, flags: np.ndarray, data: np.ndarray,
             at: np.ndarray, ticks: int = TICKS) -> np.ndarray:
    """A curve's values at ``at`` (ticks, ``ticks`` per second); ``times`` (ticks),
    ``values``, ``flags`` and ``data`` (n, 4) per key."""
    if len(times) == 1:
        return np.full(len(at), float(values[0]))
    seconds = times / ticks
    k = np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 2)
    dt = seconds[k + 1] - seconds[k]
    x = np.clip((at / ticks - seconds[k]) / dt, 0.0, 1.0)
    v0, v1 = values[k], values[k + 1]
    f = flags[k].astype(np.int64)
    out = v0 + x * (v1 - v0)
    constant = (f & CONSTANT) != 0
    out = np.where(constant, np.where(((f & CONSTANT_NEXT) != 0) & (x > 0), v1, v0), out)
    cubic = ((f & CUBIC) != 0) & ~constant
    if np.any(cubic):  # (tangents are needed only then)
        sr, wr, sl, wl = tangents(seconds, values, flags, data)
        x1, x2 = wr[k], 1.0 - wl[k + 1]
        exact = (np.abs(x1 - THIRD) < 1e-6) & (np.abs(x2 - 2 * THIRD) < 1e-6)
        u = np.where(exact, x, _bezier_parameter(x1, x2, x))
        y1 = v0 + wr[k] * dt * sr[k]
        y2 = v1 - wl[k + 1] * dt * sl[k + 1]
        w = 1.0 - u
        bez = w ** 3 * v0 + 3.0 * (w * w * u * y1 + w * u * u * y2) + u ** 3 * v1
        out = np.where(cubic, bez, out)
    out = np.where(at <= times[0], values[0], out)
    return np.where(at >= times[-1], values[-1], out)
