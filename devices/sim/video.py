"""The webcam twin's video: a still face image moved by a known head motion, written as a file
that the real webcam driver then plays at its nominal rate."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def head_motion(frames: int, fps: float, size: tuple[int, int]) -> np.ndarray:
    """Affine 2x3 matrices (frames, 2, 3) of a gentle head motion: roll up to 8 degrees,
    sway of 6 % of the width, nod of 4 % of the height, 5 % zoom, each at its own rate."""
    w, h = size
    t = np.arange(frames) / fps
    angle = 8.0 * np.sin(2 * np.pi * 0.25 * t)
    scale = 1.0 + 0.05 * np.sin(2 * np.pi * 0.11 * t)
    dx = 0.06 * w * np.sin(2 * np.pi * 0.17 * t + 0.5)
    dy = 0.04 * h * np.sin(2 * np.pi * 0.31 * t + 1.0)
    a = np.radians(angle)
    cos, sin = scale * np.cos(a), scale * np.sin(a)
    cx, cy = w / 2.0, h / 2.0
    m = np.empty((frames, 2, 3))
    m[:, 0, 0], m[:, 0, 1] = cos, sin
    m[:, 1, 0], m[:, 1, 1] = -sin, cos
    m[:, 0, 2] = (1 - cos) * cx - sin * cy + dx
    m[:, 1, 2] = sin * cx + (1 - cos) * cy + dy
    return m


def make_head_video(image_path, out_path, seconds: float = 10.0, fps: float = 30.0,
                    size: tuple[int, int] = (640, 480)) -> np.ndarray:
    """Write an MJPG AVI of ``image_path`` fitted to ``size`` and moved by ``head_motion``;
    returns the matrices, each mapping a point of the fitted still image to its frame."""
    import cv2

    image = cv2.imread(str(image_path))
    if image is None:
        raise FileNotFoundError(f"{image_path}: not a readable image")
    w, h = size
    still = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
    frames = int(round(seconds * fps))
    motion = head_motion(frames, fps, size)
    writer = cv2.VideoWriter(str(Path(out_path)), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    if not writer.isOpened():
        raise OSError(f"{out_path}: OpenCV cannot write an MJPG video here")
    try:
        for m in motion:
            writer.write(cv2.warpAffine(still, m, (w, h), borderMode=cv2.BORDER_REFLECT))
    finally:
        writer.release()
    return motion
