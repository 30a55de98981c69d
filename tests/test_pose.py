"""A body without Windows: Kinect colour + depth and webcam video through MediaPipe Pose,
on the twins (a real portrait as a card moved by a known motion, seen by the real
freenect2 and webcam drivers), checked against that motion and against human sizes."""

import contextlib
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from devices import kinect2, kinect_camera
from formats import rawtake, skeletons
from mocap_cli import simulate
from mocap_cli.cli import cli
from mocap_cli.errors import InputError
from mocap_cli.solve import body_video, lens
from mocap_cli.solve.take import solve_take
from mocap_cli.solve.timeline import stream_times

NAMES = list(kinect2.JOINT_TYPES)
UPPER = ("Head", "Neck", "SpineShoulder", "ShoulderLeft", "ShoulderRight")


def record(tmp_path_factory, name, *args):
    take = tmp_path_factory.mktemp(name) / "take"
    r = CliRunner().invoke(cli, ["record", "-o", str(take), "--simulate", "--duration", "4", *args])
    assert r.exit_code == 0, r.output
    return take


@pytest.fixture(scope="module")
def rgbd(tmp_path_factory):
    take = record(tmp_path_factory, "rgbd", "--kinect-mode", "rgbd")
    t = rawtake.read_take(take)
    stream = t.streams["kinect-rgbd"]
    times, _ = stream_times(stream, 0.0)
    # in one process, as a suite that has run MediaPipe here solves (a take of 120 frames or more
    # is otherwise solved in chunks, each tracked afresh: 119 frames recorded under load solved
    # one way, 121 the other)
    return take, body_video.rgbd_track(stream, times, t.manifest["devices"]["kinect-rgbd"]["camera"], workers=1)


@pytest.fixture(scope="module")
def webcam(tmp_path_factory):
    take = record(tmp_path_factory, "webcam", "--webcam", "0", "--height", "1.62")
    t = rawtake.read_take(take)
    stream = t.streams["webcam"]
    times, _ = stream_times(stream, 0.0)
    return take, body_video.webcam_track(stream, times, height=t.manifest["performer"]["height_m"])


def fraction(track, joint, state):
    return float(np.mean(track.meta["states"][:, NAMES.index(joint)] == state))


def assert_a_human_upper_body(track):
    for joint in UPPER:  # the portrait shows the head and shoulders
        assert fraction(track, joint, kinect2.TRACKED) > 0.95, joint
    for joint in ("FootLeft", "FootRight"):  # out of the picture
        assert fraction(track, joint, kinect2.NOT_TRACKED) > 0.8, joint
    cam = track.meta["camera_positions"]
    width = np.median(np.linalg.norm(cam[:, NAMES.index("ShoulderLeft")] - cam[:, NAMES.index("ShoulderRight")], axis=-1))
    assert 0.25 <= width <= 0.55
    sk = track.meta["skeleton"]
    for side in ("Left", "Right"):
        assert 0.2 <= np.linalg.norm(sk.offsets[sk.index(f"Elbow{side}")]) <= 0.4  # upper arm
        assert 0.2 <= np.linalg.norm(sk.offsets[sk.index(f"Wrist{side}")]) <= 0.4  # forearm
    head = track.joints.tolist().index(sk.index("Head"))
    assert np.all(track.confidence[:, head] == 1.0)


def test_rgbd_body_follows_the_card_at_its_depth(rgbd):
    _, track = rgbd
    assert_a_human_upper_body(track)
    cam = track.meta["camera_positions"]
    mid = (cam[:, NAMES.index("ShoulderLeft")] + cam[:, NAMES.index("ShoulderRight")]) / 2
    truth = simulate.rgbd_twin().centre(np.arange(len(mid)) / 30.0)  # the twin's frame n is at n / 30 s
    assert np.corrcoef(mid[:, 0], truth[:, 0])[0, 1] > 0.9
    assert np.abs(mid[:, 2] - truth[:, 2]).max() < 0.05  # at the card's known depth
    # metric, not only in step: the card's approach along Z (measured depth) at its own size, and
    # its sway along X (0.15 m, through the lens and MediaPipe's landmarks, which its smoothing
    # lags: 0.93 of it tracked in one run, 0.98 in chunks)
    assert abs(np.polyfit(truth[:, 2], mid[:, 2], 1)[0] - 1.0) < 0.01
    assert abs(np.polyfit(truth[:, 0], mid[:, 0], 1)[0] - 1.0) < 0.1
    assert track.meta["floor"].startswith("not seen")  # a card with no feet: no floor to fit


def test_a_rate_looks_at_fewer_frames_and_lifts_each_by_its_own_depth(rgbd, monkeypatch):
    """At ``rate`` 10 on the 30 fps twin MediaPipe looks at one frame in three and the last
    (counted), the frames between are interpolated and then lifted by their own depth frames: the
    body follows the card's known approach in depth (the depth is measured, not interpolated:
    every frame's shoulders at the card's depth) as closely as at every frame."""
    from devices import freenect2
    from mocap_cli.solve import pose

    take, every_frame = rgbd
    t = rawtake.read_take(take)
    stream = t.streams["kinect-rgbd"]
    times = stream_times(stream, 0.0)[0]
    looked = []
    seen = pose.landmarks_of
    monkeypatch.setattr(pose, "landmarks_of", lambda graph, jpeg: looked.append(jpeg) or seen(graph, jpeg))
    track = body_video.rgbd_track(stream, times, t.manifest["devices"]["kinect-rgbd"]["camera"], workers=1, rate=10)
    F = len(stream.payloads)
    assert body_video.stride(times, 10) == 3 and len(looked) == len(range(0, F, 3)) + ((F - 1) % 3 != 0)
    assert looked[1] == freenect2.split(stream.payloads[3])[0] and looked[-1] == freenect2.split(stream.payloads[-1])[0]
    assert "one frame in 3 (10 Hz)" in track.meta["landmarker"]
    for joint in UPPER:  # tracked between the looks too (their landmarks have depth there)
        assert fraction(track, joint, kinect2.TRACKED) > 0.95, joint
    truth = simulate.rgbd_twin().centre(np.arange(F) / 30.0)
    for body in (track, every_frame):
        cam = body.meta["camera_positions"]
        mid = (cam[:, NAMES.index("ShoulderLeft")] + cam[:, NAMES.index("ShoulderRight")]) / 2
        assert np.abs(mid[:, 2] - truth[:, 2]).max() < 0.05
        assert abs(np.polyfit(truth[:, 2], mid[:, 2], 1)[0] - 1.0) < 0.01


def test_frames_between_two_looks_are_the_straight_line_and_a_lost_person_is_not_bridged():
    """``pose.fill_between``: between two looked-at frames that found the person, each landmark on
    the line between them (by time); next to a look that found nobody, nothing is made up; the
    looks themselves are left as they were."""
    from mocap_cli.solve import pose

    F = 7
    found = np.array([True, False, False, True, False, False, False])
    image = np.zeros((F, 33, 2))
    image[0], image[3] = 0.1, 0.4
    world = np.zeros((F, 33, 3))
    world[3] = 0.3
    poses = pose.Poses(image, np.where(found[:, None], 0.9, 0.0) * np.ones((F, 33)), world, found.copy(),
                       looked=np.isin(np.arange(F), [0, 3, 6]))
    looks = pose.looked_at(F, 3)
    assert list(looks) == [0, 3, 6] and list(pose.looked_at(8, 3)) == [0, 3, 6, 7]
    for a, b in zip(looks[:-1], looks[1:], strict=True):
        pose.fill_between(poses, a, b)
    assert poses.found.tolist() == [True, True, True, True, False, False, False]
    assert np.allclose(poses.image[1:3, :, 0], [[0.2], [0.3]]) and np.allclose(poses.world[1:3, :, 2], [[0.1], [0.2]])
    assert np.allclose(poses.visibility[1:3], 0.9) and not poses.image[4:].any()
    assert poses.measured.tolist() == [True, False, False, True, False, False, False]
    assert np.allclose(poses.image[[0, 3], 0, 0], [0.1, 0.4]) and np.allclose(poses.world[[0, 3], 0, 2], [0.0, 0.3])


@pytest.mark.parametrize("model", ["full", "lite"])
def test_the_live_body_worker_gives_the_joints_of_the_offline_solve(rgbd, model):
    """``mocap live``'s colour + depth body process, sent the take's records one by one,
    answers with the joints the offline solve (in one process, as MediaPipe tracks a video)
    found in them where tracked, and the untracked joints held, never at the camera; with the
    landmark model ``live --pose-model`` gives it as with ``solve``'s."""
    from mocap_cli.vmc_live import _start, body_worker
    from tests import pose_models

    take, _ = rgbd
    t = rawtake.read_take(take)
    stream = t.streams["kinect-rgbd"]
    with pose_models.installed(model) if model != "full" else contextlib.nullcontext():
        (pipe, worker), problem, loaded = _start(body_worker, "test-live-body", model)
        try:
            assert problem is None and loaded == (model,), (problem, loaded)
            pipe.send(t.manifest["devices"]["kinect-rgbd"]["camera"])
            answers = []
            for rec in stream.payloads:
                pipe.send_bytes(rec)
                answers.append(pipe.recv())
        finally:
            pipe.close()
            worker.join(timeout=10)
        # offline in one process: MediaPipe tracks the frames in one run, as live
        one = body_video.rgbd_track(stream, stream_times(stream, 0.0)[0],
                                    t.manifest["devices"]["kinect-rgbd"]["camera"], workers=1, model=model)
    offline, states = one.meta["camera_positions"], one.meta["states"]
    found = [f for f, a in enumerate(answers) if a is not None]
    assert len(found) >= 0.9 * len(answers)
    live = np.stack([answers[f][0] for f in found])
    live_states = np.stack([answers[f][1] for f in found])
    same = np.mean((live_states != kinect2.NOT_TRACKED) == (states[found] != kinect2.NOT_TRACKED))
    tracked = (states[found] != kinect2.NOT_TRACKED) & (live_states != kinect2.NOT_TRACKED)
    err = np.linalg.norm(live - offline[found], axis=-1)[tracked]
    print(f"live body worker: {len(found)} of {len(answers)} frames, joints {1000 * np.median(err):.2f} mm "
          f"(median) from the offline solve's, {1000 * np.percentile(err, 95):.2f} mm p95; the same joints "
          f"tracked in {100 * same:.1f} %")
    assert same == 1.0 and err.max() < 1e-6
    assert np.all(np.linalg.norm(live, axis=-1) > 0.5)  # every joint, held or hung, on the body 1.6 m away
    parents = skeletons.kinect_v2_parents()
    bones = [(NAMES.index(c), NAMES.index(p)) for c, p in parents.items() if p is not None]
    lengths = np.linalg.norm(live[:, [c for c, _ in bones]] - live[:, [p for _, p in bones]], axis=-1)
    assert lengths.max() < 0.7, lengths.max()  # none left on the wall behind the card, 1.9 m further
    held = 0
    for j in range(kinect2.JOINTS):  # an untracked joint stays where it was last tracked
        seen = live_states[:, j] != kinect2.NOT_TRACKED
        last = np.maximum.accumulate(np.where(seen, np.arange(len(seen)), -1))
        hold = ~seen & (last >= 0)
        np.testing.assert_array_equal(live[hold, j], live[last[hold], j])
        held += int(hold.sum())
    assert held > 0  # the card's hands and legs come and go


def test_rgbd_take_solves_through_the_command_with_the_head_above_the_shoulders(rgbd, tmp_path):
    take, _ = rgbd
    out = tmp_path / "body.usda"
    r = CliRunner().invoke(cli, ["solve", str(take), "-o", str(out)])
    assert r.exit_code == 0, r.output
    import formats

    m = formats.read(out)
    _, w = m.world()
    sk = m.skeleton
    assert np.all(w[:, sk.index("Head"), 1] > w[:, sk.index("ShoulderLeft"), 1])
    body = m.groups["body"]
    assert (m.confidence[:, body] == 0).any() and (m.confidence[:, body] == 1).any()  # what is seen, and not


def test_webcam_body_follows_the_video(webcam):
    take, track = webcam
    assert_a_human_upper_body(track)
    assert rawtake.read_take(take).manifest["performer"] == {"height_m": 1.62}
    r = CliRunner().invoke(cli, ["solve", str(take), "-o", str(take.parent / "w.bvh"), "--body", "webcam",
                                 "--height", "1.6"])
    assert r.exit_code == 0, r.output
    import cv2

    from devices.sim.video import head_motion
    from mocap_cli.solve import pose

    still = cv2.resize(cv2.imread(str(simulate.data_path(simulate.FACE_IMAGE))), (640, 480))
    lm = pose._estimate([cv2.imencode(".jpg", still)[1].tobytes()], None, None).image[0]  # the still's own
    p0 = np.array([(lm[11, 0] + lm[12, 0]) / 2 * 640, (lm[11, 1] + lm[12, 1]) / 2 * 480, 1.0])
    cam = track.meta["camera_positions"]
    mid = (cam[:, NAMES.index("ShoulderLeft")] + cam[:, NAMES.index("ShoulderRight")]) / 2
    truth = head_motion(len(mid), 30.0, (640, 480)) @ p0  # where the video puts the still's shoulders
    assert np.corrcoef(mid[:, 0], -(truth[:, 0] - 320))[0, 1] > 0.9  # camera X is to the image's left
    # the body stands where the video shows it: its shoulders, projected through the assumed lens,
    # land on the video's shoulders (the depth of one camera is approximate; where it projects is not)
    f = 320 / np.tan(np.radians(track.meta["fov_deg"]) / 2)
    seen = np.stack([320 - f * mid[:, 0] / mid[:, 2], 240 - f * mid[:, 1] / mid[:, 2]], axis=-1)
    # along y, a 19 px nod: MediaPipe's own shoulders follow it at 0.86-0.95 (one run over the
    # same frames encoded at JPEG quality 80 to 100, or tracked in one process or in chunks)
    for axis, least in ((0, 0.9), (1, 0.8)):
        assert np.corrcoef(seen[:, axis], truth[:, axis])[0, 1] > least, axis
    assert np.median(np.linalg.norm(seen - truth[:, :2], axis=-1)) < 25  # pixels of a 640 x 480 frame (MediaPipe lags)


def test_without_the_pose_extra_the_take_says_which_to_install(rgbd, monkeypatch):
    take, _ = rgbd
    monkeypatch.setitem(sys.modules, "mediapipe", None)
    with pytest.raises(InputError, match=r"pose extra: pip install 'mocap-cli\[pose\]'"):
        solve_take(take, body="kinect")
    with pytest.raises(InputError, match="pose extra"):  # auto: nothing else in this take to solve
        solve_take(take)
    with pytest.raises(InputError, match="--body webcam: the take has no webcam stream"):
        solve_take(take, body="webcam")


def test_without_the_pose_extra_the_rest_of_a_take_still_solves(webcam, monkeypatch):
    take, _ = webcam
    monkeypatch.setitem(sys.modules, "mediapipe", None)
    m = solve_take(take)  # the webcam's face (the face extra) without a body
    assert any("no body" in w and "pose extra" in w for w in m.meta["warnings"])
    assert m.confidence[:, m.groups["face"]].any() and not m.confidence[:, m.groups["body"]].any()


def test_registration_puts_a_depth_pixel_where_the_colour_camera_sees_its_point():
    # focal lengths unequal in x and y, centres off the middle: a lens read with x and y mixed up fails
    ir = kinect_camera.IrParams(367.9, 360.2, 259.3, 205.1)
    color = kinect_camera.pinhole_color(ir, 1062.7, 1093.1, 970.2, 531.6, baseline_mm=52.0)
    reg = kinect_camera.Registration(ir, color)
    rng = np.random.default_rng(1)
    for _ in range(20):
        p = np.array([rng.uniform(-800, 800), rng.uniform(-600, 600), rng.uniform(600, 4500)])  # mm, image axes
        x, y = ir.fx * p[0] / p[2] + ir.cx, ir.fy * p[1] / p[2] + ir.cy  # the depth camera's pixel
        x, y = round(x), round(y)
        i = int(y) * 512 + int(x)
        u, v = reg.color_positions(np.array([p[2]]), np.array([i]))
        exact = np.array([(x - ir.cx) / ir.fx * p[2], (y - ir.cy) / ir.fy * p[2], p[2]])  # the pixel's own ray
        # the colour camera, 52 mm along the depth image's x, sees that point at:
        want = (color.fx * (exact[0] + 52.0) / exact[2] + color.cx, color.fy * exact[1] / exact[2] + color.cy)
        assert abs(u[0] - want[0]) < 1e-6 and abs(v[0] - want[1]) < 1e-6
        point = reg.points(np.array([p[2]]), np.array([i]))[0]
        np.testing.assert_allclose(point, [-exact[0] / 1000, -exact[1] / 1000, exact[2] / 1000])  # SDK axes


def test_distortion_moves_pixels_as_brown_s_model_says():
    ir = kinect_camera.IrParams(365.5, 365.5, 255.5, 211.5, k1=0.09, k2=-0.27, k3=0.09, p1=0.001, p2=-0.002)
    x, y = kinect_camera.distort(ir, np.array([255.5, 500.0]), np.array([211.5, 400.0]))
    assert x[0] == 255.5 and y[0] == 211.5  # the centre stays
    dx, dy = (500.0 - 255.5) / 365.5, (400.0 - 211.5) / 365.5
    r2 = dx * dx + dy * dy
    radial = 1 + 0.09 * r2 - 0.27 * r2 ** 2 + 0.09 * r2 ** 3
    assert x[1] == pytest.approx((dx * radial + 2 * 0.001 * dx * dy - 0.002 * (r2 + 2 * dx * dx)) * 365.5 + 255.5)
    assert y[1] == pytest.approx((dy * radial + 0.001 * (r2 + 2 * dy * dy) + 2 * -0.002 * dx * dy) * 365.5 + 211.5)


def test_floor_is_fitted_to_points_under_the_feet_and_walls_are_not_floors():
    rng = np.random.default_rng(0)
    floor = np.column_stack([rng.uniform(-1, 1, 800), np.full(800, -0.8), rng.uniform(1, 3, 800)])
    floor += rng.normal(0, 0.004, floor.shape)
    wall = np.column_stack([rng.uniform(-1, 1, 600), rng.uniform(-0.8, 1, 600), np.full(600, 3.5)])
    plane = body_video.fit_floor(np.concatenate([floor, wall]), np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(plane[:3], [0, 1, 0], atol=0.02)
    assert plane[3] == pytest.approx(0.8, abs=0.01)  # the camera's height above the floor
    assert body_video.fit_floor(wall, np.array([0.0, 1.0, 0.0])) is None


def test_the_lens_is_read_by_its_field_names():
    """pylibfreenect2 hands the parameters as attributes: each lands in its own field."""
    from types import SimpleNamespace

    names = ("fx", "fy", "cx", "cy", "k1", "k2", "k3", "p1", "p2")
    ir = kinect_camera.ir_from(SimpleNamespace(**{n: float(i + 1) for i, n in enumerate(names)}))
    assert [getattr(ir, n) for n in names] == [float(i + 1) for i in range(len(names))]
    color = kinect_camera.pinhole_color(ir, 1062.7, 1093.1, 970.2, 531.6)
    back = kinect_camera.color_from(kinect_camera.to_dict(color))
    assert (back.fx, back.fy, back.cx, back.cy) == (1062.7, 1093.1, 970.2, 531.6)


def test_a_landmark_takes_the_depth_of_the_nearest_surface_under_it():
    """A thin bar 1.5 m away before a wall at 3.5 m, a landmark on the bar (an arm seen
    against the room): most depth pixels around it show the wall, yet the landmark lands on
    the bar, the front surface of its pixels. (The bar runs along x, the cameras' baseline:
    the wall seen beside it does not slide behind it in the colour image.)"""
    from devices import kinect_camera as cam
    from mocap_cli.solve.pose import Lifter

    ir = cam.IrParams(367.9, 360.2, 259.3, 205.1)
    color = cam.pinhole_color(ir, 1062.7, 1093.1, 970.2, 531.6)
    lift = Lifter({"ir": cam.to_dict(ir), "color": cam.to_dict(color)})
    depth = np.full(cam.DEPTH_SHAPE, 3500.0, np.float32)
    depth[210:214, :] = 1500.0  # four depth rows: the bar, under half the pixels around the landmark
    z = lift.reg.undistorted(depth)
    u, v = lift.reg.color_positions(np.array([1500.0, 1500.0]), np.array([211 * 512 + 256, 212 * 512 + 256]))
    image_xy = np.array([[u.mean() / 1920.0, v.mean() / 1080.0]])
    idx, _ = lift.near(z, u.mean(), v.mean(), 14)
    assert 0.2 < np.mean(z[idx] < 2000) < 0.5  # the bar is a minority of the landmark's pixels
    points, ok, _ = lift(image_xy, depth)
    assert ok[0] and abs(points[0, 2] - 1.5) < 0.02, points[0]


def test_the_lens_given_places_the_body_at_the_depth_it_implies(webcam):
    """The same video through a wider lens (``--fov``, kept in the take by ``record``): the
    body is nearer by the ratio of the focal lengths, and the track says which lens it used."""
    take, _ = webcam
    t = rawtake.read_take(take)
    stream = t.streams["webcam"]
    times, _ = stream_times(stream, 0.0)
    # both here: MediaPipe's tracking differs between worker chunks and one process, and which
    # runs depends on whether this process has run MediaPipe before
    assumed = body_video.webcam_track(stream, times, height=1.62)
    wide = body_video.webcam_track(stream, times, height=1.62, fov=lens.field_of_view("kinect-v2"))
    assert assumed.meta["fov_deg"] == lens.FOV_DEG and assumed.meta["fov_source"].startswith("assumed")
    assert wide.meta["fov_deg"] == 84.1 and wide.meta["fov_source"] == "given"
    z0 = np.median(assumed.meta["camera_positions"][:, NAMES.index("SpineShoulder"), 2])
    z1 = np.median(wide.meta["camera_positions"][:, NAMES.index("SpineShoulder"), 2])
    expected = np.tan(np.radians(lens.FOV_DEG) / 2) / np.tan(np.radians(84.1) / 2)
    assert z1 / z0 == pytest.approx(expected, rel=0.02)


def test_record_keeps_the_lens_and_solve_refuses_an_impossible_one(tmp_path_factory):
    take = record(tmp_path_factory, "lens", "--webcam", "0", "--fov", "kinect-v2")
    assert rawtake.read_take(take).manifest["devices"]["webcam"]["fov_deg"] == 84.1
    r = CliRunner().invoke(cli, ["solve", str(take), "-o", str(take.parent / "o.bvh"), "--fov", "190"])
    assert r.exit_code == 2 and "1 to 179 degrees" in r.output


@pytest.mark.parametrize("height", [1.5, 1.85])
def test_the_height_given_is_the_stature_written(webcam, tmp_path, height):
    """A portrait (no legs seen): what 'mocap info' measures of the written file is --height,
    and the arms keep the length the video shows."""
    import json

    take, _ = webcam
    out = tmp_path / f"w{height}.bvh"
    r = CliRunner().invoke(cli, ["solve", str(take), "-o", str(out), "--body", "webcam", "--height", str(height)])
    assert r.exit_code == 0, r.output
    info = json.loads(CliRunner().invoke(cli, ["info", str(out), "--json"]).output)
    assert abs(info["stature_m"] - height) < 0.03


def test_a_whole_body_seen_is_scaled_as_one_to_the_height():
    """Legs seen: every joint scaled about the lens, so the proportions the video shows stay."""
    from formats import skeletons

    sk = skeletons.kinect_v2(1.7)
    _, rest = sk.rest_world()
    cam = (rest[sk.indices(NAMES)] * np.array([-1.0, 1.0, -1.0]) + [0.0, -0.9, 3.0])[None].repeat(20, axis=0)
    state = np.full((20, 25), kinect2.TRACKED)
    scale, out = body_video.fit_stature(cam * 1.3, state, skeletons.performer(1.6), 1.6)
    assert out is not None and abs(skeletons.stature(body_video.kinect_solver.measured_skeleton(
        body_video.held(cam * 1.3 * scale, state), state, out)[0]) - 1.6) < 0.002
    measured = body_video.kinect_solver.measured_skeleton(body_video.held(cam * 1.3 * scale, state), state, out)[1]
    ratio = measured["ShoulderLeft-ElbowLeft"] / measured["HipLeft-KneeLeft"]  # the proportions the video shows
    truth = np.linalg.norm(rest[sk.index("ElbowLeft")] - rest[sk.index("ShoulderLeft")]) / \
        np.linalg.norm(rest[sk.index("KneeLeft")] - rest[sk.index("HipLeft")])
    assert ratio == pytest.approx(truth, rel=1e-6)


@pytest.mark.parametrize("face", [True, False])
def test_a_performer_made_h_tall_measures_h_to_the_top_of_its_head(face):
    """The performer table puts the top of the head at the height asked; with face landmarks
    (which end at the brows, 6 % lower) the stature still reaches it."""
    from formats import skeletons

    for height in (1.5, 1.75, 1.95):
        assert skeletons.stature(skeletons.performer(height, face=face)) == pytest.approx(height, abs=1e-3)


def test_the_depth_from_the_image_is_one_steady_trajectory():
    """Per-frame depths from a 2-D skeleton's size jump by its pixels' noise; a person walking
    towards the camera does not."""
    t = np.arange(0.0, 8.0, 1 / 30)
    truth = 3.0 - 0.25 * t + 0.1 * np.sin(t)  # walking in at 0.25 m/s, swaying
    noisy = truth + np.random.default_rng(4).normal(0.0, 0.05, len(t))
    noisy[100:110] = np.nan  # frames whose skeleton gave no depth
    out = body_video.steady_depth(noisy, t)
    assert np.sqrt(np.mean((out - truth) ** 2)) < 0.025  # under half the 5 cm noise
    assert np.abs(np.diff(out)).max() < 0.03  # no 86 cm jump in 33 ms
    assert np.isfinite(out).all()


def test_known_webcams_by_name_and_every_name_in_the_help():
    from mocap_cli.commands.common import LENS_NAMES

    assert lens.field_of_view("Logitech-C920") == pytest.approx(70.4, abs=0.05)  # 78 deg diagonal, 16:9
    assert lens.field_of_view("kinect-v2") == 84.1
    assert set(LENS_NAMES.split(", ")) == set(lens.LENSES)


def test_the_pose_models_of_the_help_are_the_solver_s():
    from mocap_cli.commands.common import POSE_MODELS
    from mocap_cli.solve import pose

    assert POSE_MODELS == pose.MODELS


def test_the_camera_s_2d_landmarks_are_kept_where_the_video_shows_them(webcam, tmp_path):
    """Group ``image``: MediaPipe's own landmarks, each on its pixel's ray: projected back
    through the lens they are MediaPipe's 2-D landmarks, on the video's known motion; what is
    out of the picture is untracked; the group survives a file and is drawn apart."""
    import cv2

    import formats
    from devices.sim.video import head_motion
    from formats import skeletons
    from mocap_cli import view
    from mocap_cli.solve import pose
    from mocap_cli.solve.timeline import merge

    take, _ = webcam
    stream = rawtake.read_take(take).streams["webcam"]
    times, _ = stream_times(stream, 0.0)
    own = pose._estimate(stream.payloads, None, None)  # MediaPipe here, in this process, as the solve below runs it
    body = body_video.webcam_track(stream, times, height=1.62)
    sk = skeletons.with_image(body.meta["skeleton"])
    motion = merge([body, body_video.image_track(body, sk)], times, sk)
    image = motion.groups["image"]
    assert [sk.names[j] for j in image] == [skeletons.IMAGE_ROOT, *skeletons.image_names()]
    m = np.asarray(body.meta["camera_to_world"])
    _, wp = motion.world()
    points = [sk.index(n) for n in skeletons.image_names()]
    cam = (wp[:, points] - m[:3, 3]) @ m[:3, :3]  # world to camera space (m is a rotation and a translation)
    f = 320 / np.tan(np.radians(body.meta["fov_deg"]) / 2)
    seen = np.stack([320 - f * cam[..., 0] / cam[..., 2], 240 - f * cam[..., 1] / cam[..., 2]], axis=-1)
    on = (motion.confidence[:, points] > 0) & own.found[:, None]
    assert on.mean() > 0.3
    error = np.linalg.norm(seen - own.image * np.array([640, 480]), axis=-1)
    assert error[on].max() < 1e-6  # pixels: each landmark is on its own pixel's ray
    L = {n: i for i, n in enumerate(pose.LANDMARKS)}
    shoulders = [L[n] for n in ("left_shoulder", "right_shoulder")]  # columns of seen: MediaPipe's order
    still = cv2.resize(cv2.imread(str(simulate.data_path(simulate.FACE_IMAGE))), (640, 480))
    lm = pose._estimate([cv2.imencode(".jpg", still)[1].tobytes()], None, None).image[0]
    p0 = np.array([(lm[11, 0] + lm[12, 0]) / 2 * 640, (lm[11, 1] + lm[12, 1]) / 2 * 480, 1.0])
    truth = head_motion(motion.frames, 30.0, (640, 480)) @ p0
    assert np.median(np.linalg.norm(seen[:, shoulders].mean(axis=1) - truth[:, :2], axis=-1)) < 12  # MediaPipe's lag
    assert np.mean(motion.confidence[:, [points[i] for i in shoulders]] == 1.0) > 0.95
    assert np.mean(motion.confidence[:, sk.index(f"Image{L['left_ankle']:02d}")] == 0.0) > 0.8  # out of the picture
    out = tmp_path / "w.usda"
    r = CliRunner().invoke(cli, ["solve", str(take), "-o", str(out), "--body", "webcam", "--face", "none"])
    assert r.exit_code == 0, r.output
    back = formats.read(out)
    assert len(back.groups["image"]) == 34 and back.confidence[:, back.groups["image"]].max() == 1.0
    page = view.page(back, "w")
    assert '"i"' in page and "the camera's 2-D landmarks" in page


def test_a_segment_s_seen_length_keeps_the_clip_s_length_in_each_frame_s_direction():
    """MediaPipe's metric scale wanders between frames (its lite model's by tens of percent): a
    segment whose landmarks come 0.8x-1.25x as far apart from frame to frame, pointing the same
    way, has one image-plane length; turned 60 degrees towards the camera, half of it; where
    either end is unseen, none."""
    F = 6
    world = np.zeros((F, 33, 3))
    wobble = np.array([1.0, 0.8, 1.25, 1.0, 1.1, 1.0])
    direction = np.tile([0.3, 0.0, 0.0], (F, 1))
    direction[3] = [0.3 * np.cos(np.radians(60)), 0.0, 0.3 * np.sin(np.radians(60))]
    world[:, 13] = world[:, 11] + direction * wobble[:, None]
    visible = np.ones((F, 33), dtype=bool)
    visible[5, 13] = False
    world[5, 13] = world[5, 11] + [2.0, 0.0, 0.0]  # what MediaPipe guesses of a landmark it does not see
    world[4, 13] = world[4, 11] + [2.0, 0.0, 0.0]
    visible[4, 13] = False
    got = body_video.seen_length(world, visible, 11, 13)
    np.testing.assert_allclose(got[[0, 1, 2]], 0.3, rtol=1e-9)
    assert got[3] == pytest.approx(0.15) and got[4] == got[5] == 0.0
