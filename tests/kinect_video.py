"""An NTU RGB+D clip with its Kinect v2 skeleton of the same frames (``tests/data``: the video
``video/ntu_S001C001P001R001A001_rgb.avi`` and the skeleton ``kinect/ntu_S001C001P001R001A001.skeleton``,
both from mmaction2's ``tools/data/skeleton``): the webcam body of the video against the
Kinect's tracked joints, after one similarity fit over the whole clip (where the body
stands, and how far: the fit's scale) and after one per frame (the pose alone)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from devices import kinect2
from formats import ntu
from tests.conftest import DATA, reference_bvh_positions
from tests.h36m import pa_errors

CLIP = DATA / "video" / "ntu_S001C001P001R001A001_rgb.avi"
SKELETON = DATA / "kinect" / "ntu_S001C001P001R001A001.skeleton"
HEIGHT = 1.52  # m: the performer's stature as `mocap info` measures the solved Kinect skeleton
# the joints the Kinect and the webcam body define alike (MediaPipe has no spine between the hips and shoulders,
# nor hands, feet or a neck of its own)
JOINTS = ("SpineBase", "SpineShoulder", "Head", "ShoulderLeft", "ElbowLeft", "WristLeft", "ShoulderRight",
          "ElbowRight", "WristRight", "HipLeft", "KneeLeft", "AnkleLeft", "HipRight", "KneeRight", "AnkleRight")


def kinect() -> tuple[np.ndarray, np.ndarray]:
    """The Kinect's ``JOINTS`` (F, 15, 3) in its camera space (metres) and which it tracked (F, 15)."""
    bodies = ntu.parse(SKELETON)
    p = bodies.order()[0]
    idx = [list(kinect2.JOINT_TYPES).index(n) for n in JOINTS]
    return bodies.positions[:, p][:, idx], bodies.states[:, p][:, idx] == kinect2.TRACKED


def solved(folder: Path, *solve_args: str) -> np.ndarray:
    """The webcam body of the clip (``mocap record --webcam CLIP``, ``mocap solve ... --body webcam``
    with ``solve_args``), its ``JOINTS`` (F, 15, 3) in metres from the written BVH by the tests' own reader."""
    mocap = [sys.executable, "-m", "mocap_cli.cli"]
    take, out = folder / "ntu-take", folder / f"ntu{len(list(folder.glob('ntu*.bvh')))}.bvh"
    steps = [] if take.exists() else [["record", "-o", str(take), "--webcam", str(CLIP)]]
    for args in (*steps, ["solve", str(take), "-o", str(out), "--body", "webcam", "--face", "none", "--height",
                          str(HEIGHT), "--no-feet", *solve_args]):
        r = subprocess.run([*mocap, *args], capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            raise RuntimeError(r.stderr)
    names, pos, _ = reference_bvh_positions(out)
    return pos[:, [names.index(n) for n in JOINTS]] * 0.01  # centimetres


def clip_fit(x: np.ndarray, y: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, float]:
    """Distances (F, J) of ``x`` from ``y`` (both (F, J, 3)) after the one similarity (Umeyama's)
    over every frame that brings the points ``ok`` (F, J) of ``x`` closest to ``y``, and its scale
    (above 1: ``x`` was too small, so placed too near)."""
    a, b = x[ok], y[ok]
    ma, mb = a.mean(axis=0), b.mean(axis=0)
    u, s, vt = np.linalg.svd((b - mb).T @ (a - ma))
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    r = u @ d @ vt
    scale = float(np.trace(np.diag(s) @ d) / np.sum((a - ma) ** 2))
    return np.linalg.norm(scale * (x - ma) @ r.T + mb - y, axis=-1), scale


def frame_fits(x: np.ndarray, y: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Each frame's mean distance (F,) of ``x`` from ``y`` over its points ``ok`` after that frame's own
    similarity fit (PA-MPJPE)."""
    return np.array([pa_errors(x[f][ok[f]], y[f][ok[f]]).mean() for f in range(len(x))])


LANDMARKS = {"SpineBase": (23, 24), "SpineShoulder": (11, 12), "Head": (7, 8), "ShoulderLeft": (11,), "ElbowLeft": (13,),
             "WristLeft": (15,), "ShoulderRight": (12,), "ElbowRight": (14,), "WristRight": (16,), "HipLeft": (23,),
             "KneeLeft": (25,), "AnkleLeft": (27,), "HipRight": (24,), "KneeRight": (26,), "AnkleRight": (28,)}
OWN = """
import sys
import numpy as np
from formats import rawtake
from mocap_cli.solve import pose
found = pose.unmirrored(pose.estimate(rawtake.read_take(sys.argv[1]).streams["webcam"].payloads, model=sys.argv[3]))
np.savez(sys.argv[2], world=found.world, found=found.found)
"""


def mediapipe_own(folder: Path, model: str = "full") -> tuple[np.ndarray, np.ndarray]:
    """MediaPipe Pose's own metric landmarks of the clip's frames (the take ``solved`` recorded,
    unmirrored; by the landmark model ``model``) as ``JOINTS`` (F, 15, 3; hip-centred, so only a fit per frame means anything)
    and the frames it found a person in (F,)."""
    out = folder / "ntu-own.npz"
    r = subprocess.run([sys.executable, "-c", OWN, str(folder / "ntu-take"), str(out), model], capture_output=True,
                       text=True, timeout=600, cwd=Path(__file__).resolve().parents[1])
    if r.returncode != 0:
        raise RuntimeError(r.stderr)
    got = np.load(out)
    world = got["world"] * np.array([-1.0, -1.0, 1.0])  # x to the image's left, y up: the Kinect's axes
    return np.stack([world[:, list(LANDMARKS[n])].mean(axis=1) for n in JOINTS], axis=1), got["found"]
