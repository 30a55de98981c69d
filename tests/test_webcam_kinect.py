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


class FakeFreenect2Module:
    """The pylibfreenect2 API surface the driver uses, standing in for a library that needs
    hardware and a hand-built libfreenect2."""

    class FrameType:
        Color, Ir, Depth = 1, 2, 4

    class Frame:
        def __init__(self, array, timestamp):
            self.array, self.timestamp = array, timestamp

        def asarray(self, dtype=None):
            return self.array.astype(dtype) if dtype is not None else self.array

    class SyncMultiFrameListener:
        def __init__(self, types):
            self.types, self.k, self.released = types, 0, 0

        def waitForNewFrame(self):
            self.k += 1
            color = np.full((1080, 1920, 4), self.k % 255, dtype=np.uint8)
            depth = np.full((424, 512), 1000.0 + self.k, dtype=np.float32)
            T = FakeFreenect2Module.FrameType
            return {T.Color: FakeFreenect2Module.Frame(color, 8000 * self.k),
                    T.Depth: FakeFreenect2Module.Frame(depth, 267 * self.k)}

        def release(self, frames):
            self.released += 1

    class Freenect2:
        def enumerateDevices(self):
            return 1

        def getDefaultDeviceSerialNumber(self):
            return "000123"

        def openDevice(self, serial):
            class Device:
                started = stopped = closed = False

                def setColorFrameListener(self, listener):
                    self.listener = listener

                def setIrAndDepthFrameListener(self, listener):
                    assert listener is self.listener

                def start(self):
                    self.started = True

                def stop(self):
                    self.stopped = True

                def close(self):
                    self.closed = True
            return Device()


def test_freenect2_driver_records_colour_and_depth(monkeypatch):
    import sys

    from devices import freenect2
    from tests.conftest import take_samples

    monkeypatch.setitem(sys.modules, "pylibfreenect2", FakeFreenect2Module)
    k = freenect2.Freenect2Kinect()
    k.open()
    got = take_samples(k, 3)
    k.close()
    assert k.listener.released == 3
    jpeg, depth = freenect2.split(got[1][2])
    assert depth.shape == (424, 512) and depth[0, 0] == 1002
    assert got[1][1] == pytest.approx(2 * 267 * 0.000125)
    import cv2

    assert cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR).shape == (1080, 1920, 3)


def test_freenect2_missing_says_what_to_install(monkeypatch):
    import sys

    from devices import freenect2
    from devices.errors import DeviceError

    monkeypatch.setitem(sys.modules, "pylibfreenect2", None)
    with pytest.raises(DeviceError, match="pylibfreenect2"):
        freenect2.Freenect2Kinect().open()
