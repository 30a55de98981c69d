"""Several Kinects fused into one body (``mocap solve REC1 REC2 ...``), against the truth of
virtual Kinects around real optical mocap (``tests/kinect_room.py``): every measure from the
written BVH through the tests' own BVH reader, after one rigid fit over the clip."""

from __future__ import annotations

import re

import numpy as np
import pytest
from click.testing import CliRunner

from mocap_cli.cli import cli
from mocap_cli.solve import fusion
from tests.conftest import DATA, reference_bvh_positions
from tests.kinect_room import NAMES, ROOM, VirtualKinect, at, room_recordings, seen
from tests.test_recordings import kabsch

TAKES = {"cmu_01_01": (DATA / "bvh" / "assimp_01_01.bvh", None),  # 23 s: jumps and turns, 120 fps
         "bandai_dance": (DATA / "bvh" / "bandai_dataset-1_dance-short_normal_001.bvh", 30.0),  # a dance, 30 fps
         "optitrack_turn": (DATA / "bvh" / "optitrack_turning_right_180.bvh", None)}  # 4.6 s: walks, turns back, 100 fps
MIRROR = [NAMES.index(n.replace("Left", "#").replace("Right", "Left").replace("#", "Right")) for n in NAMES]
SIDED = [j for j, n in enumerate(NAMES) if n.endswith(("Left", "Right"))]


@pytest.fixture(scope="module", params=sorted(TAKES))
def room(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp(request.param)
    bvh, seconds = TAKES[request.param]
    paths, recs, truth = room_recordings(folder, bvh, seconds)
    return folder, paths, recs, truth


def solve(*args):
    r = CliRunner().invoke(cli, ["solve", *map(str, args)])
    assert r.exit_code == 0, r.output
    return r.output


def joints(path) -> np.ndarray:
    """The Kinect joints (F, 25, 3) of a written BVH, in metres, by the tests' own reader."""
    names, pos, _ = reference_bvh_positions(path)
    pos = pos[:, [names.index(n) for n in NAMES]]
    return pos * (0.01 if np.median(pos[..., 1]) > 10 else 1.0)


def error(got: np.ndarray, want: np.ndarray, mask: np.ndarray | None = None) -> tuple[float, int]:
    """(mean per joint distance after one rigid fit over the clip (m), frames whose sided joints
    sit nearer the truth's other side), over the frames of ``mask`` (default all)."""
    if mask is not None:
        got, want = got[mask], want[mask]
    r, t = kabsch(got.reshape(-1, 3), want.reshape(-1, 3))
    fit = got @ r.T + t
    own = np.linalg.norm(fit[:, SIDED] - want[:, SIDED], axis=-1).mean(axis=1)
    other = np.linalg.norm(fit[:, MIRROR][:, SIDED] - want[:, SIDED], axis=-1).mean(axis=1)
    return float(np.linalg.norm(fit - want, axis=-1).mean()), int(np.sum(other < own))


def fused_error(out, text: str, tt, tp, recs, ref: VirtualKinect) -> tuple[float, int]:
    """``error`` of a fused BVH (its first frame where ``solve --report`` says) over the frames
    some sensor saw."""
    start = float(re.search(r"first frame at ([-+0-9.]+) s", text).group(1))
    got = joints(out)
    take_t = ref.start + (start + np.arange(len(got)) / 30.0) / (1 + ref.drift_ppm * 1e-6)
    return error(got, at(tt, tp, take_t), seen(recs, take_t))


def test_fused_beats_every_sensor_alone_and_swaps_no_side(room):
    folder, paths, recs, (tt, tp) = room
    singles = []
    for k, path in enumerate(paths):
        out = folder / f"single{k}.bvh"
        solve(path, "-o", out, "--force")
        got = joints(out)
        take_t = ROOM[k].start + np.arange(len(got)) / 30.0 / (1 + ROOM[k].drift_ppm * 1e-6)
        singles.append(error(got, at(tt, tp, take_t), seen(recs, take_t)))
    out = folder / "fused.bvh"
    fused, swapped = fused_error(out, solve(*paths, "-o", out, "--force", "--report"), tt, tp, recs, ROOM[0])
    best = min(e for e, _ in singles)
    assert fused <= 0.7 * best, (fused, singles)
    assert fused <= 0.050, fused
    assert swapped == 0
    print("singles (error m, swapped frames):", [(round(e, 3), s) for e, s in singles], "fused", round(fused, 3))
    # the SDK swapped a sensor's sides while the performer's back was turned to it (what the fusion
    # mends; a sensor's own solve mends most of it by continuity, and holds what flips for a frame)
    assert any(r["swapped"].any() for r in recs)


def test_offsets_places_and_sides_found_from_the_motion(room):
    _, paths, recs, _ = room
    report = fusion.fuse([fusion.load(p) for p in paths]).report
    rot0, place0 = ROOM[0].camera()
    for k in (1, 2):
        s = report["sensors"][k]
        offset, _ = ROOM[k].offset_to(ROOM[0])
        assert abs(s["offset_s"] - offset) < 1 / 30.0, (k, s["offset_s"], offset)  # within one frame
        _, place = ROOM[k].camera()
        true = np.linalg.norm((place - place0)[[0, 2]])
        assert abs(np.linalg.norm(np.array(s["position_m"])[[0, 2]]) - true) < 0.1
        assert abs((s["yaw_deg"] - ROOM[k].angle_deg + 180) % 360 - 180) < 3.0
        assert s["residual_mm"] < 50
    for k, s in enumerate(report["sensors"]):  # every swapped frame repaired, no other
        assert abs(s["swapped_frames"] - int(recs[k]["swapped"].sum())) <= 0.01 * len(recs[k]["swapped"])


def test_a_clock_drift_is_found_and_none_is_made_up(tmp_path):
    sensors = (VirtualKinect(0.0, seed=1), VirtualKinect(120.0, start=1.3, drift_ppm=400.0, seed=2),
               VirtualKinect(-120.0, start=0.5, drift_ppm=0.0, seed=3))
    paths, _, _ = room_recordings(tmp_path, TAKES["bandai_dance"][0], None, sensors)  # 63 s
    report = fusion.fuse([fusion.load(p) for p in paths]).report
    drift = [s["drift_ppm"] for s in report["sensors"]]
    _, true = sensors[1].offset_to(sensors[0])
    assert abs(drift[1] - 1e6 * true) < 150 and drift[1] < -200, drift
    assert drift[2] == 0.0  # none made up where the windows' scatter hides any
    for k in (1, 2):
        assert abs(report["sensors"][k]["offset_s"] - sensors[k].offset_to(sensors[0])[0]) < 1 / 30.0


def test_take_folders_of_the_recorder_fuse(tmp_path):
    from tests.test_solve import kinect_device
    from mocap_cli.record import record

    takes, twins = [], []
    for k, distance in enumerate((3.0, 2.4)):
        spec, twin, _ = kinect_device(seed=k)
        twin.distance = distance
        twin.origin[2] = distance
        record(tmp_path / f"take{k}", [spec], duration=5.0)
        takes.append(tmp_path / f"take{k}")
        twins.append(twin)
    report = fusion.fuse([fusion.load(t) for t in takes]).report
    s = report["sensors"][1]
    assert abs(s["offset_s"]) < 0.1  # both twins play the clip from their first frame
    assert abs(np.linalg.norm(np.array(s["position_m"])[[0, 2]]) - 0.6) < 0.1 and abs(s["yaw_deg"]) < 3
    out = tmp_path / "fused.bvh"
    solve(*takes, "-o", out)
    assert len(joints(out)) > 100
    # the takes kept the SDK face stream: the fused head looks where the reference head looked
    from devices import kinect2
    from formats import rawtake
    from formats import rotations as rot
    from tests import truth as known

    stream = rawtake.read_take(takes[0]).streams["kinect-body"]
    head = known.kinect_truth(stream, twins[0], orientations=True)[:, kinect2.JOINT_TYPES.index("Head")]
    motion = fusion.solve_fused(takes)
    wr, _ = motion.world([motion.skeleton.index("Head")])
    n = min(len(wr), len(head))
    forward = np.array([0.0, 0.0, 1.0])
    cos = np.sum(rot.apply(wr[:n, 0], forward) * rot.apply(head[:n], forward), axis=-1)
    look = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    assert motion.confidence[:, motion.skeleton.index("Head")].mean() > 0.8
    print(f"fused head looks {np.median(look):.1f} deg (median) from the reference head")
    assert np.median(look) < 5, np.median(look)


def test_sources_that_cannot_be_fused_say_so_in_one_line(tmp_path, room):
    _, paths, _, _ = room
    runner = CliRunner()
    out = tmp_path / "out.bvh"
    bvh = TAKES["cmu_01_01"][0]
    cases = [([paths[0], bvh], "neither a take folder nor a Kinect body recording"),
             ([paths[0], paths[1], "--height", "1.7"], "--height: for one take"),
             ([paths[0], paths[1], "--pose-rate", "10"], "--pose-rate: for one take"),
             ([paths[0], "--report"], "--report: for several sources")]
    short = tmp_path / "short.csv"
    lines = paths[1].read_bytes().split(b"\r\n")
    short.write_bytes(b"\r\n".join(lines[:60]) + b"\r\n")  # 2 s: less than the overlap a lag needs
    cases.append(([paths[0], short], "cannot be fused"))
    before = [p.read_bytes() for p in paths[:2]]
    for args, says in cases:
        r = runner.invoke(cli, ["solve", *map(str, args), "-o", str(out)])
        assert r.exit_code == 2, r.output
        assert says in r.output and r.output.strip().count("\n") == 0, r.output
        assert not out.exists()
    assert [p.read_bytes() for p in paths[:2]] == before


def test_the_first_sensor_may_stand_behind_the_performer(tmp_path):
    """Where the body faces comes from its feet and knees, not from the first sensor's labels:
    the reference starts with the performer's back to it."""
    sensors = (VirtualKinect(180.0, seed=4), VirtualKinect(60.0, distance=2.8, start=0.4, seed=5),
               VirtualKinect(-60.0, distance=3.2, start=0.8, seed=6))
    paths, recs, (tt, tp) = room_recordings(tmp_path, TAKES["cmu_01_01"][0], None, sensors)
    assert recs[0]["swapped"][:30].all()  # the SDK has the sides of the first frames swapped
    out = tmp_path / "fused.bvh"
    fused, swapped = fused_error(out, solve(*paths, "-o", out, "--report"), tt, tp, recs, sensors[0])
    assert swapped == 0 and fused <= 0.050, (fused, swapped)


def test_the_face_of_the_sensor_whose_head_weighs_most_is_taken_in_the_reference_space():
    """Two sensors' face streams: per frame the face of the one whose Head weighs more (that
    saw it at its nearest frame), turned from its camera space into the reference's."""
    from formats import rotations as rot
    from mocap_cli.solve import calibrate, sync

    F = 6
    times = np.arange(F) / 30.0
    yaw = rot.about(np.array([0.0, 1.0, 0.0]), np.full(F, np.radians(30.0)))  # w x y z
    nod = rot.about(np.array([1.0, 0.0, 0.0]), np.full(F, np.radians(-20.0)))
    faces = [yaw[:, [1, 2, 3, 0]], nod[:, [1, 2, 3, 0]]]
    faces[1][1] = 0  # the second sensor lost the face in frame 1
    sensors = [fusion.Sensor(f"s{k}", times, np.zeros((F, 25, 3)), np.full((F, 25), 2), np.zeros((F, 4)), {},
                             faces[k]) for k in range(2)]
    quarter = rot.to_matrix(rot.about(np.array([0.0, 1.0, 0.0]), np.array(np.pi / 2)))  # the second stands aside
    poses = [calibrate.Pose(np.eye(3), np.zeros(3), 0.0, 0), calibrate.Pose(quarter, np.zeros(3), 0.0, 0)]
    timings = [sync.Timing(0.0, 0.0, 1.0), sync.Timing(0.0, 0.0, 1.0)]
    w = np.ones((2, F, 25))
    w[1, 3:, NAMES.index("Head")] = 0.1  # its head weighs less from frame 3 on
    w[1, :3, NAMES.index("Head")] = 2.0
    out = fusion.fused_faces(sensors, timings, poses, times, w, 30.0)
    second = rot.mul(rot.from_matrix(quarter), nod)[:, [1, 2, 3, 0]]
    np.testing.assert_allclose(out[[0, 2]], second[[0, 2]], atol=1e-9)
    np.testing.assert_allclose(out[[1, 3, 4, 5]], faces[0][[1, 3, 4, 5]], atol=1e-9)
    assert fusion.fused_faces([fusion.Sensor("r", times, sensors[0].positions, sensors[0].states,
                                             sensors[0].floor)], timings[:1], poses[:1], times, w[:1], 30.0) is None


def test_weights_follow_state_depth_and_view():
    """One joint seen by sensors in front of and behind the performer, near and far, tracked and
    inferred: the weights the fusion documents."""
    pos = np.zeros((4, 1, 25, 3))
    centres = np.array([[0, 1, 2.0], [0, 1, -2.0], [0, 1, 4.0], [0, 1, 2.0]])  # front, behind, front far, front
    states = np.full((4, 1, 25), 2)
    states[3] = 1
    w = fusion.weights(pos, states, centres, np.array([[0.0, 0.0, 1.0]]), np.array([0.0, 1.0, 0.0]))[:, 0, 0]
    assert w[0] == pytest.approx(1.0) and w[1] == pytest.approx(0.1)  # in front beats behind
    assert w[2] == pytest.approx(((2.5 / np.hypot(4.0, 1.0)) ** 2) ** 2)  # 4.1 m away: (2.5 / 4.1)^4
    assert w[3] == pytest.approx(0.05 * w[0])


def test_a_sensor_far_from_the_others_is_outvoted():
    rng = np.random.default_rng(0)
    truth = rng.normal(0, 0.3, (10, 25, 3))
    pos = np.stack([truth, truth + 0.005, truth - 0.005])
    pos[2, :, 7] += [0.0, 0.3, 0.0]  # one sensor's hand 30 cm off, as tracked
    fused, w = fusion.fuse_positions(pos, np.ones((3, 10, 25)))
    assert np.abs(fused - truth).max() < 0.02
    assert np.all(w[2, :, 7] < 0.1)


def test_a_timing_maps_both_ways_and_a_fit_never_mirrors():
    from mocap_cli.solve.calibrate import kabsch
    from mocap_cli.solve.sync import Timing

    t = Timing(0.5, 4e-4, 1.0)
    x = np.linspace(0, 60, 7)
    np.testing.assert_allclose(t.to_reference(x), 0.5 + x * (1 + 4e-4))
    np.testing.assert_allclose(t.from_reference(t.to_reference(x)), x)
    pts = np.random.default_rng(1).normal(size=(20, 3))
    r, _ = kabsch(pts * [-1, 1, 1], pts, np.ones(20))  # the best fit of a mirror image is a reflection
    assert np.linalg.det(r) == pytest.approx(1.0)
