"""Kinect v2 body frames: the raw record layout, and finding a sensor.

A body frame is recorded as one fixed-size little-endian record
(``FRAME_DTYPE``): the SDK's relative time (100 ns ticks), the floor clip
plane, and 6 bodies, each with its tracking id, tracked flag, hand states
and confidences, lean, clipped edges and 25 joints (camera-space position
in metres, orientation quaternion (x, y, z, w) as the SDK gives it, and
tracking state 0 not tracked / 1 inferred / 2 tracked), in the SDK's
``JointType`` order, and the face's rotation where the SDK's face stream
(Kinect20.Face.dll) tracked that body's face: a camera-space quaternion
(x, y, z, w), identity for a face looking straight into the sensor, upright;
zeros for none. Takes recorded before the face field (``FRAME_DTYPE_V1``)
decode too, without faces.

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
# each joint's index on the body's other side (itself on the midline)
MIRROR = np.array([JOINT_TYPES.index(n.replace("Left", "#").replace("Right", "Left").replace("#", "Right"))
                   for n in JOINT_TYPES])
NOT_TRACKED, INFERRED, TRACKED = 0, 1, 2
HAND_STATES = ("unknown", "not tracked", "open", "closed", "lasso")

JOINT_DTYPE = np.dtype([("position", "<f4", 3), ("orientation", "<f4", 4), ("state", "<i4")])
_BODY_FIELDS = [
    ("tracking_id", "<u8"), ("tracked", "u1"), ("hand_left_state", "u1"), ("hand_left_confidence", "u1"),
    ("hand_right_state", "u1"), ("hand_right_confidence", "u1"), ("pad", "u1", 3), ("clipped_edges", "<u4"),
    ("lean", "<f4", 2), ("lean_state", "<i4"), ("joints", JOINT_DTYPE, JOINTS)]
BODY_DTYPE = np.dtype(_BODY_FIELDS + [("face", "<f4", 4)])
FRAME_DTYPE = np.dtype([("relative_time", "<i8"), ("floor_plane", "<f4", 4), ("bodies", BODY_DTYPE, BODIES)])
FRAME_DTYPE_V1 = np.dtype([("relative_time", "<i8"), ("floor_plane", "<f4", 4),
                           ("bodies", np.dtype(_BODY_FIELDS), BODIES)])  # before the face field
LAYOUT = {"record": "kinect2-body-frame", "size": FRAME_DTYPE.itemsize, "joint_order": list(JOINT_TYPES),
          "orientation": "x, y, z, w (SDK)", "face": "x, y, z, w (SDK face stream, camera space; zeros: none)",
          "time": "relative_time in 100 ns ticks"}


def empty_frame() -> np.ndarray:
    """A zeroed frame record (no body tracked)."""
    return np.zeros((), dtype=FRAME_DTYPE)


def encode(frame: np.ndarray) -> bytes:
    return np.asarray(frame, dtype=FRAME_DTYPE).tobytes()


def decode(payloads) -> np.ndarray:
    """Frame records (n,) of ``FRAME_DTYPE`` from raw payloads (a list of bytes, or one buffer
    of whole records); records of the layout before the face field come with no faces."""
    many = isinstance(payloads, (list, tuple))
    data = b"".join(payloads) if many else bytes(payloads)
    size = len(payloads[0]) if many and payloads else FRAME_DTYPE.itemsize
    if size == FRAME_DTYPE_V1.itemsize and not len(data) % size:
        old = np.frombuffer(data, dtype=FRAME_DTYPE_V1)
        out = np.zeros(len(old), dtype=FRAME_DTYPE)
        for name in FRAME_DTYPE_V1.names:
            if name != "bodies":
                out[name] = old[name]
        for name in FRAME_DTYPE_V1["bodies"].base.names:
            out["bodies"][name] = old["bodies"][name]
        return out
    if len(data) % FRAME_DTYPE.itemsize:
        raise ValueError(f"body frame payloads must be {FRAME_DTYPE.itemsize} bytes each "
                         f"({FRAME_DTYPE_V1.itemsize} before the face field)")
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
