"""The simulated rig for ``--simulate``: two emulated USB gloves, a Kinect twin playing a
shipped CMU clip (or, with ``--kinect-mode rgbd``, colour and depth frames of the shipped
portrait moving as a card), and a webcam twin playing a video of a moving face.

The gloves run the real USB driver on an emulated pyusb backend; the
webcam runs the real OpenCV driver on a generated video file.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from importlib import resources
from pathlib import Path

import numpy as np

import formats
from devices import kinect2
from devices.sim.glove_usb import EmulatedGlove, GloveBackend
from devices.sim.kinect import KinectTwin
from devices.sim.video import head_motion, make_head_video
from formats import rotations as rot
from formats import skeletons
from mocap_cli.retarget import retarget

REFERENCE = "data/cmu_01_01_30fps.bvh"  # CMU subject 01 trial 01 (cgspeed BVH), from its second frame, 30 Hz
FACE_IMAGE = "data/astronaut.jpg"  # NASA portrait (public domain), as shipped in scikit-image
GLOVE_IDS = {"right": 0x0000, "left": 0x0001}  # 14 Ultra, wired


def data_path(name: str) -> Path:
    return Path(str(resources.files("mocap_cli").joinpath(name)))


def glove_backend(hands=("right", "left"), **glove_options) -> GloveBackend:
    """A pyusb backend with an emulated 14 Ultra per hand."""
    gloves = [EmulatedGlove(GLOVE_IDS[h], address=2 + i, **glove_options) for i, h in enumerate(hands)]
    return GloveBackend(gloves)


def reference_kinect_arrays():
    """World positions (F, 25, 3) and SDK-convention orientations (F, 25, 4, x y z w) of the
    reference clip retarget onto the Kinect skeleton, in SDK joint order, and its rate."""
    motion = formats.read(data_path(REFERENCE))
    kin = retarget(motion, skeletons.kinect_v2())
    wr, wp = kin.world()
    sk = kin.skeleton
    order = sk.indices(kinect2.JOINT_TYPES)
    _, rest = sk.rest_world()
    children = {j: np.flatnonzero(sk.parents == j) for j in range(len(sk))}
    align = np.tile(rot.IDENTITY, (len(sk), 1))
    for j, kids in children.items():  # the SDK's joint +Y runs along the bone toward the child
        if len(kids):
            align[j] = rot.between(np.array([0.0, 1.0, 0.0]), rest[kids[0]] - rest[j])
    sdk = rot.mul(wr, align)[:, order]
    return wp[:, order], sdk[..., [1, 2, 3, 0]], kin.fps


KINECT_CLOCK = {"drift_ppm": 60.0, "clock_offset": 1234.5}  # its own clock: no epoch, not the host's rate


def kinect_twin(seed: int = 0, **options) -> KinectTwin:
    positions, orientations, fps = reference_kinect_arrays()
    return KinectTwin(positions, orientations, fps, seed=seed, **{**KINECT_CLOCK, **options})


def rgbd_twin(seed: int = 0, **options):
    """The colour + depth Kinect twin: the shipped portrait as a card under a known motion."""
    import cv2

    from devices.sim.freenect2 import RgbdTwin

    return RgbdTwin(cv2.imread(str(data_path(FACE_IMAGE))), seed=seed, **options)


def face_video(folder=None, seconds: float = 20.0, fps: float = 30.0, size=(640, 480),
               cached: bool = False, note=None) -> tuple[Path, np.ndarray]:
    """A video of the shipped face image under a known head motion; returns (path, matrices).

    Writing it takes seconds (600 frames warped and encoded): with ``cached`` it is made
    once into the user's cache folder (``$XDG_CACHE_HOME/mocap``, keyed by the image
    and the parameters) and found there afterwards; ``note(text)`` hears when it is
    being made."""
    frames = int(round(seconds * fps))
    if cached:
        key = hashlib.sha1(data_path(FACE_IMAGE).read_bytes() + repr((seconds, fps, tuple(size), VIDEO_VERSION))
                           .encode()).hexdigest()[:16]
        path = _cache_folder() / f"face-{key}.avi"
        if path.is_file():
            return path, head_motion(frames, fps, size)
        if _cache_folder().is_dir():
            if note:
                note(f"preparing the simulated webcam's video ({frames} frames; once, kept in {path.parent})")
            from formats.atomic import atomic_path

            with atomic_path(path) as tmp:
                motion = make_head_video(data_path(FACE_IMAGE), tmp, seconds, fps, size)
            return path, motion
    folder = Path(folder or tempfile.mkdtemp(prefix="mocap-sim-"))
    if note:
        note(f"preparing the simulated webcam's video ({frames} frames)")
    path = folder / "face.avi"
    motion = make_head_video(data_path(FACE_IMAGE), path, seconds, fps, size)
    return path, motion


VIDEO_VERSION = 1  # of devices/sim/video.py's output: a change there makes a new cached video


def _cache_folder() -> Path:
    """Where made-once files of the simulated rig are kept; created when it can be."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "mocap"
    try:
        base.mkdir(parents=True, exist_ok=True)
    except OSError:
        pass
    return base
