"""Four Human3.6M frames with their 3-D truth (``tests/data/h36m``, from mmpose's test data):
the webcam body of each photo against the truth, and MediaPipe's own metric landmarks
against it, per frame after one similarity fit (PA-MPJPE)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from tests.conftest import DATA, reference_bvh_positions

FOLDER = DATA / "h36m"
TRUTH = FOLDER / "test_h36m_body3d.npz"  # imgname (4,), S (4, 17, 4): camera space, metres, and visibility
# the two cameras' horizontal fields of view: 2 atan(w / 2 f) of Human3.6M's calibration (f 1145.0 px
# for camera 54138969, 1149.7 px for 55011271, 1000 px wide)
FOV = {"54138969": 47.18, "55011271": 47.01}
# Human3.6M's 17 joints -> the performer's joints and MediaPipe's landmarks (the 14 both define alike:
# pelvis, hips, knees, ankles, thorax, shoulders, elbows, wrists)
JOINTS = {0: ("SpineBase", (23, 24)), 1: ("HipRight", (24,)), 2: ("KneeRight", (26,)), 3: ("AnkleRight", (28,)),
          4: ("HipLeft", (23,)), 5: ("KneeLeft", (25,)), 6: ("AnkleLeft", (27,)), 8: ("SpineShoulder", (11, 12)),
          11: ("ShoulderLeft", (11,)), 12: ("ElbowLeft", (13,)), 13: ("WristLeft", (15,)),
          14: ("ShoulderRight", (12,)), 15: ("ElbowRight", (14,)), 16: ("WristRight", (16,))}
SEEN = 0.65  # MediaPipe visibility from which a landmark counts as seen


def frames() -> list[tuple[Path, float, np.ndarray]]:
    """(photo, its camera's horizontal field of view, truth (14, 3) in ``JOINTS`` order) of each frame."""
    data = np.load(TRUTH)
    out = []
    for name, s in zip(data["imgname"], data["S"], strict=True):
        photo = FOLDER / Path(str(name)).name
        out.append((photo, FOV[photo.name.split(".")[1].split("_")[0]], s[sorted(JOINTS), :3]))
    return out


def pa_errors(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Per-point distances (N,) of ``x`` (N, 3) from ``y`` after the similarity (rotation,
    translation, scale; Umeyama's) that brings ``x`` closest to ``y``."""
    mx, my = x.mean(axis=0), y.mean(axis=0)
    a, b = x - mx, y - my
    u, s, vt = np.linalg.svd(b.T @ a)
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    r = u @ d @ vt
    scale = np.trace(np.diag(s) @ d) / np.sum(a * a)
    return np.linalg.norm(scale * a @ r.T - b, axis=1)


def solved(photo: Path, fov: float, folder: Path, *solve_args: str) -> np.ndarray:
    """The webcam body of one photo (``mocap record --webcam PHOTO``, ``mocap solve`` with
    ``solve_args``), its ``JOINTS`` (14, 3) in metres from the written BVH by the tests' own reader."""
    mocap = [sys.executable, "-m", "mocap_cli.cli"]
    take, out = folder / f"{photo.stem}-take", folder / f"{photo.stem}.bvh"
    for args in (["record", "-o", str(take), "--webcam", str(photo)],
                 ["solve", str(take), "-o", str(out), "--body", "webcam", "--face", "none", "--fov", str(fov),
                  "--no-feet", "--force", *solve_args]):
        r = subprocess.run([*mocap, *args], capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            raise RuntimeError(r.stderr)
    names, pos, _ = reference_bvh_positions(out)
    return pos[0, [names.index(JOINTS[j][0]) for j in sorted(JOINTS)]] * 0.01  # centimetres


OWN = """
import sys
from pathlib import Path
import numpy as np
from mocap_cli.solve import pose
found = pose._estimate([Path(sys.argv[1]).read_bytes()], None, None, sys.argv[3])
np.savez(sys.argv[2], world=found.world[0], visibility=found.visibility[0])
"""


def mediapipe_own(photo: Path, folder: Path, model: str = "full") -> tuple[np.ndarray, np.ndarray]:
    """MediaPipe Pose's own metric landmarks of the photo (its own bytes, as ``record`` keeps
    them; by the landmark model ``model``) as ``JOINTS`` (14, 3), and which of them it saw (every landmark of the joint at ``SEEN`` or more). In a child process: a process that
    has run MediaPipe runs it in one chunk ever after, which changes the tracking of later takes."""
    out = folder / f"{photo.stem}-own.npz"
    r = subprocess.run([sys.executable, "-c", OWN, str(photo), str(out), model], capture_output=True, text=True,
                       timeout=600, cwd=Path(__file__).resolve().parents[1])
    if r.returncode != 0:
        raise RuntimeError(r.stderr)
    found = np.load(out)
    world, vis = found["world"], found["visibility"]
    keys = [JOINTS[j][1] for j in sorted(JOINTS)]
    return (np.array([world[list(k)].mean(axis=0) for k in keys]),
            np.array([all(vis[i] >= SEEN for i in k) for k in keys]))
