"""Webcams (and video files, URLs) through OpenCV's VideoCapture, recorded as JPEG frames.

Each sample is ``(host_time_ns, device_time, jpeg)``: the device time is a camera's own
timestamp (``CAP_PROP_POS_MSEC``, in seconds), and a video file's frame index over its
rate (every frame, monotonic, at the container's rate). The requested
resolution and rate are asked for; what the capture actually delivers is
in ``actual`` and goes into the take's manifest. A video file is played at
its nominal rate (``pace``), as a camera would deliver it.

Frames that come as JPEGs (a Motion-JPEG file, a camera asked for MJPG) are kept as they
come, undecoded; anything else is decoded and encoded as JPEG (``jpeg_quality``).
"""

from __future__ import annotations

import time
from pathlib import Path

from devices.errors import DeviceError


class Webcam:
    def __init__(self, source, width: int = 640, height: int = 480, fps: float = 30.0,
                 jpeg_quality: int = 90, pace: bool | None = None, loop: bool = False):
        self.source = int(source) if isinstance(source, str) and source.isdigit() else source
        self.requested = {"width": width, "height": height, "fps": fps}
        self.jpeg_quality = jpeg_quality
        self.is_file = isinstance(self.source, (str, Path)) and Path(self.source).is_file()
        self.pace = self.is_file if pace is None else pace
        self.loop = loop  # a file starts over at its end (the simulated camera)
        self.actual: dict = {}
        self.read_failures = 0
        self.as_delivered = False  # frames handed over undecoded, as the JPEGs they came as
        self._first = None  # the first such frame, read when it was checked
        self._cap = None

    def _capture(self):
        import cv2

        cap = cv2.VideoCapture(str(self.source) if isinstance(self.source, Path) else self.source)
        if not cap.isOpened():
            raise DeviceError(f"webcam {self.source}: cannot open it (is it connected, and free? "
                              "on Linux your user needs the 'video' group)")
        if not self.is_file:
            cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*"MJPG"))  # kept as it comes, where it can
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.requested["width"])
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.requested["height"])
            cap.set(cv2.CAP_PROP_FPS, self.requested["fps"])
        return cap

    def open(self) -> None:
        import cv2

        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)  # no [ WARN ] lines: we say what failed
        cap = self._capture()
        self.actual = {"width": int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
                       "height": int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
                       "fps": float(cap.get(cv2.CAP_PROP_FPS) or 0.0),
                       "backend": cap.getBackendName()}
        if self.is_file:
            self.actual["frames"] = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        self._first, read = _deliver_jpegs(cap, self.is_file)
        self.as_delivered = self._first is not None
        if read and not self.as_delivered and self.is_file:  # a file starts again at its first frame
            cap.release()
            cap = self._capture()
        self.actual["jpeg"] = "as delivered" if self.as_delivered else f"encoded at quality {self.jpeg_quality}"
        self._cap = cap

    def samples(self, stop=None):
        """JPEG frames until ``stop`` is set (or a file ends)."""
        import cv2

        cap = self._cap
        params = [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality]
        period = 1.0 / self.actual["fps"] if self.actual.get("fps") else 1.0 / self.requested["fps"]
        start = time.monotonic()
        n = 0
        while stop is None or not stop.is_set():
            if self.pace:
                wait = start + n * period - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
            if self._first is not None:
                ok, frame, self._first = True, self._first, None
            else:
                ok, frame = cap.read()
            host = time.monotonic_ns()
            if not ok:
                if self.is_file and self.loop and n:
                    cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                    continue
                if self.is_file:
                    return
                self.read_failures += 1
                if self.read_failures > 100 and n == 0:
                    raise DeviceError(f"webcam {self.source}: opened but delivers no frames")
                time.sleep(period / 2)
                continue
            # a file's own time: its frame index at its rate (a container's timestamps can go back:
            # H.264 with B-frames reports 0 for its last frames through OpenCV); a camera's: its stamp
            stamp = n * period if self.is_file else cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
            n += 1
            jpeg = frame if self.as_delivered else cv2.imencode(".jpg", frame, params)[1]
            yield host, stamp, jpeg.tobytes()

    def errors(self) -> int:
        return self.read_failures

    def facts(self) -> dict:
        return {"actual": self.actual} if self.actual else {}

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


def _deliver_jpegs(cap, is_file: bool):
    """Switch ``cap`` to hand over its frames undecoded when they are JPEGs: a file whose
    codec is Motion-JPEG (FFmpeg's raw packets; a still JPEG too), a camera that delivers
    MJPG (V4L2's buffers unconverted). The first frame is read and checked to be a JPEG
    that decodes, else ``cap`` is switched back. Returns (that first frame, None when
    switched back; whether a frame was read)."""
    import cv2
    import numpy as np

    fourcc = (int(cap.get(cv2.CAP_PROP_FOURCC)) & 0xFFFFFFFF).to_bytes(4, "little").decode("latin-1").upper()
    if fourcc not in ("MJPG", "JPEG") or cap.getBackendName() not in ("FFMPEG", "V4L2"):
        return None, False
    prop, raw = (cv2.CAP_PROP_FORMAT, -1) if is_file else (cv2.CAP_PROP_CONVERT_RGB, 0)
    decoded = cap.get(prop)
    if not cap.set(prop, raw):
        return None, False
    ok, frame = cap.read()
    jpeg = frame.reshape(-1) if ok and frame is not None and frame.dtype == np.uint8 else np.zeros(0, np.uint8)
    good = jpeg[:2].tobytes() == b"\xff\xd8" and cv2.imdecode(jpeg, cv2.IMREAD_REDUCED_GRAYSCALE_8) is not None
    if not good:
        cap.set(prop, decoded)
    return (jpeg if good else None), True


def list_cameras(max_index: int = 4) -> list[dict]:
    """Camera indices that open, with the size they deliver by default (on Linux only the
    indices with a /dev/videoN are tried)."""
    import sys

    import cv2

    found = []
    indices = range(max_index)
    if sys.platform.startswith("linux"):
        indices = [i for i in indices if Path(f"/dev/video{i}").exists()]
    for i in indices:
        cap = cv2.VideoCapture(i)
        if cap.isOpened():
            found.append({"index": i, "width": int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
                          "height": int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))})
        cap.release()
    return found
