"""Jitter filters over arrays with the time axis first, and their rotation forms.

Vector filters take ``values`` of shape (F, ...) and filter every channel
independently. Units: ``times`` in seconds, frequencies in Hz; the 1-euro
``beta`` multiplies a speed in the values' units per second (metres/s for
positions, radians/s for rotations), and the Holt radii are in the values'
units (metres for positions, radians for rotations).

Rotations (F, ..., 4) are made hemisphere-continuous first; zero-phase
filters then work on log-map vectors relative to a slowly varying reference
rotation, causal filters step with slerp (1-euro) or on the continuous
quaternion with renormalisation (Holt). Outputs are unit and continuous.

Missing samples (a ``valid`` mask, False where confidence is 0) are bridged
by interpolation before filtering, so they are not smeared into their
neighbours; a channel with a single valid sample is left as it is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formats import rotations as rot
from mocap_cli.errors import InputError, ParamError
from mocap_cli.params import Param, check_all

METHODS = ("one-euro", "holt", "butterworth", "savgol")
BLOCK_SAMPLES = 1 << 20  # frames x joints filtered together (joints are independent): bounds the temporaries
CAUSAL = ("one-euro", "holt")


# -- 1-euro ---------------------------------------------------------------


def _alpha(cutoff, te):
    tau = 1.0 / (2.0 * np.pi * cutoff)
    return 1.0 / (1.0 + tau / te)


def one_euro(values, times, min_cutoff: float = 1.0, beta: float = 0.0, d_cutoff: float = 1.0) -> np.ndarray:
    """The 1-euro filter (Casiez et al. 2012) in its current reference form: the
    derivative is taken against the previous *filtered* value.

    ``min_cutoff``, ``d_cutoff`` in Hz; ``beta`` per (values' unit / s).
    """
    x = np.asarray(values, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    out = np.empty_like(x)
    if len(x) == 0:
        return out
    out[0] = x[0]
    dx_hat = np.zeros_like(x[0])
    for i in range(1, len(x)):
        te = t[i] - t[i - 1]
        dx = (x[i] - out[i - 1]) / te
        dx_hat = dx_hat + _alpha(d_cutoff, te) * (dx - dx_hat)
        cutoff = min_cutoff + beta * np.abs(dx_hat)
        out[i] = out[i - 1] + _alpha(cutoff, te) * (x[i] - out[i - 1])
    return out


def one_euro_rotations(q, times, min_cutoff: float = 1.0, beta: float = 0.0, d_cutoff: float = 1.0) -> np.ndarray:
    """1-euro for unit quaternions (F, ..., 4): slerp as the low-pass step, the
    angular speed (rad/s) against the previous filtered rotation as the derivative."""
    q = rot.continuous(q, axis=0)
    t = np.asarray(times, dtype=np.float64)
    out = np.empty_like(q)
    if len(q) == 0:
        return out
    out[0] = q[0]
    speed_hat = np.zeros(q.shape[1:-1])
    for i in range(1, len(q)):
        out[i], speed_hat = one_euro_rotation_step(out[i - 1], speed_hat, q[i], t[i] - t[i - 1],
                                                   min_cutoff, beta, d_cutoff)
    return out


def one_euro_rotation_step(previous, speed_hat, q, te: float, min_cutoff: float = 1.0, beta: float = 0.0,
                           d_cutoff: float = 1.0):
    """One step of ``one_euro_rotations`` (a live filter's): the filtered rotations and the
    smoothed angular speed after the sample ``q``, ``te`` seconds after ``previous``."""
    speed = rot.angle_between(previous, q) / te
    speed_hat = speed_hat + _alpha(d_cutoff, te) * (speed - speed_hat)
    return rot.slerp(previous, q, _alpha(min_cutoff + beta * speed_hat, te)), speed_hat


# -- Holt double exponential (Kinect SDK joint filter) --------------------------


@dataclass(frozen=True)
class HoltParams:
    """Smoothing, correction, prediction; jitter and max-deviation radii (values' units)."""

    smoothing: float = 0.25
    correction: float = 0.25
    prediction: float = 0.25
    jitter_radius: float = 0.03
    max_deviation_radius: float = 0.05


HOLT_PRESETS = {
    "default": HoltParams(0.5, 0.5, 0.5, 0.05, 0.04),
    "somewhat-latent": HoltParams(0.5, 0.1, 0.5, 0.1, 0.1),
    "very-smooth": HoltParams(0.7, 0.3, 1.0, 1.0, 1.0),
    "kinect-v2": HoltParams(0.25, 0.25, 0.25, 0.03, 0.05),
}


def holt(positions, confidence=None, smoothing: float = 0.25, correction: float = 0.25,
         prediction: float = 0.25, jitter_radius: float = 0.03, max_deviation_radius: float = 0.05) -> np.ndarray:
    """The Kinect SDK's Holt double-exponential joint filter over (F, J, D) positions.

    Per joint: reset on an all-zero position; the first frame passes raw, the
    second is the mean of the first two; then a jitter step (within
    ``jitter_radius`` of the last output, blend toward it), the Holt step,
    prediction by ``prediction`` trends, and a clamp to
    ``max_deviation_radius`` of the raw value. Joints with confidence 0.5
    (inferred) get both radii doubled. Radii in the positions' units.
    """
    x = np.asarray(positions, dtype=np.float64)
    squeeze = x.ndim == 2
    if squeeze:
        x = x[:, None]
    F, J = x.shape[:2]
    conf = np.ones((F, J)) if confidence is None else np.asarray(confidence, dtype=np.float64).reshape(F, J)
    out = np.empty_like(x)
    filtered = np.zeros(x.shape[1:])
    trend = np.zeros(x.shape[1:])
    prev_raw = np.zeros(x.shape[1:])
    count = np.zeros(J, dtype=np.int64)
    S, C, P = smoothing, correction, prediction
    for i in range(F):
        raw = x[i]
        inferred = (conf[i] > 0) & (conf[i] < 1)
        jr = np.maximum(np.where(inferred, 2.0 * jitter_radius, jitter_radius), 1e-4)[:, None]
        md = np.where(inferred, 2.0 * max_deviation_radius, max_deviation_radius)[:, None]
        count = np.where(np.all(raw == 0, axis=-1), 0, count)
        first, second, rest = count == 0, count == 1, count >= 2
        new_f = np.empty_like(raw)
        new_t = np.empty_like(raw)
        new_f[first] = raw[first]
        new_t[first] = 0.0
        mid = 0.5 * (raw + prev_raw)
        new_f[second] = mid[second]
        new_t[second] = ((mid - filtered) * C + trend * (1 - C))[second]
        diff = raw - filtered
        length = np.linalg.norm(diff, axis=-1, keepdims=True)
        jittered = np.where(length <= jr, raw * (length / jr) + filtered * (1 - length / jr), raw)
        smooth = jittered * (1 - S) + (filtered + trend) * S
        new_f[rest] = smooth[rest]
        new_t[rest] = ((smooth - filtered) * C + trend * (1 - C))[rest]
        predicted = new_f + new_t * P
        dev = predicted - raw
        dlen = np.linalg.norm(dev, axis=-1, keepdims=True)
        scale = np.where(dlen > md, md / np.where(dlen > 0, dlen, 1.0), 1.0)
        out[i] = np.where(dlen > md, predicted * scale + raw * (1 - scale), predicted)
        filtered, trend, prev_raw = new_f, new_t, raw
        count = count + 1
    return out[:, 0] if squeeze else out


def holt_rotations(q, confidence=None, **params) -> np.ndarray:
    """Holt on hemisphere-continuous quaternions (F, J, 4), renormalised; radii in radians
    (a quaternion's chord is half the angle, so radii are halved internally)."""
    q = rot.continuous(q, axis=0)
    for key in ("jitter_radius", "max_deviation_radius"):
        if key in params:
            params[key] = params[key] / 2.0
    return rot.normalize(holt(q, confidence, **params))


# -- zero-phase filters ------------------------------------------------------------


def butterworth(values, fps: float, cutoff: float | str = 6.0, order: int = 4, chosen: list | None = None) -> np.ndarray:
    """Zero-phase Butterworth low-pass (scipy ``butter`` + ``filtfilt``) along axis 0.

    ``cutoff`` in Hz, or ``"auto"`` for Winter's residual analysis per call (the cutoff it
    chose is appended to ``chosen``). ``filtfilt`` runs the order-``order`` filter forward
    and backward (no lag).
    """
    x = np.asarray(values, dtype=np.float64)
    if cutoff == "auto":
        cutoff = residual_cutoff(x, fps, order)
        if chosen is not None:
            chosen.append(cutoff)
    nyquist = 0.5 * fps
    if not 0 < cutoff < nyquist:
        raise ValueError(f"cutoff must be between 0 and the Nyquist frequency {nyquist:g} Hz, got {cutoff:g}")
    from scipy import signal  # on use: importing scipy.signal takes a second

    b, a = signal.butter(order, cutoff / nyquist)
    padlen = min(3 * max(len(a), len(b)), len(x) - 1)
    if padlen < 1:
        return x.copy()
    return signal.filtfilt(b, a, x, axis=0, padlen=padlen)


def residual_cutoff(values, fps: float, order: int = 4) -> float:
    """Winter's residual analysis: the cutoff (Hz) where the residual between the
    signal and its filtered version meets the noise level extrapolated from the
    residual's linear high-frequency tail (tends to oversmooth)."""
    x = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    nyquist = 0.5 * fps
    cutoffs = np.linspace(0.5, 0.9 * nyquist, 40)
    residual = np.array([np.sqrt(np.mean((x - butterworth(x, fps, c, order)) ** 2)) for c in cutoffs])
    tail = cutoffs >= 0.5 * cutoffs[-1]
    slope, intercept = np.polyfit(cutoffs[tail], residual[tail], 1)
    below = np.flatnonzero(residual <= intercept)
    return float(cutoffs[below[0]] if below.size else cutoffs[-1])


def savgol(values, window: int = 11, order: int = 2) -> np.ndarray:
    """Savitzky-Golay smoothing along axis 0; ``window`` odd and above ``order``
    (shrunk to fit a short series)."""
    x = np.asarray(values, dtype=np.float64)
    if window <= order:
        raise ValueError(f"the window ({window}) must exceed the polynomial order ({order})")
    window = min(window | 1, len(x) if len(x) % 2 else len(x) - 1)
    if window <= order:
        return x.copy()
    from scipy import signal

    return signal.savgol_filter(x, window, order, axis=0, mode="interp")


def _reference(q, window: int) -> np.ndarray:
    """A slowly varying reference rotation: normalised moving average of the
    continuous quaternions over ``window`` frames."""
    kernel = np.ones(window) / window
    pad = window // 2
    padded = np.concatenate([np.repeat(q[:1], pad, 0), q, np.repeat(q[-1:], pad, 0)], axis=0)
    avg = np.apply_along_axis(lambda s: np.convolve(s, kernel, mode="valid"), 0, padded)
    return rot.normalize(avg[: len(q)])


def zero_phase_rotations(q, fps: float, smooth, window_s: float = 0.5) -> np.ndarray:
    """Filter rotations (F, ..., 4) with a zero-phase vector filter ``smooth(vectors)``
    in log-map space relative to a running reference (``window_s`` seconds)."""
    q = rot.continuous(q, axis=0)
    ref = _reference(q, max(3, int(round(window_s * fps)) | 1))
    v = rot.log(rot.mul(rot.conjugate(ref), q))
    return rot.mul(ref, rot.exp(smooth(v)))


# -- gaps ---------------------------------------------------------------------


def bridge(values, valid) -> np.ndarray:
    """Fill samples where ``valid`` is False (per channel group, shape (F, ...)) by
    linear interpolation in time between valid neighbours (held at the ends)."""
    x = np.array(values, dtype=np.float64, copy=True)
    valid = np.asarray(valid, dtype=bool)
    F = len(x)
    flat_x = x.reshape(F, -1, x.shape[-1]) if x.ndim > valid.ndim else x.reshape(F, -1, 1)
    flat_v = valid.reshape(F, -1)
    frames = np.arange(F)
    for j in range(flat_v.shape[1]):
        ok = flat_v[:, j]
        if ok.all() or not ok.any():
            continue
        for c in range(flat_x.shape[2]):
            flat_x[~ok, j, c] = np.interp(frames[~ok], frames[ok], flat_x[ok, j, c])
    return flat_x.reshape(x.shape)


def jitter(values) -> float:
    """RMS of the second difference along axis 0 (values' units per frame^2)."""
    x = np.asarray(values, dtype=np.float64)
    if len(x) < 3:
        return 0.0
    acc = x[2:] - 2 * x[1:-1] + x[:-2]
    if x.ndim >= 2 and x.shape[-1] in (3, 4):
        acc = np.linalg.norm(acc, axis=-1)
    return float(np.sqrt(np.mean(acc ** 2)))


# -- Motion-level entry point ---------------------------------------------------------


def selected_joints(motion, groups=None) -> np.ndarray:
    """Indices of the joints in ``groups`` (names), or every joint when None."""
    if groups is None:
        return np.arange(len(motion.skeleton))
    unknown = [g for g in groups if g not in motion.groups]
    if unknown:
        raise InputError(f"unknown group(s) {', '.join(unknown)}; this motion has {', '.join(motion.groups)}")
    return np.unique(np.concatenate([motion.groups[g] for g in groups])) if groups else np.zeros(0, dtype=np.int64)


def _vector_filter(method: str, times, fps: float, params: dict, chosen: list | None = None):
    if method == "one-euro":
        return lambda v, conf: one_euro(v, times, **params)
    if method == "holt":
        return lambda v, conf: holt(v, conf, **params)
    if method == "butterworth":
        return lambda v, conf: butterworth(v, fps, **params, chosen=chosen)
    if method == "savgol":
        return lambda v, conf: savgol(v, **params)
    raise ValueError(f"unknown filter {method!r}; choose from {', '.join(METHODS)}")


def _rotation_filter(method: str, times, fps: float, params: dict, chosen: list | None = None):
    if method == "one-euro":
        return lambda q, conf: one_euro_rotations(q, times, **params)
    if method == "holt":
        return lambda q, conf: holt_rotations(q, conf, **params)
    vector = _vector_filter(method, times, fps, params, chosen)
    return lambda q, conf: zero_phase_rotations(q, fps, lambda v: vector(v, conf))


# Each method's parameters: default, valid range, help; the one place they are defined
# (the CLI's options, the solve and demo pipelines and the benchmarks all use these).
# The 1-euro defaults are the ones the filter benchmark tuned on Kinect-like noise.
PARAMETERS: dict[str, tuple[Param, ...]] = {
    "one-euro": (
        Param("min_cutoff", 1.0, "cutoff at rest, Hz", low=0, low_open=True),
        Param("beta", 6.0, "cutoff per unit of speed (per m/s for positions, per rad/s for rotations)", low=0),
        Param("d_cutoff", 1.0, "cutoff of the speed estimate, Hz", low=0, low_open=True),
    ),
    "holt": (  # the SDK's ranges (TransformSmoothParameters); unset values come from the preset
        Param("preset", "kinect-v2", "the Kinect SDK's parameter sets", choices=tuple(HOLT_PRESETS)),
        Param("smoothing", None, "smoothing", low=0, high=1),
        Param("correction", None, "trend correction", low=0, high=1),
        Param("prediction", None, "frames of prediction", low=0, high=10),
        Param("jitter_radius", None, "metres (radians for rotations)", low=0),
        Param("max_deviation_radius", None, "metres (radians for rotations)", low=0),
    ),
    "butterworth": (
        Param("cutoff", 6.0, "cutoff in Hz (below half the frame rate), or 'auto' (Winter's residual analysis)",
              low=0, low_open=True, words=("auto",)),
        Param("order", 4, "filter order", low=1, high=10, integer=True),
    ),
    "savgol": (
        Param("window", 11, "window in frames, odd", low=3, integer=True, odd=True),
        Param("order", 2, "polynomial order, below the window", low=0, high=10, integer=True),
    ),
}


def parameters(method: str, **given) -> dict:
    """The full, checked parameters of ``method``: ``given`` values over the defaults.
    Raises ``ParamError`` naming the parameter for a value out of range."""
    if method not in PARAMETERS:
        raise InputError(f"unknown filter {method!r}; choose from {', '.join(METHODS)}")
    params = check_all(PARAMETERS[method], given, f"--method {method}")
    if method == "holt":
        preset = HOLT_PRESETS[params.pop("preset")].__dict__
        params = {k: preset[k] if v is None else v for k, v in params.items()}
    if method == "savgol" and params["order"] >= params["window"]:
        raise ParamError("order", f"must be below the window ({params['window']}), found {params['order']}")
    return params


def check_rate(method: str, params: dict, fps: float) -> None:
    """Refuse a Butterworth cutoff at or above the Nyquist frequency of a take at ``fps``."""
    if method == "butterworth" and params["cutoff"] != "auto" and params["cutoff"] >= 0.5 * fps:
        raise ParamError("cutoff", f"must be below half the frame rate ({0.5 * fps:g} Hz for this "
                                   f"{fps:g} fps take), found {params['cutoff']:g}")


def filter_motion(motion, method: str, groups=None, **params):
    """Filter ``motion``'s rotations and animated translations of the joints in
    ``groups`` with ``method`` (one of ``METHODS``) and its ``parameters``
    (defaults for those not given); returns a new Motion.

    Missing samples (confidence 0) are bridged first and keep confidence 0;
    a joint with fewer than two valid samples is left unchanged.
    """
    params = parameters(method, **params)
    check_rate(method, params, motion.fps)
    joints = selected_joints(motion, groups)
    valid = motion.confidence > 0
    use = joints[valid[:, joints].sum(axis=0) >= 2]
    out_r = motion.rotations.copy()
    out_t = motion.translations.copy()
    chosen = {"rotations": [], "translations": []}  # the cutoffs Winter's analysis chose ('auto')
    if len(use) and motion.frames >= 3:
        fps = motion.fps
        rotations = _rotation_filter(method, motion.times, fps, params, chosen["rotations"])
        vectors = _vector_filter(method, motion.times, fps, params, chosen["translations"])
        # joints are filtered independently: a few at a time keeps the temporaries small, except
        # for Butterworth's 'auto' cutoff, which is found from all the joints' residuals together
        together = method == "butterworth" and params["cutoff"] == "auto"
        per_block = max(1, BLOCK_SAMPLES // motion.frames)  # a long take: a few joints at a time
        for part in [use] if together else np.array_split(use, -(-len(use) // per_block)):
            q = rot.continuous(motion.rotations[:, part], axis=0)
            q = rot.normalize(bridge(q, valid[:, part]))
            out_r[:, part] = rotations(q, motion.confidence[:, part])
            moving = part[np.any(np.ptp(motion.translations[:, part], axis=0) > 0, axis=-1)]
            if len(moving):
                t = bridge(motion.translations[:, moving], valid[:, moving])
                out_t[:, moving] = vectors(t, motion.confidence[:, moving])
    meta = {**motion.meta, "filter": {"method": method, "groups": list(groups) if groups else None, **params}}
    if any(chosen.values()):
        meta["filter"]["chosen_cutoff_hz"] = {k: v[0] for k, v in chosen.items() if v}
    return motion.replace(rotations=out_r, translations=out_t, meta=meta)
