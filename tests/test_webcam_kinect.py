import numpy as np
import pytest

from devices import kinect2
from devices.sim.kinect import KinectTwin, joint_sigma_m
from devices.sim.video import make_head_video
from devices.webcam import Webcam
from tests.conftest import DATA


def test_webcam_driver_records_a_real_video_file(tmp_path):
    import cv2

    path = tmp_path / "face.avi"
    make_head_video(DATA / "images" / "astronaut.jpg", path, seconds=2.0, fps=25.0, size=(320, 240))
    cam = Webcam(str(path), pace=False)
    cam.open()
    assert cam.actual["frames"] == 50 and cam.actual["fps"] == 25.0
    frames = list(cam.samples())
    cam.close()
    assert len(frames) == 50
    np.testing.assert_allclose([f[1] for f in frames], np.arange(50) / 25.0, atol=1e-6)
    first = cv2.imdecode(np.frombuffer(frames[0][2], np.uint8), cv2.IMREAD_COLOR)
    assert first.shape == (240, 320, 3)


def avi_frames(path) -> list[bytes]:
    """The frames of an AVI file as its '00dc' chunks hold them (RIFF: a four-byte id, a
    little-endian size, the data padded to an even length), read without OpenCV."""
    data, frames = path.read_bytes(), []
    movi = data.index(b"movi") + 4
    i = movi
    while i + 8 <= len(data):
        cid, size = data[i:i + 4], int.from_bytes(data[i + 4:i + 8], "little")
        if cid == b"idx1":
            break
        if cid == b"LIST":
            i += 12
            continue
        if cid == b"00dc":
            frames.append(data[i + 8:i + 8 + size])
        i += 8 + size + (size & 1)
    return frames


def test_a_motion_jpeg_file_keeps_its_own_frames_and_loops(tmp_path):
    path = tmp_path / "face.avi"
    make_head_video(DATA / "images" / "astronaut.jpg", path, seconds=1.0, fps=10.0, size=(160, 120))
    truth = avi_frames(path)
    assert len(truth) == 10 and all(f[:2] == b"\xff\xd8" for f in truth)
    cam = Webcam(str(path), pace=False, loop=True)
    cam.open()
    stream = cam.samples()
    frames = [next(stream)[2] for _ in range(15)]
    cam.close()
    assert cam.actual["jpeg"] == "as delivered"
    assert [f.rstrip(b"\0") for f in frames] == [f.rstrip(b"\0") for f in truth + truth[:5]]


def test_a_photo_is_one_frame_of_its_own_bytes():
    photo = DATA / "h36m" / "S1_Directions_1.54138969_000001.jpg"
    cam = Webcam(str(photo), pace=False)
    cam.open()
    frames = list(cam.samples())
    cam.close()
    assert [f[2] for f in frames] == [photo.read_bytes()] and cam.actual["jpeg"] == "as delivered"


def test_a_video_of_another_codec_is_encoded_as_jpeg(tmp_path):
    import cv2

    cam = Webcam(str(DATA / "video" / "ntu_sample.avi"), pace=False)
    cam.open()
    first = next(cam.samples())[2]
    cam.close()
    assert cam.actual["jpeg"] == "encoded at quality 90" and first[:2] == b"\xff\xd8"
    assert cv2.imdecode(np.frombuffer(first, np.uint8), cv2.IMREAD_COLOR).shape == (1080, 1920, 3)


def test_webcam_missing_source_is_a_clear_error():
    from devices.errors import DeviceError

    with pytest.raises(DeviceError, match="cannot open"):
        Webcam("/nonexistent/video.avi").open()


def twin(**kw):
    F = 90
    t = np.arange(F) / 30.0
    pos = np.zeros((F, 25, 3))
    pos[:, :, 1] = 1.0 + 0.01 * np.arange(25)
    pos[:, :, 0] = 0.2 * np.sin(t)[:, None]
    q = np.tile([0.0, 0.0, 0.0, 1.0], (F, 25, 1))
    return KinectTwin(pos, q, 30.0, p_inferred=0.0, p_lost=0.0, p_swap=0.0, **kw), pos


def test_body_frame_records_round_trip():
    rec = kinect2.empty_frame()
    rec["relative_time"] = 123456789
    rec["bodies"][3]["joints"]["position"][5] = [1, 2, 3]
    back = kinect2.decode([kinect2.encode(rec), kinect2.encode(rec)])
    assert back.shape == (2,) and back[1]["relative_time"] == 123456789
    np.testing.assert_array_equal(back[0]["bodies"][3]["joints"]["position"][5], [1, 2, 3])
    with pytest.raises(ValueError):
        kinect2.decode(b"short")


def test_twin_camera_space_noise_floor_and_end_joints():
    tw, pos = twin(tilt_deg=0.0)
    frames = np.array([tw.frame(n) for n in range(90)])
    body = frames["bodies"][:, 2]
    assert np.all(body["tracked"] == 1) and np.all(frames["bodies"][:, 0]["tracked"] == 0)
    cam = body["joints"]["position"].astype(np.float64)
    expect = np.stack([-pos[..., 0], pos[..., 1] - 0.8, 3.0 - pos[..., 2]], -1)  # facing the sensor
    err = cam - expect
    rms = np.sqrt(np.mean(np.sum(err ** 2, -1), axis=0))
    np.testing.assert_allclose(rms, joint_sigma_m() * np.sqrt(3), rtol=0.35)
    ends = [kinect2.JOINT_TYPES.index(n) for n in ("Head", "HandTipLeft", "FootRight")]
    assert np.all(body["joints"]["orientation"][:, ends] == 0)
    np.testing.assert_allclose(frames["floor_plane"][0], [0, 1, 0, 0.8], atol=1e-6)
    np.testing.assert_allclose(np.diff(frames["relative_time"]), kinect2.TICKS_PER_SECOND / 30, atol=1)


def test_twin_orientations_are_the_world_ones_seen_from_the_sensor():
    """Each joint's orientation in a body frame is its world orientation turned by the
    sensor's own rotation (facing the performer, tilted): scipy composes the truth."""
    from scipy.spatial.transform import Rotation

    F = 12
    q = Rotation.random(F * 25, random_state=7).as_quat().reshape(F, 25, 4)  # x, y, z, w
    tw = KinectTwin(np.ones((F, 25, 3)), q, 30.0, tilt_deg=7.0, p_inferred=0.0, p_lost=0.0, p_swap=0.0)
    got = np.array([tw.frame(n) for n in range(F)])["bodies"][:, 2]["joints"]["orientation"].astype(np.float64)
    truth = (Rotation.from_matrix(tw.rotation) * Rotation.from_quat(q.reshape(-1, 4))).as_quat().reshape(q.shape)
    has = np.linalg.norm(got, axis=-1) > 0.5  # the end joints carry none
    assert has.sum() == F * (25 - len(tw.ends))
    np.testing.assert_allclose(np.abs(np.sum(got * truth, -1))[has], 1.0, atol=1e-6)


def test_twin_faults_inferred_lost_and_swapped():
    tw, pos = twin(seed=3)
    sides = np.array([0.5 if n.endswith("Left") else -0.5 if n.endswith("Right") else 0.0
                      for n in kinect2.JOINT_TYPES])
    tw.positions = pos + np.stack([np.broadcast_to(sides, pos.shape[:2]), 0 * pos[..., 1], 0 * pos[..., 2]], -1)
    tw.p_inferred, tw.p_lost, tw.p_swap = 0.2, 0.05, 0.05
    frames = np.array([tw.frame(n) for n in range(300)])
    states = frames["bodies"][:, 2]["joints"]["state"]
    assert (states == kinect2.INFERRED).any() and (states == kinect2.NOT_TRACKED).any()
    left = kinect2.JOINT_TYPES.index("HipLeft")  # never lost: only the swap moves it across
    x = frames["bodies"][:, 2]["joints"]["position"][:, left, 0]
    swapped = x > 0  # the performer's left is at camera -x (mirrored view), so +x means swapped
    assert 0 < swapped.sum() < 150


def test_freenect2_driver_records_colour_depth_and_the_camera_parameters():
    """The real driver above the emulated pylibfreenect2 of the colour + depth twin."""
    from devices import freenect2, kinect_camera
    from devices.sim import freenect2 as sim_freenect2
    from mocap_cli import simulate
    from tests.conftest import take_samples

    twin = simulate.rgbd_twin()
    k = freenect2.Freenect2Kinect(module=sim_freenect2.module(twin, realtime=False))
    k.open()
    got = take_samples(k, 3)
    k.close()
    jpeg, depth = freenect2.split(got[1][2])
    assert depth.shape == (424, 512) and depth.dtype == np.dtype("<u2")
    assert got[2][1] - got[1][1] == pytest.approx(1 / 30, abs=2 * freenect2.TIMESTAMP_SECONDS)
    import cv2

    color = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert color.shape == (1080, 1920, 3)
    camera = k.facts()["camera"]
    assert kinect_camera.ir_from(camera["ir"]) == sim_freenect2.IR
    assert kinect_camera.color_from(camera["color"]) == sim_freenect2.COLOR
    centre = twin.centre(1 / 30)
    card = np.abs(depth.astype(float) - centre[2] * 1000) < 15
    assert 0.1 < card.mean() < 0.6 and np.abs(depth[0, 0] - twin.wall * 1000) < 15  # the card, the wall behind


def test_freenect2_missing_says_what_to_install(monkeypatch):
    import sys

    from devices import freenect2
    from devices.errors import DeviceError

    monkeypatch.setitem(sys.modules, "pylibfreenect2", None)
    with pytest.raises(DeviceError, match="pylibfreenect2"):
        freenect2.Freenect2Kinect().open()
