"""Kinect v2 raw colour and depth on Linux and macOS through libfreenect2 (pylibfreenect2).

No skeleton exists off Windows: this records what the sensor gives, for
offline use. One record per synchronised colour+depth pair::

    uint32 JPEG length | JPEG colour (1920x1080) | uint16 depth in mm (424 x 512, little-endian)

The device time is the depth frame's timestamp (libfreenect2 counts in
0.125 ms units). The device's camera parameters (IR intrinsics and distortion,
colour intrinsics and the registration's parameters, ``devices.kinect_camera``)
are read once when it opens and kept in the take's manifest (``facts``), so a
body can be solved from the frames later. pylibfreenect2 must be built against
a libfreenect2 the user installed; without it ``open`` says so. ``module``
replaces the pylibfreenect2 package (the simulated twin, ``devices.sim.freenect2``).
"""

from __future__ import annotations

import struct
import time

import numpy as np

from devices import kinect_camera
from devices.errors import DeviceError

TIMESTAMP_SECONDS = 0.000125
ENCODERS = 2  # threads encoding colour frames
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

    def __init__(self, jpeg_quality: int = 90, serial: str | None = None, module=None):
        self.jpeg_quality, self.serial, self.module = jpeg_quality, serial, module
        self.device = self.listener = None
        self.frames = 0
        self.camera = {}

    def open(self) -> None:
        lib = self.module
        if lib is None:
            try:
                import pylibfreenect2 as lib
            except ImportError:
                raise DeviceError("Kinect v2 colour/depth needs libfreenect2 and its Python binding pylibfreenect2 "
                                  "(build libfreenect2, then pip install pylibfreenect2); body tracking needs "
                                  "Windows and the Kinect for Windows Runtime 2.0") from None
        Freenect2, FrameType, SyncMultiFrameListener = lib.Freenect2, lib.FrameType, lib.SyncMultiFrameListener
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
        self.camera = {"ir": kinect_camera.to_dict(kinect_camera.ir_from(self.device.getIrCameraParams())),
                       "color": kinect_camera.to_dict(kinect_camera.color_from(self.device.getColorCameraParams()))}

    def samples(self, stop=None):
        """(host ns, device s, record) per frame pair; colour frames are JPEG-encoded on
        ``ENCODERS`` threads (one 1080p frame takes about a frame's time), in order."""
        import cv2
        from collections import deque
        from concurrent.futures import ThreadPoolExecutor

        params = [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality]

        def record(color, depth):
            ok, jpeg = cv2.imencode(".jpg", color, params)
            return struct.pack("<I", len(jpeg)) + jpeg.tobytes() + depth.tobytes()

        pending = deque()
        with ThreadPoolExecutor(ENCODERS, thread_name_prefix="kinect-jpeg") as pool:
            while stop is None or not stop.is_set():
                frames = self.listener.waitForNewFrame()
                try:
                    host = time.monotonic_ns()
                    color = cv2.cvtColor(frames[self._types.Color].asarray(), cv2.COLOR_BGRA2BGR)  # a copy
                    depth_frame = frames[self._types.Depth]
                    depth = np.clip(depth_frame.asarray(np.float32), 0, 65535).round().astype("<u2")
                    stamp = depth_frame.timestamp * TIMESTAMP_SECONDS
                finally:
                    self.listener.release(frames)  # libfreenect2 reuses the buffers after this
                pending.append((host, stamp, pool.submit(record, color, depth)))
                self.frames += 1
                while len(pending) > ENCODERS or (pending and pending[0][2].done()):
                    h, t, job = pending.popleft()
                    yield h, t, job.result()
            while pending:
                h, t, job = pending.popleft()
                yield h, t, job.result()

    def errors(self) -> int:
        return 0

    def facts(self) -> dict:
        return {"camera": self.camera} if self.camera else {}

    def close(self) -> None:
        if self.device is not None:
            self.device.stop()
            self.device.close()
            self.device = None
