"""The webcam's lens from the person: the perspective within a body fixes the focal length.

Checked against an oracle (a real optical-mocap body projected here through known lenses)
and a real lens (an NTU RGB+D clip, filmed by a Kinect v2's 84.1-degree colour camera)."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mocap_cli.solve import lens
from mocap_cli.solve.pose import Poses
from tests.conftest import reference_bvh_positions

DATA = Path(__file__).parent / "data"
SIZE = (1920, 1080)


def filmed(fov: float, depth: float = 3.0, frames: int = 120, pixel_noise: float = 3.0, depth_noise: float = 0.03,
           seed: int = 0) -> Poses:
    """CMU 01_01's joints (metres, 1.7 m tall) ``depth`` m from a camera of ``fov`` degrees,
    as MediaPipe reports a person: image landmarks with ``pixel_noise``, metric landmarks
    about the hips with ``depth_noise`` (camera axes: x right, y down, z away)."""
    _, pos, _ = reference_bvh_positions(DATA / "bvh" / "assimp_01_01.bvh")
    pos = pos[::4][:frames][:, np.arange(33) % pos.shape[1]]  # 33 landmarks: its 31 joints and two again
    pos = pos * (1.7 / np.ptp(pos[0, :, 1]))
    body = (pos - pos[:, :1]) * np.array([1.0, -1.0, -1.0])  # Y up, facing +Z to the camera's axes, facing it
    rng = np.random.default_rng(seed)
    w, h = SIZE
    f = (w / 2) / np.tan(np.radians(fov) / 2)
    cam = body + np.array([0.3, 0.2, depth])
    image = (f * cam[..., :2] / cam[..., 2:] + rng.normal(0, pixel_noise, cam[..., :2].shape)) / SIZE + 0.5
    world = body + rng.normal(0, depth_noise, body.shape)
    return Poses(image, np.full(body.shape[:2], 0.99), world, np.ones(len(body), bool))


@pytest.mark.parametrize("fov", [50.0, 84.1, 110.0])
def test_the_lens_of_a_filmed_body_is_found_within_five_degrees(fov):
    found = lens.lens_from_person(filmed(fov), SIZE)
    assert found is not None
    best, low, high = found
    assert abs(best - fov) <= 5.0, found
    assert low <= best <= high and high - low <= lens.FOV_SPREAD


def test_a_body_far_beyond_its_own_depth_shows_no_lens():
    """At 40 m a body's depth is no perspective: any telephoto fits, and none is claimed."""
    assert lens.lens_from_person(filmed(60.0, depth=40.0), SIZE) is None


def test_a_real_kinect_video_shows_its_colour_lens(tmp_path):
    """The NTU clip through record and solve, no --fov: the lens found is the Kinect's, and said."""
    mocap = [sys.executable, "-m", "mocap_cli.cli"]
    r = subprocess.run([*mocap, "record", "-o", str(tmp_path / "take"), "--webcam", str(DATA / "video" / "ntu_sample.avi")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([*mocap, "solve", str(tmp_path / "take"), "-o", str(tmp_path / "o.bvh"), "--body", "webcam",
                        "--face", "none"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    said = re.search(r"lens taken as (\d+) degrees horizontal, estimated from the person \((\d+)-(\d+) degrees\)",
                     r.stderr)
    assert said, r.stderr
    best, low, high = map(float, said.groups())
    assert abs(best - 84.1) <= 8.0 and low <= 84.1 + 2.0 and high >= 84.1 - 8.0
