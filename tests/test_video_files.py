"""Video files as takes: every frame at the file's own times, whatever the recorder's lag."""

import re
import subprocess
import sys

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from formats import rawtake
from mocap_cli.cli import cli
from mocap_cli.solve.timeline import increasing, stream_times


def video(path, frames: int = 90, fps: float = 30.0):
    """A Motion-JPEG AVI of a moving disc, written by OpenCV."""
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (320, 240))
    for k in range(frames):
        img = np.full((240, 320, 3), 40, np.uint8)
        cv2.circle(img, (40 + 2 * k, 120), 20, (255, 255, 255), -1)
        out.write(img)
    out.release()
    return path


def test_a_recorded_video_keeps_every_frame_at_its_own_times_and_solves_to_as_many(tmp_path):
    clip = video(tmp_path / "clip.avi")
    r = subprocess.run([sys.executable, "-m", "mocap_cli.cli", "record", "-o", str(tmp_path / "take"), "--webcam",
                        str(clip)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    said = r.stdout + r.stderr  # the summary gives the file's rate, whatever pace the recorder read it at
    assert re.search(r"^webcam\s+webcam\s+90\s+30\.00\s+0\s", said, re.M), said
    stream = rawtake.read_take(tmp_path / "take").streams["webcam"]
    assert len(stream.payloads) == 90 and stream.layout["clock"] == "file"
    np.testing.assert_allclose(stream.device_time, np.arange(90) / 30.0, atol=1e-12)
    times, info = stream_times(stream)
    assert info["clock"] == "file" and info["slope"] == 1.0
    np.testing.assert_allclose(np.diff(times), 1 / 30.0, atol=1e-9)  # the file's rate, not the recorder's pace
    out = CliRunner().invoke(cli, ["solve", str(tmp_path / "take"), "--body", "none", "-o", str(tmp_path / "o.bvh")])
    assert out.exit_code == 0, out.output
    assert "90 frames" in out.output


def test_a_file_clock_is_not_stretched_by_a_recorder_that_fell_behind(tmp_path):
    """Frames read late and later (a loaded machine): the host stamps drift, the times do not."""
    (tmp_path / "t").mkdir()
    path = tmp_path / "t" / "webcam.mstream"
    writer = rawtake.StreamWriter(path, "webcam", "webcam", {"clock": "file"})
    lag = np.cumsum(np.random.default_rng(0).uniform(0.0, 0.004, 300))  # up to 1.2 s behind by the end
    for k in range(300):
        writer.append(int((100.0 + k / 30.0 + lag[k]) * 1e9), k / 30.0, b"x")
    writer.close()
    stream = rawtake.read_stream(path)
    times, _ = stream_times(stream)
    np.testing.assert_allclose(np.diff(times), 1 / 30.0, atol=1e-9)
    assert abs(times[0] - 100.0) < 0.005
    stats = rawtake.stream_stats(stream)  # what record and info print: the file's rate, no gaps
    assert stats["rate"] == pytest.approx(30.0, abs=1e-9) and stats["gaps"] == 0


def test_a_clock_that_goes_back_never_reaches_the_solver():
    t = increasing(np.array([0.0, 0.033, 0.066, 0.0, 0.0, 0.1]))
    assert np.all(np.diff(t) > 0) and t[3] > 0.066 and t[5] == 0.1


def test_a_face_in_a_1080p_frame_is_found_in_a_shrunk_copy_where_it_is():
    """The face search looks in the frame shrunk to 640 then 1280 wide before the frame
    itself: a near and a far face are found where they are, boxes in the frame's pixels."""
    import pytest

    from mocap_cli.solve import face
    from tests.conftest import DATA

    portrait = cv2.imread(str(DATA / "images" / "astronaut.jpg"), cv2.IMREAD_GRAYSCALE)
    try:
        landmarker = face.DlibLandmarker()
    except ImportError:
        pytest.skip("the face extra is not installed")
    own = np.array(landmarker.detect(portrait), dtype=float)  # 512 x 512: as it is
    for size, at in ((1080, (0, 420)), (256, (400, 800))):
        frame = np.zeros((1080, 1920), np.uint8)
        frame[at[0]:at[0] + size, at[1]:at[1] + size] = cv2.resize(portrait, (size, size))
        box = np.array(landmarker.detect(frame))
        expected = own * size / 512 + [at[1], at[0], at[1], at[0]]
        assert np.abs(box - expected).max() < 0.06 * size, (size, box, expected)
