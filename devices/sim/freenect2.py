"""The colour + depth Kinect twin: an emulated pylibfreenect2 under the real driver.

``module(twin)`` is a stand-in for the ``pylibfreenect2`` package with the parts of
its documented API that ``devices.freenect2`` uses: ``Freenect2`` (enumerate, the
default serial, ``openDevice``), ``FrameType`` (Color, Ir, Depth),
``SyncMultiFrameListener`` (``waitForNewFrame`` / ``release``), the device's
listeners, ``start``/``stop``/``close`` and its camera parameters, and frames with
``asarray``, ``timestamp`` (0.125 ms units) and ``sequence``.

The scene (``RgbdTwin``): a real photograph of a person (the shipped portrait) as
a flat card ``width`` m wide, facing the sensor, its centre moved by a known
motion (``centre(t)``, camera space: sway along X, bob along Y, depth along Z),
in front of a wall ``wall`` m away. Colour frames (1920 x 1080, BGRX) see the
card through the colour camera, depth frames (512 x 424, float mm) through the
depth camera, both by pinhole geometry written here with the twin's own
parameters (an ideal pair, 52 mm apart, focal lengths unequal in x and y), with
3 mm depth noise and no depth on
the card's edge pixels (as libfreenect2's edge filter leaves them). Frames come
at 30 Hz of the twin's clock.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from devices import kinect_camera as cam

RATE_HZ = 30.0
TIMESTAMP_UNITS = 8000  # per second (0.125 ms)
# The twin's own lenses, as one device's factory calibration might read: focal lengths that
# differ along x and y and centres off the middle, so a driver or solver that mixes up x and y,
# or takes the depth camera's numbers for the colour camera's, comes out wrong here.
IR = cam.IrParams(371.6, 358.4, 258.1, 206.7)
COLOR = cam.pinhole_color(IR, 1058.2, 1089.5, 964.4, 533.3)
WALL_GRAY = 118


@dataclass
class RgbdTwin:
    """The photograph ``image`` (BGR) as a card in front of a wall, moving by ``centre(t)``."""

    image: np.ndarray
    width: float = 1.06  # m: the portrait's shoulders come out about 0.4 m apart
    depth: float = 1.6  # m: the card's mean distance
    wall: float = 3.5
    sway: float = 0.15  # m, along X
    bob: float = 0.04  # m, along Y
    approach: float = 0.15  # m, along Z
    seed: int = 0

    def __post_init__(self):
        self.rng = np.random.default_rng(self.seed)
        self.height = self.width * self.image.shape[0] / self.image.shape[1]
        self.bgrx = np.dstack([self.image, np.full(self.image.shape[:2], 255, np.uint8)])

    def centre(self, t) -> np.ndarray:
        """The card's centre (..., 3) in camera space (metres) at times ``t`` (s)."""
        t = np.asarray(t, dtype=np.float64)
        return np.stack([self.sway * np.sin(2 * np.pi * 0.21 * t), 0.2 + self.bob * np.sin(2 * np.pi * 0.37 * t + 1),
                         self.depth + self.approach * np.sin(2 * np.pi * 0.13 * t + 0.5)], axis=-1)

    def color(self, t: float) -> np.ndarray:
        """The colour frame (1080, 1920, 4) BGRX at time ``t``."""
        import cv2

        c = self.centre(t) * 1000.0  # mm; camera space X is to the sensor's left: image x runs the other way
        h, w = self.image.shape[:2]
        px = self.width * 1000.0 / w  # mm per photo pixel
        scale_u, scale_v = COLOR.fx * px / c[2], COLOR.fy * px / c[2]
        left_mm = -c[0] - self.width * 500.0 + COLOR.shift_m  # the card's left edge in image-x mm, colour camera
        top_mm = -c[1] - self.height * 500.0
        m = np.array([[scale_u, 0.0, COLOR.fx * left_mm / c[2] + COLOR.cx],
                      [0.0, scale_v, COLOR.fy * top_mm / c[2] + COLOR.cy]])
        return cv2.warpAffine(self.bgrx, m, (cam.COLOR_SHAPE[1], cam.COLOR_SHAPE[0]), flags=cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=(WALL_GRAY,) * 3 + (255,))

    def depth_mm(self, t: float) -> np.ndarray:
        """The depth frame (424, 512) float32 in mm at time ``t``: card, wall, noise, edges.
        Each pixel's ray from the twin's own pinhole (no lens distortion), not the driver's code."""
        c = self.centre(t)
        rows, cols = np.mgrid[0:cam.DEPTH_SHAPE[0], 0:cam.DEPTH_SHAPE[1]].astype(np.float64)
        rx, ry = ((cols - IR.cx) / IR.fx).ravel(), ((rows - IR.cy) / IR.fy).ravel()
        x, y = -rx * c[2], -ry * c[2]  # where each pixel's ray meets the card's plane (camera X, Y: mirrored)
        on = (np.abs(x - c[0]) <= self.width / 2) & (np.abs(y - c[1]) <= self.height / 2)
        z = np.where(on, c[2], self.wall) * 1000.0 + self.rng.normal(0.0, 3.0, on.shape)
        on = on.reshape(cam.DEPTH_SHAPE)
        edge = on ^ (np.roll(on, 1, 0) & np.roll(on, -1, 0) & np.roll(on, 1, 1) & np.roll(on, -1, 1))
        z = z.reshape(cam.DEPTH_SHAPE)
        z[edge] = 0.0
        return z.astype(np.float32)


class _Frame:
    def __init__(self, data: np.ndarray, stamp: int, sequence: int):
        self._data, self.timestamp, self.sequence = data, stamp, sequence
        self.height, self.width = data.shape[:2]
        self.bytes_per_pixel = data.dtype.itemsize * (data.shape[2] if data.ndim == 3 else 1)

    def asarray(self, dtype=np.uint8):
        return self._data if self._data.dtype == np.dtype(dtype) else self._data.astype(dtype)


class FrameType(enum.IntFlag):
    Color = 1
    Ir = 2
    Depth = 4


def module(twin: RgbdTwin, realtime: bool = True) -> SimpleNamespace:
    """An object standing in for the ``pylibfreenect2`` module, serving ``twin``'s frames
    (paced at 30 Hz when ``realtime``)."""

    class SyncMultiFrameListener:
        def __init__(self, types):
            self.types, self.n, self.started = FrameType(types), 0, None

        def waitForNewFrame(self):
            if self.started is None:
                self.started = time.monotonic()
            t = self.n / RATE_HZ
            if realtime:
                time.sleep(max(0.0, self.started + t - time.monotonic()))
            stamp = int(round(t * TIMESTAMP_UNITS)) + 123_456  # the sensor's own clock: no epoch
            frames = {}
            if self.types & FrameType.Color:
                frames[FrameType.Color] = _Frame(twin.color(t), stamp, self.n)
            if self.types & FrameType.Depth:
                frames[FrameType.Depth] = _Frame(twin.depth_mm(t), stamp, self.n)
            self.n += 1
            return frames

        def release(self, frames):
            frames.clear()

    class Device:
        def __init__(self):
            self.listeners = []

        def setColorFrameListener(self, listener):
            self.listeners.append(listener)

        def setIrAndDepthFrameListener(self, listener):
            self.listeners.append(listener)

        def start(self):
            return True

        def stop(self):
            return True

        def close(self):
            return True

        def getIrCameraParams(self):
            return SimpleNamespace(**cam.to_dict(IR))

        def getColorCameraParams(self):
            d = cam.to_dict(COLOR)
            poly = {f"{axis}_{p}": d[axis][i] for axis in ("mx", "my") for i, p in enumerate(cam.POLY)}
            return SimpleNamespace(**{k: v for k, v in d.items() if k not in ("mx", "my")}, **poly)

    class Freenect2:
        def enumerateDevices(self):
            return 1

        def getDefaultDeviceSerialNumber(self):
            return "sim-000000000000"

        def openDevice(self, serial, pipeline=None):
            return Device()

    return SimpleNamespace(Freenect2=Freenect2, FrameType=FrameType, SyncMultiFrameListener=SyncMultiFrameListener)
