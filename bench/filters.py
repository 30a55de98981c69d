"""Filter quality and speed on a simulated noisy Kinect take with known truth.

Truth: CMU 01_01 (from its second frame) retargeted onto the Kinect v2 skeleton and
resampled to 30 Hz. Input: its joint positions with Kinect-like noise,
white Gaussian with a 3-D RMS of 20 mm on the trunk, 28 mm at elbows, wrists,
knees and ankles, 35 mm at hands, thumbs, hand tips and feet. Each method
filters the positions; against the truth we report RMS position error (mm),
jitter (RMS second difference, mm/frame^2) of the output and of its error
(the acceleration error, what smoothing can remove), lag (frames, the delay
maximising the cross-correlation of filtered and true velocities at the
fastest 25 % of hand and foot samples) and throughput (joint-samples/s).

Run: ``python bench/filters.py [--seed 0]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import formats  # noqa: E402
from formats import skeletons  # noqa: E402
from mocap_cli import filters  # noqa: E402
from mocap_cli.retarget import retarget  # noqa: E402

NOISE_MM = {"trunk": 20.0, "limb": 28.0, "tip": 35.0}
LIMB = ("Elbow", "Wrist", "Knee", "Ankle")
TIP = ("Hand", "Thumb", "Foot")
FPS = 30.0


def truth_and_noisy(seed: int):
    cmu = formats.read(ROOT / "tests" / "data" / "bvh" / "assimp_01_01.bvh")
    cmu = cmu.slice(cmu.times[1])  # frame 0 is the T-pose the capture starts from, a 1 m jump away
    kin = retarget(cmu, skeletons.kinect_v2()).resample(FPS)
    _, truth = kin.world()
    names = kin.skeleton.names
    sigma = np.array([NOISE_MM["tip"] if n.startswith(TIP) else NOISE_MM["limb"] if n.startswith(LIMB)
                      else NOISE_MM["trunk"] for n in names]) / 1000.0
    rng = np.random.default_rng(seed)
    noisy = truth + rng.normal(0.0, 1.0, truth.shape) * (sigma / np.sqrt(3.0))[None, :, None]
    fast = np.array([n.startswith(TIP) for n in names])
    return truth, noisy, fast, kin.times


def lag_frames(out, truth, fast) -> float:
    """Delay (frames, sub-frame by a parabola) maximising the velocity cross-correlation
    on the fastest quarter of the hand and foot samples."""
    v_true = np.diff(truth[:, fast], axis=0)
    v_out = np.diff(out[:, fast], axis=0)
    speed = np.linalg.norm(v_true, axis=-1)
    mask = (speed >= np.quantile(speed, 0.75))[..., None]
    lags = np.arange(-6, 7)
    n = len(v_true)
    corr = []
    for k in lags:
        a = v_out[max(k, 0):n + min(k, 0)]
        b = (v_true * mask)[max(-k, 0):n - max(k, 0)]
        corr.append(np.sum(a * b))
    i = int(np.argmax(corr))
    if 0 < i < len(lags) - 1:
        c0, c1, c2 = corr[i - 1], corr[i], corr[i + 1]
        return float(lags[i] + 0.5 * (c0 - c2) / (c0 - 2 * c1 + c2))
    return float(lags[i])


def methods(times):
    return {
        "raw": lambda x: x,
        "one-euro 1 Hz, beta 6": lambda x: filters.one_euro(x, times, min_cutoff=1.0, beta=6.0, d_cutoff=1.0),
        "one-euro 0.5 Hz, beta 3": lambda x: filters.one_euro(x, times, min_cutoff=0.5, beta=3.0, d_cutoff=1.0),
        "holt kinect-v2 preset": lambda x: filters.holt(x, None, **filters.HOLT_PRESETS["kinect-v2"].__dict__),
        "holt default preset": lambda x: filters.holt(x, None, **filters.HOLT_PRESETS["default"].__dict__),
        "holt very-smooth preset": lambda x: filters.holt(x, None, **filters.HOLT_PRESETS["very-smooth"].__dict__),
        "butterworth 6 Hz": lambda x: filters.butterworth(x, FPS, 6.0),
        "butterworth 4 Hz": lambda x: filters.butterworth(x, FPS, 4.0),
        "butterworth 3 Hz": lambda x: filters.butterworth(x, FPS, 3.0),
        "butterworth auto": lambda x: filters.butterworth(x, FPS, "auto"),
        "savgol 11/2": lambda x: filters.savgol(x, 11, 2),
        "savgol 21/2": lambda x: filters.savgol(x, 21, 2),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    truth, noisy, fast, times = truth_and_noisy(args.seed)
    F, J = truth.shape[:2]
    raw_err = raw_jit = raw_acc = None
    print(f"{F} frames x {J} joints at {FPS:g} Hz; truth jitter "
          f"{filters.jitter(truth * 1000):.2f} mm/frame^2")
    print(f"{'method':28s} {'error mm':>9s} {'jitter':>8s} {'vs raw':>7s} {'acc err':>8s} {'vs raw':>7s} "
          f"{'lag fr':>7s} {'Mjs/s':>7s}")
    for name, fn in methods(times).items():
        t = time.perf_counter()
        out = fn(noisy)
        secs = time.perf_counter() - t
        err = float(np.sqrt(np.mean(np.sum((out - truth) ** 2, axis=-1)))) * 1000
        jit = filters.jitter(out * 1000)
        acc = filters.jitter((out - truth) * 1000)
        if raw_err is None:
            raw_jit, raw_acc = jit, acc
            raw_err = err
        rate = F * J / secs / 1e6 if secs > 0 else float("inf")
        print(f"{name:28s} {err:9.1f} {jit:8.2f} {raw_jit / jit:6.1f}x {acc:8.2f} {raw_acc / acc:6.1f}x "
              f"{lag_frames(out, truth, fast):7.2f} {rate:7.2f}")
    print("jitter: RMS second difference of the output; acc err: of (output - truth); both mm/frame^2.\n"
          "vs raw: raw / method. lag: frames (positive = behind the truth). Mjs/s: million joint-samples/s.")


if __name__ == "__main__":
    main()
