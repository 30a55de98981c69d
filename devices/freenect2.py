"""Kinect v2 raw colour and depth on Linux and macOS through libfreenect2 (pylibfreenect2).

No skeleton exists off Windows: this records what the sensor gives, for
offline use. One record per synchronised colour+depth pair::

    uint32 JPEG length | JPEG colour (1920x1080) | uint16 depth in mm (424 x 512, little-endian)

The device time is the depth frame's timestamp (libfreenect2 counts in
0.125 ms units). pylibfreenect2 must be built against a libfreenect2 the
user installed; without it ``open`` says so.
"""

from __future__ import annotations

import struct
import time

import numpy as np

from devices.errors import DeviceError

TIMESTAMP_SECONDS = 0.000125
DEPTH_SHAPE = (424, 512)
LAYOUT = {"record": "uint32 jpeg length | jpeg colour | uint16 depth mm (424x512, <u2)",
          "device_time": "depth timestamp (s)", "depth_shape": list(DEPTH_SHAPE)}


def split(payload: bytes) -> tuple[bytes, np.ndarray]:
    """(JPEG colour, depth in mm (424, 512) uint16) of one record."""
    (n,) = struct.unpack_from("<I", payload)
    depth = np.frombuffer(payload, dtype="<u2", offset=4 + n).reshape(DEPTH_SHAPE)
    return payload[4:4 + n], depth


class Freenect2Kinect:
    """The default Kinect v2 through pylibfreenect2: synchronised colour and depth frames."""

    def __init__(self, jpeg_quality: int = 90, serial: str | None = None):
        self.jpeg_quality, self.serial = jpeg_quality, serial
        self.device = self.listener = None
        self.frames = 0

    def open(self) -> None:
        try:
            from pylibfreenect2 import Freenect2, FrameType, SyncMultiFrameListener
        except ImportError:
            raise DeviceError("Kinect v2 colour/depth needs libfreenect2 and its Python binding pylibfreenect2 "
                              "(build libfreenect2, then pip install pylibfreenect2); body tracking needs "
                              "Windows and the Kinect for Windows Runtime 2.0") from None
        self._types = FrameType
        fn = Freenect2()
        if fn.enumerateDevices() == 0:
            raise DeviceError("no Kinect v2 found by libfreenect2: is it on a USB 3 port, with its power supply?")
        serial = self.serial or fn.getDefaultDeviceSerialNumber()
        self.device = fn.openDevice(serial)
        self.listener = SyncMultiFrameListener(FrameType.Color | FrameType.Depth)
        self.device.setColorFrameListener(self.listener)
        self.device.setIrAndDepthFrameListener(self.listener)
        self.device.start()
        self._fn = fn  # keep the context alive as long as the device

    def samples(self, stop=None):
        import cv2

        params = [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality]
        while stop is None or not stop.is_set():
            frames = self.listener.waitForNewFrame()
            try:
                host = time.monotonic_ns()
                color = frames[self._types.Color].asarray()
                depth_frame = frames[self._types.Depth]
                depth = np.clip(depth_frame.asarray(np.float32), 0, 65535).round().astype("<u2")
                stamp = depth_frame.timestamp * TIMESTAMP_SECONDS
                ok, jpeg = cv2.imencode(".jpg", np.ascontiguousarray(color[:, :, :3]), params)
            finally:
                self.listener.release(frames)
            self.frames += 1
            yield host, stamp, struct.pack("<I", len(jpeg)) + jpeg.tobytes() + depth.tobytes()

    def errors(self) -> int:
        return 0

    def facts(self) -> dict:
        return {}

    def close(self) -> None:
        if self.device is not None:
            self.device.stop()
            self.device.close()
            self.device = None
