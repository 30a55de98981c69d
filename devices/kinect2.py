"""Kinect v2 body frames: the raw record layout, and finding a sensor.

A body frame is recorded as one fixed-size little-endian record
(``FRAME_DTYPE``): the SDK's relative time (100 ns ticks), the floor clip
plane, and 6 bodies, each with its tracking id, tracked flag, hand states
and confidences, lean, clipped edges and 25 joints (camera-space position
in metres, orientation quaternion (x, y, z, w) as the SDK gives it, and
tracking state 0 not tracked / 1 inferred / 2 tracked), in the SDK's
``JointType`` order.

Body tracking exists only in the Kinect for Windows SDK 2.0 runtime (read by
``devices.kinect2_com``); on other systems ``available()`` says so plainly.
"""

from __future__ import annotations

import sys

import numpy as np

from devices.errors import DeviceError

JOINTS = 25
BODIES = 6
RATE_HZ = 30.0
TICKS_PER_SECOND = 10_000_000
JOINT_TYPES = ("SpineBase", "SpineMid", "Neck", "Head", "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
               "ShoulderRight", "ElbowRight", "WristRight", "HandRight", "HipLeft", "KneeLeft", "AnkleLeft",
               "FootLeft", "HipRight", "KneeRight", "AnkleRight", "FootRight", "SpineShoulder", "HandTipLeft",
               "ThumbLeft", "HandTipRight", "ThumbRight")
NOT_TRACKED, INFERRED, TRACKED = 0, 1, 2
HAND_STATES = ("unknown", "not tracked", "open", "closed", "lasso")

JOINT_DTYPE = np.dtype([("position", "<f4", 3), ("orientation", "<f4", 4), ("state", "<i4")])
BODY_DTYPE = np.dtype([
    ("tracking_id", "<u8"), ("tracked", "u1"), ("hand_left_state", "u1"), ("hand_left_confidence", "u1"),
    ("hand_right_state", "u1"), ("hand_right_confidence", "u1"), ("pad", "u1", 3), ("clipped_edges", "<u4"),
    ("lean", "<f4", 2), ("lean_state", "<i4"), ("joints", JOINT_DTYPE, JOINTS)])
FRAME_DTYPE = np.dtype([("relative_time", "<i8"), ("floor_plane", "<f4", 4), ("bodies", BODY_DTYPE, BODIES)])
LAYOUT = {"record": "kinect2-body-frame", "size": FRAME_DTYPE.itemsize, "joint_order": list(JOINT_TYPES),
          "orientation": "x, y, z, w (SDK)", "time": "relative_time in 100 ns ticks"}


def empty_frame() -> np.ndarray:
    """A zeroed frame record (no body tracked)."""
    return np.zeros((), dtype=FRAME_DTYPE)


def encode(frame: np.ndarray) -> bytes:
    return np.asarray(frame, dtype=FRAME_DTYPE).tobytes()


def decode(payloads) -> np.ndarray:
    """Frame records (n,) of ``FRAME_DTYPE`` from raw payloads (a list of bytes or one buffer)."""
    data = b"".join(payloads) if isinstance(payloads, (list, tuple)) else bytes(payloads)
    if len(data) % FRAME_DTYPE.itemsize:
        raise ValueError(f"body frame payloads must be {FRAME_DTYPE.itemsize} bytes each")
    return np.frombuffer(data, dtype=FRAME_DTYPE)


def available() -> str | None:
    """None when body tracking can run here, else the reason in one sentence."""
    if sys.platform != "win32":
        return ("Kinect v2 body tracking needs the Kinect for Windows SDK 2.0 runtime, which exists only on "
                "Windows; on this system record colour + depth through libfreenect2 (--kinect-mode rgbd, "
                "solved into a body by MediaPipe Pose) or use --simulate")
    try:
        import ctypes

        ctypes.WinDLL("Kinect20.dll")
    except OSError:
        return "Kinect20.dll was not found: install the Kinect for Windows Runtime 2.0 from Microsoft"
    return None


def require() -> None:
    reason = available()
    if reason:
        raise DeviceError(reason)
