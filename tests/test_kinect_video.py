"""The webcam body of a real Kinect v2 colour video against the Kinect's own skeleton of the same
frames (``tests/kinect_video.py``), and mirrored frames undone (the SDK's colour frames are mirrored)."""

import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from tests import kinect_video
from tests.conftest import DATA


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ntu")
    truth, ok = kinect_video.kinect()
    ours = kinect_video.solved(folder, "--fov", "kinect-v2", "--mirrored")
    return folder, truth, ok, ours


def test_the_colour_video_s_coordinates_are_the_kinect_s_mirrored():
    """The premise: the skeleton's colour coordinates grow with camera-space X (the sensor's left),
    so the video is the camera's mirror image; and the clip has the skeleton's 103 frames."""
    import cv2

    from formats import ntu

    lines = kinect_video.SKELETON.read_text().splitlines()
    first = [[float(v) for v in lines[4 + k].split()] for k in range(25)]  # frame 0, body 0: x y z dX dY cX cY ...
    x, colour_x = np.array(first)[:, 0], np.array(first)[:, 5]
    assert np.corrcoef(x, colour_x)[0, 1] > 0.9
    cap = cv2.VideoCapture(str(kinect_video.CLIP))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == ntu.parse(kinect_video.SKELETON).frames == 103
    cap.release()


def test_the_webcam_body_stands_where_the_kinect_saw_the_person(clip):
    """Goals: within 80 mm of the Kinect's tracked joints after one similarity fit over the clip,
    the fit's scale (the distance's error) within 10 % of 1, the pose alone (a fit per frame)
    within 50 mm."""
    _, truth, ok, ours = clip
    err, scale = kinect_video.clip_fit(ours, truth, ok)
    per_frame = kinect_video.frame_fits(ours, truth, ok)
    print(f"NTU clip against its Kinect skeleton: {1000 * err[ok].mean():.1f} mm after one fit (scale {scale:.3f}), "
          f"{1000 * per_frame.mean():.1f} mm per frame")
    assert err[ok].mean() <= 0.080 and abs(scale - 1) <= 0.10 and per_frame.mean() <= 0.050


def test_a_mirrored_video_solved_as_unmirrored_is_the_mirror_person(clip):
    """Without --mirrored the body is the person's mirror image, its left where the right was:
    no rotation brings it onto the Kinect's (at least 1.5x as far after the same fit)."""
    folder, truth, ok, ours = clip
    plain = kinect_video.solved(folder, "--fov", "kinect-v2", "--not-mirrored")
    mirrored_err = kinect_video.clip_fit(ours, truth, ok)[0][ok].mean()
    assert kinect_video.clip_fit(plain, truth, ok)[0][ok].mean() > 1.5 * mirrored_err


UNMIRRORED = """
import sys
import cv2
import numpy as np
from mocap_cli.solve import pose
image = cv2.imread(sys.argv[1])
jpegs = [cv2.imencode(".jpg", im)[1].tobytes() for im in (image, cv2.flip(image, 1))]
seen, flipped = (pose._estimate([j], None, None) for j in jpegs)
back = pose.unmirrored(flipped)
np.savez(sys.argv[2], image=seen.image[0], world=seen.world[0], back_image=back.image[0], back_world=back.world[0],
         flipped_image=flipped.image[0], visibility=seen.visibility[0])
"""


def test_unmirrored_landmarks_are_those_of_the_camera_s_own_view(tmp_path):
    """MediaPipe on a photo flipped left to right, unmirrored, gives the landmarks of the photo
    itself: in the image within 1.5 % of its width, in the world within 10 cm (median; MediaPipe
    guesses depth a few centimetres apart on a mirror image, 3-4 cm per axis here), where the
    flipped landmarks taken as they come are far off (a world x not negated: 28 cm)."""
    photo = DATA / "h36m" / "S1_Directions_1.54138969_000001.jpg"
    r = subprocess.run([sys.executable, "-c", UNMIRRORED, str(photo), str(tmp_path / "o.npz")], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    got = np.load(tmp_path / "o.npz")
    body = np.arange(11, 33)  # the body's landmarks (not the face's, which MediaPipe places loosely)
    image_err = np.linalg.norm(got["back_image"] - got["image"], axis=-1)[body]
    world_err = np.linalg.norm(got["back_world"] - got["world"], axis=-1)[body]
    assert np.median(image_err) < 0.015 and np.median(world_err) < 0.10, (image_err, world_err)
    assert np.median(np.linalg.norm(got["flipped_image"] - got["image"], axis=-1)[body]) > 5 * np.median(image_err)


def test_a_mirrored_face_s_points_are_its_mirror_s():
    """dlib's 68 points of a face photo flipped left to right, each taken as its mirror point
    (``face.MIRROR_68``) with x flipped back, are the photo's own points (within 3 % of the eyes'
    distance, as the landmarker's own error on a video is), and the face solved from the flipped
    photo with ``mirrored`` is the photo's."""
    import cv2

    from formats import skeletons
    from mocap_cli.solve import face

    image = cv2.imread(str(DATA / "images" / "astronaut.jpg"))
    frames = [cv2.imencode(".jpg", im)[1].tobytes() for im in (image, cv2.flip(image, 1))]
    landmarker = face.DlibLandmarker()
    found = [face.landmarks([frame], landmarker) for frame in frames]  # each photo searched on its own
    assert all(f[1].all() for f in found)
    pts = np.concatenate([f[0] for f in found])
    back = pts[1][face.MIRROR_68] * np.array([-1.0, 1.0]) + np.array([image.shape[1] - 1, 0.0])
    iod = np.linalg.norm(pts[0][36] - pts[0][45])
    assert np.linalg.norm(back - pts[0], axis=-1).mean() < 0.03 * iod
    assert np.linalg.norm(pts[1] - pts[0], axis=-1).mean() > 0.3 * iod  # the flipped photo's points themselves
    performer = skeletons.performer()
    tracks = [face.solve(SimpleNamespace(name="webcam", payloads=[frame]), np.zeros(1), performer, mirrored=m)
              for frame, m in zip(frames, (False, True), strict=True)]
    own, mirror = (t.translations[0] for t in tracks)
    assert np.abs(mirror - own).max() < 0.1 * np.ptp(own[:, 0])


def test_record_keeps_that_the_webcam_is_mirrored_and_solve_can_say_otherwise(tmp_path):
    """``record --mirrored`` keeps it in the take's manifest; ``solve`` takes it from there unless told
    (``--mirrored``/``--not-mirrored``), and a manifest's value that is not ``true`` is not mirrored."""
    import json

    from mocap_cli.solve.take import is_mirrored

    photo = DATA / "h36m" / "S8_WalkDog_1.55011271_000026.jpg"
    r = subprocess.run([sys.executable, "-m", "mocap_cli.cli", "record", "-o", str(tmp_path / "t"), "--webcam",
                        str(photo), "--mirrored"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    device = json.loads((tmp_path / "t" / "take.json").read_text())["devices"]["webcam"]
    assert device["mirrored"] is True
    assert is_mirrored(device, None) and not is_mirrored(device, False) and is_mirrored({}, True)
    assert not is_mirrored({}, None) and not is_mirrored({"mirrored": "no"}, None)


def test_the_lite_pose_model_solves_the_clip_at_its_own_cost(clip, tmp_path):
    """``--pose-model lite`` (MediaPipe's lite landmark model, installed as MediaPipe's own download
    would): the pose per frame within the goal's 50 mm of the Kinect's (45.3 mm), placed within 15 cm
    after one fit over the clip (132 mm, the fit's scale 0.86: the lite model's segments are 5-19 %
    shorter than the full model's, not in proportion), and not the full model's body (the option
    reaches MediaPipe)."""
    from tests import pose_models

    _, truth, ok, full = clip
    with pose_models.installed("lite"):
        ours = kinect_video.solved(tmp_path, "--fov", "kinect-v2", "--mirrored", "--pose-model", "lite")
    per_frame = kinect_video.frame_fits(ours, truth, ok)
    err, scale = kinect_video.clip_fit(ours, truth, ok)
    print(f"lite model: {1000 * per_frame.mean():.1f} mm per frame, {1000 * err[ok].mean():.1f} mm after one fit "
          f"(scale {scale:.3f})")
    assert per_frame.mean() <= 0.050 and err[ok].mean() <= 0.15
    assert np.linalg.norm(ours - full, axis=-1).mean() > 0.005


def test_looking_at_one_frame_in_three_keeps_the_pose(clip):
    """``--pose-rate 10`` on the 30 fps clip (MediaPipe looks at a third of the frames, the others
    interpolated): the pose per frame within the goal's 50 mm of the Kinect's (40.6 mm; every
    frame 41.0) and the body within 10 cm after one fit over the clip (76 mm; every frame 52:
    MediaPipe's visibility, smoothed per frame it looks at, lets an arm's segments into the depth
    later), and not the every-frame body (the option reaches MediaPipe)."""
    folder, truth, ok, every_frame = clip
    ours = kinect_video.solved(folder, "--fov", "kinect-v2", "--mirrored", "--pose-rate", "10")
    per_frame = kinect_video.frame_fits(ours, truth, ok)
    err, scale = kinect_video.clip_fit(ours, truth, ok)
    print(f"--pose-rate 10: {1000 * per_frame.mean():.1f} mm per frame, {1000 * err[ok].mean():.1f} mm after one "
          f"fit (scale {scale:.3f})")
    assert per_frame.mean() <= 0.050 and err[ok].mean() <= 0.10 and 0.9 <= scale <= 1.1
    assert np.linalg.norm(ours - every_frame, axis=-1).mean() > 0.002


def test_the_heavy_model_looking_six_times_a_second_meets_the_goals(clip):
    """``--pose-model heavy --pose-rate 6`` (one frame in five looked at: under 1 s of CPU per
    video second, ``bench/webcam_real.py``): the pose per frame within 50 mm of the Kinect's
    (42.8 mm), the body within 80 mm after one fit over the clip (61.3) and that fit's scale
    within 10 % of 1 (0.990)."""
    from tests import pose_models

    folder, truth, ok, _ = clip
    with pose_models.installed("heavy"):
        ours = kinect_video.solved(folder, "--fov", "kinect-v2", "--mirrored", "--pose-model", "heavy",
                                   "--pose-rate", "6")
    per_frame = kinect_video.frame_fits(ours, truth, ok)
    err, scale = kinect_video.clip_fit(ours, truth, ok)
    print(f"heavy at 6 Hz: {1000 * per_frame.mean():.1f} mm per frame, {1000 * err[ok].mean():.1f} mm after one "
          f"fit (scale {scale:.3f})")
    assert per_frame.mean() <= 0.050 and err[ok].mean() <= 0.080 and 0.9 <= scale <= 1.1


def test_a_pose_model_that_cannot_be_had_is_one_line_and_nothing_written(tmp_path):
    """A landmark model MediaPipe has not got and cannot download (no network: a proxy nobody
    listens on) is one line saying where the file goes, exit 2, no output, no half-written model."""
    import os

    from mocap_cli.solve import pose

    heavy = pose.model_path("heavy")
    if heavy.exists():
        pytest.skip("the heavy model is installed here: there is nothing to download")
    take = tmp_path / "t"
    photo = DATA / "h36m" / "S8_WalkDog_1.55011271_000026.jpg"
    mocap = [sys.executable, "-m", "mocap_cli.cli"]
    subprocess.run([*mocap, "record", "-o", str(take), "--webcam", str(photo)], check=True, capture_output=True,
                   timeout=300)
    env = {**os.environ, "https_proxy": "http://127.0.0.1:9", "HTTPS_PROXY": "http://127.0.0.1:9"}
    r = subprocess.run([*mocap, "solve", str(take), "-o", str(tmp_path / "o.bvh"), "--pose-model", "heavy"],
                       capture_output=True, text=True, timeout=300, env=env)
    lines = [x for x in r.stderr.splitlines() if x.startswith("error:")]
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "pose_landmark_heavy.tflite" in lines[0] and str(heavy.parent) in lines[0]
    assert not (tmp_path / "o.bvh").exists() and not heavy.exists()


def test_a_download_cut_short_leaves_no_model_and_a_model_there_is_not_fetched(tmp_path, monkeypatch):
    """A download that fails half-way (the connection drops after some bytes) leaves no file for the
    next run to load; a model already there is used as it is, with no download said."""
    from mediapipe.python.solutions import download_utils

    from mocap_cli.errors import InputError
    from mocap_cli.solve import pose

    target = tmp_path / "pose_landmark_heavy.tflite"

    def cut_short(_name):
        target.write_bytes(b"TFL3" + bytes(1000))
        raise ConnectionResetError("connection reset by peer")

    monkeypatch.setattr(pose, "model_path", lambda model: tmp_path / f"pose_landmark_{model}.tflite")
    monkeypatch.setattr(download_utils, "download_oss_model", cut_short)
    monkeypatch.setenv("npm_config_registry", "http://127.0.0.1:9/")  # the registry first: nobody there
    with pytest.raises(InputError, match="connection reset"):
        pose.ensure_model("heavy")
    assert not target.exists()
    (tmp_path / "pose_landmark_lite.tflite").write_bytes(b"model")
    said = []
    pose.ensure_model("lite", note=said.append)
    assert said == []


def test_solving_a_take_in_python_fetches_the_model_before_any_worker(tmp_path, monkeypatch):
    """``solve_take`` (the library, not the command) asks for the landmark model first too: a model
    that cannot be had is the same one-line error, before MediaPipe runs."""
    from mocap_cli.errors import InputError
    from mocap_cli.solve import pose
    from mocap_cli.solve.take import solve_take

    if pose.model_path("heavy").exists():
        pytest.skip("the heavy model is installed here: there is nothing to download")
    photo = DATA / "h36m" / "S8_WalkDog_1.55011271_000026.jpg"
    subprocess.run([sys.executable, "-m", "mocap_cli.cli", "record", "-o", str(tmp_path / "t"), "--webcam",
                    str(photo)], check=True, capture_output=True, timeout=300)
    monkeypatch.setenv("https_proxy", "http://127.0.0.1:9")
    monkeypatch.setenv("HTTPS_PROXY", "http://127.0.0.1:9")
    with pytest.raises(InputError, match="pose_landmark_heavy.tflite is not installed"):
        solve_take(tmp_path / "t", body="webcam", face=False, pose_model="heavy")


def test_a_mirrored_take_s_face_is_the_camera_s_own(tmp_path):
    """A take of a face photo flipped left to right, recorded ``--mirrored``, solves (face only) to the
    face of the photo itself, far nearer than the flipped face taken as it comes (a face is nearly
    symmetric, so that is near too): the take's word reaches the face solver."""
    import cv2

    from formats import skeletons
    from mocap_cli.solve.take import solve_take

    image = cv2.imread(str(DATA / "images" / "astronaut.jpg"))
    cv2.imwrite(str(tmp_path / "flipped.jpg"), cv2.flip(image, 1))
    faces = {}
    for name, photo, flags in (("own", DATA / "images" / "astronaut.jpg", []),
                               ("mirror", tmp_path / "flipped.jpg", ["--mirrored"])):
        subprocess.run([sys.executable, "-m", "mocap_cli.cli", "record", "-o", str(tmp_path / name), "--webcam",
                        str(photo), *flags], check=True, capture_output=True, timeout=300)
        for told in (None, False):
            motion = solve_take(tmp_path / name, body="none", mirrored=told)
            faces[name, told] = motion.translations[0, motion.skeleton.indices(skeletons.face_names())]
    own = faces["own", None]
    undone, as_it_comes = (np.linalg.norm(faces["mirror", m] - own, axis=-1).mean() for m in (None, False))
    print(f"mirrored face: {1000 * undone:.2f} mm from the photo's, {1000 * as_it_comes:.2f} mm taken as it comes")
    assert undone < 0.5 * as_it_comes


def test_a_take_s_lens_that_is_not_degrees_is_one_line(tmp_path):
    """A take.json (someone else's) whose webcam lens is not a number of degrees: one line, exit 2,
    nothing written (it crashed on the lens's arithmetic)."""
    import json

    photo = DATA / "h36m" / "S8_WalkDog_1.55011271_000026.jpg"
    mocap = [sys.executable, "-m", "mocap_cli.cli"]
    subprocess.run([*mocap, "record", "-o", str(tmp_path / "t"), "--webcam", str(photo), "--fov", "47"], check=True,
                   capture_output=True, timeout=300)
    manifest = tmp_path / "t" / "take.json"
    for bad in ("wide", True, 400, None):
        m = json.loads(manifest.read_text())
        m["devices"]["webcam"]["fov_deg"] = bad if bad is not None else [47]
        manifest.write_text(json.dumps(m))
        r = subprocess.run([*mocap, "solve", str(tmp_path / "t"), "-o", str(tmp_path / "o.bvh"), "--body", "webcam",
                            "--face", "none"], capture_output=True, text=True, timeout=300)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and "fov_deg" in r.stderr, r.stderr
        assert not (tmp_path / "o.bvh").exists()


def test_a_part_left_out_on_purpose_is_not_warned_of(tmp_path):
    """``--face none`` (``--body none``) leaves that group untracked as asked: no warning that no
    stream drives it; the hands, which nothing drives, are still warned of."""
    photo = DATA / "h36m" / "S8_WalkDog_1.55011271_000026.jpg"
    mocap = [sys.executable, "-m", "mocap_cli.cli"]
    subprocess.run([*mocap, "record", "-o", str(tmp_path / "t"), "--webcam", str(photo)], check=True,
                   capture_output=True, timeout=300)
    r = subprocess.run([*mocap, "solve", str(tmp_path / "t"), "-o", str(tmp_path / "o.bvh"), "--face", "none",
                        "--fov", "60"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "the face is untracked" not in r.stderr and "the hand_left is untracked in every frame" in r.stderr
