"""Each Kinect's pose from the performer: no board, the tracked body over time.

The points no left/right label changes (``sync.invariant_points``: trunk joints
and each pair's midpoint) of another sensor, taken at the reference's frame
times through the found ``Timing``, are fitted to the reference's by one rigid
motion (Kabsch, weighted), refitted without the points more than three median
residuals off; the offset is then refined to a fraction of a frame by the
residual itself (a few milliseconds move a walking body by millimetres), and in
windows along the take, whose offsets' slope is the other clock's drift.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mocap_cli.solve.sync import Timing, invariant_points

FRAME_GAP = 1.5  # another sensor's frames this many median intervals apart are not interpolated across
REFINE_S = 1.0 / 30.0  # a window's offset is refined within one Kinect frame of the whole's
SEARCH_S = 0.2  # the whole's offset is looked for this far either side of the correlation's (a short
# walk's speeds correlate almost as well a few frames off; where its points meet does not)
WINDOW_S = 6.0  # the drift's windows along the reference, apart (so their errors are too)
DRIFT_CONFIDENCE = 0.995  # a drift is kept when its slope stands out of the windows' scatter at this level
SMOOTH_FRAMES = 2.0  # the points' Gaussian smoothing (sigma, frames) for timing and fitting
INLIER_M = 0.1  # a point farther off than this after the fit counts as this far when timing a window
MAX_DRIFT = 1e-3  # a clock's drift is parts per million; more is no drift but a bad fit


@dataclass
class Pose:
    """Another sensor's camera space in the reference's: ``x_ref = rotation @ x + translation``."""

    rotation: np.ndarray  # (3, 3)
    translation: np.ndarray  # (3,)
    residual: float  # m: median distance of the fitted points after the fit
    points: int  # point samples the fit used

    def apply(self, x: np.ndarray) -> np.ndarray:
        return x @ self.rotation.T + self.translation


def kabsch(target: np.ndarray, source: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) minimising sum w |R source + t - target|^2 over points (N, 3); a rotation (det +1)."""
    w = weights / weights.sum()
    ct, cs = w @ target, w @ source
    h = (source - cs).T @ ((target - ct) * w[:, None])
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return r, ct - r @ cs


def at_times(times: np.ndarray, values: np.ndarray, ok: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``values`` (F, ...) linearly interpolated at ``t``, and whether known there (``ok`` (F, J)
    at both neighbouring frames, which are no gap apart and around ``t``)."""
    times = np.asarray(times, dtype=np.float64)
    k = np.clip(np.searchsorted(times, t, side="right"), 1, len(times) - 1)
    lo, hi = times[k - 1], times[k]
    step = float(np.median(np.diff(times))) if len(times) > 1 else 1.0
    u = np.clip((t - lo) / np.maximum(hi - lo, 1e-9), 0.0, 1.0)
    shape = (-1,) + (1,) * (values.ndim - 1)
    out = values[k - 1] * (1 - u.reshape(shape)) + values[k] * u.reshape(shape)
    inside = (t >= times[0]) & (t <= times[-1]) & (hi - lo <= FRAME_GAP * step)
    return out, ok[k - 1] & ok[k] & inside[:, None]


def _points(body: tuple) -> tuple:
    """(times from the first frame, invariant points smoothed over ``SMOOTH_FRAMES``, tracked) of
    one recording. Smoothed, a point between two frames is no less noisy than one at a frame,
    so the residual does not pull an offset towards the half frame."""
    from scipy.ndimage import gaussian_filter1d

    times, pos, states = body
    pts, ok = invariant_points(pos, states)
    return times - times[0], gaussian_filter1d(pts, SMOOTH_FRAMES, axis=0, mode="nearest"), ok


def _pairs(ref: tuple, other: tuple, timing: Timing, span=None):
    """Matched points (N, 3) of ``ref`` and of ``other`` (each as ``_points`` gives) at ref's frame
    times (within ``span``: (start, end) s of ref's clock)."""
    t, a, aok = ref
    ot, b, bok = other
    b, bok = at_times(ot, b, bok, timing.from_reference(t))
    use = aok & bok
    if span is not None:
        use &= ((t >= span[0]) & (t < span[1]))[:, None]
    return a[use], b[use]


def _fit(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, int]:
    keep = np.ones(len(a), dtype=bool)
    for _ in range(3):
        r, t = kabsch(a[keep], b[keep], np.ones(int(keep.sum())))
        d = np.linalg.norm(b @ r.T + t - a, axis=-1)
        keep = d <= max(3.0 * float(np.median(d[keep])), 0.02)
    return r, t, float(np.median(d[keep])), int(keep.sum())


def _best_offset(cost, around: float, reach: float = REFINE_S) -> float:
    """The offset within ``reach`` of ``around`` that minimises ``cost`` (``around`` if none is
    better): the best of a scan in steps of half a Kinect frame, refined within a step."""
    from scipy.optimize import minimize_scalar

    step = REFINE_S / 2
    scan = around + np.arange(-np.floor(reach / step), np.floor(reach / step) + 1) * step
    start = float(scan[int(np.argmin([cost(o) for o in scan]))])
    found = minimize_scalar(cost, bounds=(start - step, start + step), method="bounded", options={"xatol": 2e-4})
    return float(found.x) if np.isfinite(found.fun) and found.fun <= cost(around) else around


def _drift(ref: tuple, other: tuple, pose: "Pose", timing: Timing) -> Timing:
    """``timing`` with the drift of ``other``'s clock: each window's offset (by the residual,
    the pose fixed) fitted by a line over the windows' times; kept when it stands out of the
    windows' scatter (Student's t at ``DRIFT_CONFIDENCE``) and is a clock's (within
    ``MAX_DRIFT``)."""
    end = float(ref[0][-1])
    centres, found = [], []
    for start in np.arange(0.0, end - WINDOW_S + 1e-9, WINDOW_S):
        span = (start, start + WINDOW_S)

        def cost(o, span=span):  # the mean square of the points within 10 cm: smooth in the offset
            a, b = _pairs(ref, other, replace(timing, offset=o), span)
            d2 = np.sum((pose.apply(b) - a) ** 2, axis=-1)
            return float(np.mean(np.minimum(d2, INLIER_M ** 2))) if len(a) >= 30 else np.inf

        if np.isfinite(cost(timing.offset)):
            centres.append(start + WINDOW_S / 2 - timing.offset)  # on the other's clock
            found.append(_best_offset(cost, timing.offset))
    if len(found) < 4:
        return replace(timing, windows=len(found))
    x, y = np.array(centres), np.array(found)
    keep = np.ones(len(x), dtype=bool)
    for _ in range(2):  # a window the residual placed badly is left out
        coef = np.polyfit(x[keep], y[keep], 1)
        resid = y - np.polyval(coef, x)
        spread = 1.4826 * np.median(np.abs(resid[keep])) + 1e-4
        keep = np.abs(resid) <= 3 * spread
    coef, cov = np.polyfit(x[keep], y[keep], 1, cov="unscaled") if keep.sum() >= 4 else (coef, None)
    if cov is None:
        return replace(timing, windows=len(found))
    from scipy.stats import t as student

    resid = y[keep] - np.polyval(coef, x[keep])
    dof = int(keep.sum()) - 2
    sigma = float(np.sqrt(cov[0, 0] * np.sum(resid ** 2) / dof))
    bound = float(student.ppf(DRIFT_CONFIDENCE, dof)) * sigma  # the least drift the windows can tell from none
    if abs(coef[0]) > bound and abs(coef[0]) <= MAX_DRIFT:
        return replace(timing, offset=float(coef[1]), drift=float(coef[0]), drift_bound=bound, windows=len(found))
    return replace(timing, drift_bound=bound, windows=len(found))


def calibrate(ref: tuple, other: tuple, timing: Timing) -> tuple[Pose, Timing]:
    """The pose of sensor ``other`` in ``ref``'s camera space (each (times, positions (F, 25, 3),
    states (F, 25))), and ``timing`` with its offset refined by the fit's residual and the
    drift of the other's clock."""
    ref, other = _points(ref), _points(other)

    def residual(t: Timing):
        a, b = _pairs(ref, other, t)
        if len(a) < 30:
            return np.inf, None
        r, tr, res, n = _fit(a, b)
        return res, (r, tr, n)

    timing = replace(timing, offset=_best_offset(lambda o: residual(replace(timing, offset=o))[0], timing.offset,
                                                 SEARCH_S))
    res, fit = residual(timing)
    if fit is None:
        raise ValueError("the recordings share too few tracked frames to place one sensor against the other")
    timing = _drift(ref, other, Pose(fit[0], fit[1], res, fit[2]), timing)
    res, (r, t, n) = residual(timing)
    return Pose(r, t, res, n), timing
