"""Time alignment of Kinect body recordings of one performance by their content.

No clapper and no shared clock: each recording's motion becomes signals that
neither the sensor's place in the room nor the SDK's left/right labels change
(the speed of the trunk joints and of each left/right pair's midpoint, and how
fast each pair's separation changes), sampled at ``SIGNAL_HZ`` on the
recording's own clock. The offset is the lag of the best normalised cross-
correlation over the whole overlap (``calibrate`` refines it and finds the drift).
A time ``t`` of the other recording is ``offset + (1 + drift) * t`` on the
reference's clock (seconds from each recording's first frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from devices import kinect2

SIGNAL_HZ = 60.0  # the signals' rate: a lag is found to a fraction of a sample by a parabola
MIN_OVERLAP_S = 3.0  # lags that leave less of the two recordings overlapping are not considered
GAP_S = 0.1  # samples this far apart leave a gap (no signal) between them
SMOOTH_S = 0.07  # positions smoothed over this (Gaussian sigma) before speeds: the sensor's noise is white
NAMES = list(kinect2.JOINT_TYPES)
TRUNK = [NAMES.index(n) for n in ("SpineBase", "SpineMid", "SpineShoulder", "Neck", "Head")]
PAIRS = [(NAMES.index(f"{p}Left"), NAMES.index(f"{p}Right"))
         for p in ("Shoulder", "Elbow", "Wrist", "Hand", "Hip", "Knee", "Ankle", "Foot")]


@dataclass
class Timing:
    """How another recording's clock maps onto the reference's."""

    offset: float  # s: the other's first frame on the reference's clock
    drift: float  # the other's clock runs (1 + drift) times as fast as the reference's seconds
    score: float  # the peak's normalised correlation, 0..1
    drift_bound: float = 0.0  # the least drift the windows could tell from none
    windows: int = 0

    def to_reference(self, t: np.ndarray) -> np.ndarray:
        return self.offset + (1.0 + self.drift) * np.asarray(t, dtype=np.float64)

    def from_reference(self, t: np.ndarray) -> np.ndarray:
        return (np.asarray(t, dtype=np.float64) - self.offset) / (1.0 + self.drift)


def invariant_points(pos: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (F, 13, 3) no left/right label changes (the trunk joints, each pair's midpoint)
    and whether each was tracked (F, 13); ``pos`` (F, 25, 3), ``states`` (F, 25) SDK order."""
    left, right = [a for a, _ in PAIRS], [b for _, b in PAIRS]
    pts = np.concatenate([pos[:, TRUNK], 0.5 * (pos[:, left] + pos[:, right])], axis=1)
    seen = states == kinect2.TRACKED
    ok = np.concatenate([seen[:, TRUNK], seen[:, left] & seen[:, right]], axis=1)
    return pts, ok


def signals(times: np.ndarray, pos: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(signals (N, 21), valid (N, 21)) on a ``SIGNAL_HZ`` grid from the first frame: the
    invariant points' speeds and the pairs' separation rates, each normalised by its
    median and spread and clipped to 5 spreads; zero where unknown."""
    from scipy.ndimage import gaussian_filter1d

    times = np.asarray(times, dtype=np.float64) - times[0]
    pts, ok = invariant_points(pos, states)
    sep = np.linalg.norm(pos[:, [a for a, _ in PAIRS]] - pos[:, [b for _, b in PAIRS]], axis=-1)
    sep_ok = ok[:, len(TRUNK):]
    grid = np.arange(0.0, times[-1], 1.0 / SIGNAL_HZ)
    k = np.clip(np.searchsorted(times, grid, side="right"), 1, len(times) - 1)
    inside = (times[k] - times[k - 1]) <= GAP_S
    values = np.concatenate([pts.reshape(len(times), -1), sep], axis=1)
    valid = np.concatenate([np.repeat(ok, 3, axis=1), sep_ok], axis=1)
    # each column sampled from its own valid frames, so a lost joint is no jump
    on = np.empty((len(grid), values.shape[1]))
    good = np.empty_like(on, dtype=bool)
    for c in range(values.shape[1]):
        frames = np.flatnonzero(valid[:, c])
        if len(frames) < 2:
            on[:, c], good[:, c] = 0.0, False
            continue
        on[:, c] = np.interp(grid, times[frames], values[frames, c])
        j = np.clip(np.searchsorted(times[frames], grid, side="right"), 1, len(frames) - 1)
        good[:, c] = inside & ((times[frames][j] - times[frames][j - 1]) <= GAP_S)
    on = gaussian_filter1d(on, SMOOTH_S * SIGNAL_HZ, axis=0, mode="nearest")
    P = len(TRUNK) + len(PAIRS)
    speed = np.linalg.norm(np.diff(on[:, : 3 * P].reshape(len(grid), P, 3), axis=0), axis=-1) * SIGNAL_HZ
    rate = np.diff(on[:, 3 * P:], axis=0) * SIGNAL_HZ
    sig = np.concatenate([speed, rate], axis=1)
    pv = good[:, : 3 * P].reshape(len(grid), P, 3).all(axis=-1)
    v = np.concatenate([pv[1:] & pv[:-1], good[1:, 3 * P:] & good[:-1, 3 * P:]], axis=1)
    out = np.zeros_like(sig)
    for c in range(sig.shape[1]):
        x = sig[v[:, c], c]
        if len(x) < 10:
            v[:, c] = False
            continue
        mid = np.median(x)
        spread = 1.4826 * np.median(np.abs(x - mid)) + 1e-6
        out[:, c] = np.where(v[:, c], np.clip((sig[:, c] - mid) / spread, -5.0, 5.0), 0.0)
    return out, v


def _xcorr(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Sum over columns of sum_t a[t + lag] * b[t] for lag = -(len(b) - 1) .. len(a) - 1."""
    n = len(a) + len(b) - 1
    size = 1 << int(np.ceil(np.log2(max(n, 1))))
    fa = np.fft.rfft(a, size, axis=0)
    fb = np.fft.rfft(b[::-1], size, axis=0)
    return np.fft.irfft((fa * fb).sum(axis=1), size)[:n]


def correlation(a, va, b, vb) -> tuple[np.ndarray, np.ndarray]:
    """(lags in samples, normalised correlation) of signals ``a`` against ``b``: at lag L,
    sample t of ``b`` meets sample t + L of ``a``; only where both are valid."""
    a, b = a * va, b * vb
    num = _xcorr(a, b)
    ea, eb = _xcorr(a * a, vb.astype(float)), _xcorr(va.astype(float), b * b)
    count = _xcorr(va.astype(float), vb.astype(float))
    r = num / np.sqrt(np.maximum(ea * eb, 1e-12))
    lags = np.arange(-(len(b) - 1), len(a))
    overlap = count / a.shape[1]
    # recordings of one performance overlap mostly: a lag that leaves less than half of the
    # shorter one overlapping must correlate better to win
    shorter = min(va.any(axis=1).sum(), vb.any(axis=1).sum())
    r = r * np.sqrt(np.clip(overlap / (0.5 * max(shorter, 1)), 0.0, 1.0))
    return lags, np.where(overlap >= MIN_OVERLAP_S * SIGNAL_HZ, r, -np.inf)


def _peak(lags: np.ndarray, r: np.ndarray) -> tuple[float, float]:
    """(lag of the peak refined by a parabola through it and its neighbours, peak value)."""
    k = int(np.argmax(r))
    if 0 < k < len(r) - 1 and np.isfinite(r[k - 1]) and np.isfinite(r[k + 1]):
        d = r[k - 1] - 2 * r[k] + r[k + 1]
        shift = 0.5 * (r[k - 1] - r[k + 1]) / d if d < 0 else 0.0
        return float(lags[k] + np.clip(shift, -0.5, 0.5)), float(r[k])
    return float(lags[k]), float(r[k])


def align(ref: tuple, other: tuple) -> Timing:
    """The ``Timing`` of recording ``other`` against ``ref`` (its offset; no drift), each (times,
    positions (F, 25, 3), states (F, 25)) of one person."""
    a, va = signals(*ref)
    b, vb = signals(*other)
    lags, r = correlation(a, va, b, vb)
    if not np.isfinite(r).any():
        raise ValueError(f"the recordings overlap by less than {MIN_OVERLAP_S:g} s of motion")
    lag, score = _peak(lags, r)
    return Timing(lag / SIGNAL_HZ, 0.0, score)
