"""Kinect v2 body recordings of other recorders (NTU RGB+D, KinectReader, Kinectron) in,
engine-ready animation out. Every truth here comes from the recordings' own text,
read by the few lines of parsing below, or from geometry computed in the test."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

import formats
from devices import kinect2
from formats import bodies
from mocap_cli.cli import cli
from mocap_cli.solve.recording import solve_recording, solved
from tests.conftest import DATA, reference_bvh_positions

KINECT = DATA / "kinect"
NTU = KINECT / "ntu_S001C001P001R001A001.skeleton"
READER = sorted(KINECT.glob("kinectreader_*.csv"))
KINECTRON = KINECT / "kinectron_recorded_skeleton.json"
RECORDINGS = [NTU, *READER, KINECTRON]
NAMES = list(kinect2.JOINT_TYPES)


def ntu_text_frames(path):
    """[(body id, (25, 12) values)] per frame, straight from the text."""
    lines = path.read_text().split("\n")
    i, frames = 1, []
    for _ in range(int(lines[0])):
        n = int(lines[i])
        i += 1
        frame = []
        for _ in range(n):
            body = lines[i].split()[0]
            frame.append((body, np.array([[float(x) for x in lines[i + 2 + k].split()] for k in range(25)])))
            i += 27
        frames.append(frame)
    return frames


def kabsch(a, b):
    """Rotation and shift taking points ``a`` (N, 3) onto ``b`` by least squares."""
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1, 1, d]) @ u.T
    return r, cb - r @ ca


def test_ntu_reads_as_its_text_says():
    text = ntu_text_frames(NTU)
    rec = bodies.read(NTU)
    assert rec.meta["recorder"] == "ntu" and rec.frames == len(text) == 103
    assert rec.ids == ["72057594037931101"]  # the 17-digit id kept exactly (beyond a float's 53 bits)
    np.testing.assert_array_equal(rec.times, np.arange(103) / 30.0)
    values = np.stack([f[0][1] for f in text])
    np.testing.assert_array_equal(rec.positions[:, 0], values[:, :, 0:3])
    np.testing.assert_array_equal(rec.states[:, 0], values[:, :, 11])
    np.testing.assert_array_equal(rec.orientations[:, 0], values[:, :, 7:11])  # w, x, y, z as written


def test_kinectreader_and_kinectron_read_as_their_text_says():
    for path in READER:
        rows = [ln.rstrip(",").split(",") for ln in path.read_text().splitlines() if ln.strip()]
        rec = bodies.read(path)
        ticks = np.array([int(r[0]) for r in rows])
        np.testing.assert_allclose(rec.times, (ticks - ticks[0]) / 1e7, atol=1e-12)
        v = np.array([[float(x) for x in r[1:]] for r in rows]).reshape(len(rows), 25, 4)
        np.testing.assert_array_equal(rec.positions[:, 0], v[..., :3])
        np.testing.assert_array_equal(rec.states[:, 0], v[..., 3])
    doc = json.loads(KINECTRON.read_text())
    rec = bodies.read(KINECTRON)
    stamps = sorted({d["record_timestamp"] for d in doc if d["tracked"]})
    np.testing.assert_allclose(rec.times, (np.array(stamps) - stamps[0]) / 1000.0)
    first = next(d for d in doc if d["record_timestamp"] == stamps[0])
    np.testing.assert_array_equal(rec.positions[0, 0], [[j["cameraX"], j["cameraY"], j["cameraZ"]] for j in first["joints"]])
    np.testing.assert_array_equal(rec.orientations[0, 0, 3], [first["joints"][3][k] for k in
                                                              ("orientationW", "orientationX", "orientationY", "orientationZ")])
    assert rec.ids == [first["trackingId"]]


def test_recordings_known_by_content_not_name(tmp_path):
    for src, recorder in ((NTU, "ntu"), (READER[0], "kinectreader"), (KINECTRON, "kinectron")):
        renamed = tmp_path / f"{recorder}.txt"
        shutil.copy(src, renamed)
        assert bodies.sniff(renamed) == recorder
    assert bodies.sniff(DATA / "bvh" / "assimp_01_01.bvh") is None
    assert bodies.sniff(DATA / "SOURCES.md") is None


def test_the_sdk_joint_orientation_is_the_bone_into_the_joint():
    """The convention the twist solve relies on, confirmed on the recordings: each joint's
    orientation has its Y axis along the bone from its parent to it; the leaves have none."""
    from formats import rotations as rot
    from formats import skeletons

    parent = skeletons.kinect_v2_parents()
    for path in (NTU, KINECTRON):
        rec = bodies.read(path)
        _, pos, _, orient, _ = rec.person(0)
        for j, name in enumerate(NAMES):
            q = orient[:, j]
            if name in ("Head", "HandTipLeft", "HandTipRight", "ThumbLeft", "ThumbRight", "FootLeft", "FootRight"):
                assert np.all(q == 0), name
                continue
            if parent[name] is None:
                continue
            y = rot.apply(rot.normalize(q), np.array([0.0, 1.0, 0.0]))
            bone = pos[:, j] - pos[:, NAMES.index(parent[name])]
            cos = np.sum(y * bone, axis=-1) / np.linalg.norm(bone, axis=-1)
            assert np.median(cos) > 0.999, (path.name, name, np.median(cos))


def two_people(tmp_path):
    """The NTU clip with a second person (the first moved 1 m along X, another id) in frames
    20-59 and no body at all in frames 60-62: an NTU file as the dataset writes mutual actions."""
    lines = NTU.read_text().split("\n")
    out, i = [lines[0]], 1
    for f in range(int(lines[0])):
        n = int(lines[i])
        body = lines[i + 1:i + 1 + 27 * n]
        i += 1 + 27 * n
        if 60 <= f <= 62:
            out.append("0")
            continue
        second = []
        if 20 <= f < 60:
            second = ["72057594037931999" + body[0][17:], body[1]]
            for row in body[2:27]:
                v = row.split()
                second.append(" ".join([f"{float(v[0]) + 1.0:.7g}", *v[1:]]))
        out += [str(n + (1 if second else 0)), *body, *second]
    path = tmp_path / "S001C001P001R001A050.skeleton"
    path.write_text("\n".join(out + lines[i:]))
    return path


def test_several_people_the_longest_by_default_and_person_n(tmp_path):
    path = two_people(tmp_path)
    runner = CliRunner()
    info = runner.invoke(cli, ["info", str(path)])
    assert info.exit_code == 0, info.output
    people = [ln for ln in info.output.splitlines() if ln.startswith("person:")]
    assert len(people) == 2
    assert "72057594037931101, 100 frames" in people[0] and "(solved by default)" in people[0]
    assert "72057594037931999, 40 frames" in people[1]
    facts = json.loads(runner.invoke(cli, ["info", str(path), "--json"]).output)
    assert [p["frames"] for p in facts["people"]] == [100, 40] and facts["missing_frames"] == 0
    first = solve_recording(path)
    second = solve_recording(path, person=1)
    assert "2 people" in " ".join(first.meta["warnings"])
    assert first.frames == 103 and abs(second.duration - 39 / 30) < 1e-9
    conf = first.confidence[:, first.skeleton.index("SpineBase")]
    assert np.all(conf[60:63] == 0) and np.all(conf[:60] > 0) and np.all(conf[63:] > 0)  # the frames nobody was seen
    base = first.skeleton.index("SpineBase")
    _, w1 = first.world()
    _, w2 = second.world()
    np.testing.assert_allclose(np.linalg.norm(w1[20:60, base] - w1[20, base], axis=-1),
                               np.linalg.norm(w2[:, base] - w2[0, base], axis=-1), atol=2e-3)  # the same motion
    bad = runner.invoke(cli, ["solve", str(path), "-o", str(tmp_path / "x.bvh"), "--person", "2"])
    assert bad.exit_code != 0 and "holds 2 people (0 to 1)" in bad.output and "Traceback" not in bad.output


def channel_jumps(path, limit=90.0) -> int:
    """Rotation channel steps over ``limit`` degrees between keys of a BVH file, from its text."""
    text = path.read_text()
    head, motion = text.split("MOTION", 1)
    channels = [c for m in re.finditer(r"CHANNELS\s+\d+((?:\s+[XYZ](?:position|rotation))+)", head)
                for c in m.group(1).split()]
    rows = np.array([[float(x) for x in ln.split()] for ln in motion.strip().splitlines()[2:]])
    rot_cols = [k for k, c in enumerate(channels) if c.endswith("rotation")]
    return int(np.sum(np.abs(np.diff(rows[:, rot_cols], axis=0)) > limit))


@pytest.mark.parametrize("path", RECORDINGS, ids=lambda p: p.name)
def test_real_recordings_solve_engine_ready(path, tmp_path):
    out = tmp_path / "out.bvh"
    r = CliRunner().invoke(cli, ["solve", str(path), "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert re.search(r"body: \d+\.\d % tracked", r.output)
    names = formats.read(out).skeleton.names  # a body recording holds no face: no landmark joints written
    assert {"Head", "HeadTop", "HandTipLeft"} <= set(names) and not any(n.startswith("Face") for n in names)
    assert channel_jumps(out) == 0  # no rotation channel jumps 90 degrees between keys
    names, world, _ = reference_bvh_positions(out)  # our own BVH read by the independent reader, in cm
    world = world / 100.0
    root, hips = world[:, names.index("Root")], world[:, names.index("SpineBase")]
    assert np.all(np.abs(root[:, 1]) < 1e-6)  # on the floor
    assert np.all(np.linalg.norm((root - hips)[:, [0, 2]], axis=-1) < 0.01)  # under the hips
    body = [names.index(n) for n in NAMES]
    assert np.linalg.norm(world[:, body] - hips[:, None], axis=-1).max() < 1.3
    spine = world[:, names.index("SpineShoulder")] - hips  # levelled (by the floor the body stands on): upright
    spine = np.median(spine / np.linalg.norm(spine, axis=-1, keepdims=True), axis=0)
    assert np.degrees(np.arccos(spine[1] / np.linalg.norm(spine))) < 8  # the cameras look down by 5-18 degrees
    feet = world[:, [names.index(n) for n in ("AnkleLeft", "AnkleRight", "FootLeft", "FootRight")], 1]
    assert abs(np.percentile(feet, 5)) < 0.03  # standing on the floor, y = 0
    info = CliRunner().invoke(cli, ["info", str(out), "--json"])
    assert 1.4 < json.loads(info.output)["stature_m"] < 2.0

    # the solved joints against the recording's tracked joints, after one rigid fit
    rec = bodies.read(path)
    times, cam, states, _, _ = rec.person(0)
    motion = formats.read(out)
    frames = np.clip(np.round((times - times[0]) * motion.fps).astype(int), 0, motion.frames - 1)
    exact = np.abs(motion.times[frames] - (times - times[0])) < 1e-3  # frames on the output grid
    tracked = (states == bodies.TRACKED) & exact[:, None]
    f, j = np.nonzero(tracked)
    solved_at = world[frames[f], np.array(body)[j]]
    r_, t_ = kabsch(cam[f, j], solved_at)
    err = np.linalg.norm(cam[f, j] @ r_.T + t_ - solved_at, axis=-1)
    assert np.median(err) < 0.03 and np.percentile(err, 95) < 0.08, (np.median(err), np.percentile(err, 95))


def test_untracked_joints_are_held_not_left_where_the_sensor_guessed(tmp_path):
    """The left arm lost for a second with the guesses a sensor makes (here 2 m away): held
    from its last tracked pose, easing towards the neutral pose (the arm hanging by the
    body, not the T-pose rest), then into its next tracked pose."""
    lines = NTU.read_text().split("\n")
    lost = [NAMES.index(n) for n in ("ElbowLeft", "WristLeft", "HandLeft", "HandTipLeft", "ThumbLeft")]
    i = 1
    for f in range(int(lines[0])):
        if 40 <= f < 70:
            for j in lost:
                v = lines[i + 3 + j].split()
                v[0], v[11] = f"{float(v[0]) + 2.0:.7g}", "0"
                lines[i + 3 + j] = " ".join(v)
        i += 1 + 27 * int(lines[i])
    path = tmp_path / "lost_arm.skeleton"
    path.write_text("\n".join(lines))
    motion = solved(path)
    clean = solved(NTU)
    sk = motion.skeleton
    _, wp = motion.world()
    base = sk.index("SpineBase")
    assert np.linalg.norm(wp[:, sk.indices(NAMES)] - wp[:, base:base + 1], axis=-1).max() < 1.3
    from formats import rotations as rot

    shoulder = sk.index("ShoulderLeft")
    last = clean.rotations[39, shoulder]
    off_last = np.degrees(rot.angle_between(motion.rotations[40:70, shoulder], last))
    from mocap_cli.solve.engine import neutral

    off_rest = np.degrees(rot.angle_between(motion.rotations[40:70, shoulder], neutral(sk)[shoulder]))
    assert off_last[0] < 5  # starts where it was last seen
    assert np.all(np.diff(off_last[:12]) >= -1e-6)  # then eases away from it, towards the neutral pose ...
    assert off_rest[14] < 1  # ... which it reaches in half a second
    wr, wp = motion.world()
    upper = wp[54, sk.index("ElbowLeft")] - wp[54, shoulder]
    spine = wp[54, sk.index("SpineShoulder")] - wp[54, sk.index("SpineBase")]
    hang = np.degrees(np.arccos(-upper @ spine / np.linalg.norm(upper) / np.linalg.norm(spine)))
    assert hang < 25, hang  # the lost arm hangs along the trunk
    assert np.degrees(rot.angle_between(motion.rotations[70, shoulder], clean.rotations[70, shoulder])) < 1
    steps = np.degrees(rot.angle_between(motion.rotations[1:, shoulder], motion.rotations[:-1, shoulder]))
    assert steps[38:72].max() < 15  # no jump in or out of the hold (the arm's own motion there: under 8 a frame)
    assert np.all(motion.confidence[40:70, shoulder] == 0)  # still said to be untracked


def test_a_poorly_tracked_recording_warns(tmp_path):
    lines = NTU.read_text().split("\n")
    i = 1
    for f in range(int(lines[0])):
        for j in range(25):
            if f % 5 < 3 and j != NAMES.index("SpineBase"):  # three frames in five untracked: 30 % tracked
                v = lines[i + 3 + j].split()
                v[11] = "0"
                lines[i + 3 + j] = " ".join(v)
        i += 1 + 27 * int(lines[i])
    path = tmp_path / "poor.skeleton"
    path.write_text("\n".join(lines))
    r = CliRunner().invoke(cli, ["solve", str(path), "-o", str(tmp_path / "poor.bvh")])
    assert r.exit_code == 0, r.output
    assert re.search(r"warning: the body is tracked in \d+\.\d % of its samples", r.output)
    good = CliRunner().invoke(cli, ["solve", str(NTU), "-o", str(tmp_path / "good.bvh")])
    assert "warning: the body" not in good.output


def test_left_right_labels_swapped_by_a_turn_are_repaired(tmp_path):
    """When a performer turns their back the SDK swaps every left and right label; the
    solve puts them back, so the take is the one recorded without the swap."""
    lines = NTU.read_text().split("\n")
    mirror = [NAMES.index(n.replace("Left", "#").replace("Right", "Left").replace("#", "Right")) for n in NAMES]
    i = 1
    for f in range(int(lines[0])):
        if f >= 50:
            rows = lines[i + 3:i + 28]
            lines[i + 3:i + 28] = [rows[m] for m in mirror]
        i += 1 + 27 * int(lines[i])
    path = tmp_path / "swapped.skeleton"
    path.write_text("\n".join(lines))
    _, a = solved(path).world()
    _, b = solved(NTU).world()
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_limits_and_solve_limits_agree(tmp_path):
    runner = CliRunner()
    # without the feet step, which comes after --limits in a solve (and would after 'mocap limits')
    assert runner.invoke(cli, ["solve", str(NTU), "--no-feet", "-o", str(tmp_path / "a.anim")]).exit_code == 0
    assert runner.invoke(cli, ["limits", str(tmp_path / "a.anim"), "-o", str(tmp_path / "b.anim")]).exit_code == 0
    r = runner.invoke(cli, ["solve", str(NTU), "--no-feet", "--limits", "-o", str(tmp_path / "c.anim")])
    assert r.exit_code == 0, r.output
    _, b = formats.read(tmp_path / "b.anim").world()
    _, c = formats.read(tmp_path / "c.anim").world()
    assert np.abs(b - c).max() < 2e-3  # the .anim text's rounding, nothing more


def test_batch_solves_a_folder_of_recordings(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for p in RECORDINGS:
        shutil.copy(p, src / p.name)
    (src / "notes.txt").write_text("not a recording\n")
    r = CliRunner().invoke(cli, ["batch", str(src), "-o", str(tmp_path / "out"), "--format", "bvh", "--jobs", "1"])
    assert r.exit_code == 0, r.output
    outs = sorted(p.name for p in (tmp_path / "out").glob("*.bvh"))
    assert outs == sorted(p.with_suffix(".bvh").name for p in RECORDINGS)
    assert CliRunner().invoke(cli, ["solve", str(NTU), "-o", str(tmp_path / "direct.bvh")]).exit_code == 0
    direct, batched = (formats.read(p) for p in (tmp_path / "direct.bvh",
                                                 tmp_path / "out" / NTU.with_suffix(".bvh").name))
    assert direct.skeleton.names == batched.skeleton.names
    assert np.abs(direct.world()[1] - batched.world()[1]).max() < 1e-6  # the same solve as 'mocap solve', feet too
    assert CliRunner().invoke(cli, ["solve", str(NTU), "--no-feet", "-o", str(tmp_path / "as.bvh")]).exit_code == 0
    assert np.abs(formats.read(tmp_path / "as.bvh").world()[1] - batched.world()[1]).max() > 1e-3  # feet locked


@pytest.mark.parametrize("option", [["--height", "1.7"], ["--pose-rate", "10"]])
def test_take_options_on_a_recording_are_refused(tmp_path, option):
    r = CliRunner().invoke(cli, ["solve", str(NTU), "-o", str(tmp_path / "x.bvh"), *option])
    assert r.exit_code == 2 and f"{option[0]}: for take folders" in r.output
    assert not (tmp_path / "x.bvh").exists()


@pytest.mark.parametrize("damage,expected", [
    (lambda t: t.replace("\n1\n72057594037931101", "\n7\n72057594037931101", 1), "expected a body count from 0 to 6"),
    (lambda t: "\n".join(t.split("\n")[:500]), "ends inside frame"),
    (lambda t: t.replace("\n25\n", "\n24\n", 1), "expected 25 joints"),
    (lambda t: t.replace(" -0.1239193 2\n", " -0.1239193 x\n", 1), "expected numbers on a joint line"),
])
def test_damaged_ntu_files_get_one_clear_line(tmp_path, damage, expected):
    path = tmp_path / "bad.skeleton"
    path.write_text(damage(NTU.read_text()))
    r = CliRunner().invoke(cli, ["solve", str(path), "-o", str(tmp_path / "bad.bvh")])
    assert r.exit_code != 0 and expected in r.output and "Traceback" not in r.output, r.output
    assert not (tmp_path / "bad.bvh").exists()


def solved_against_sdk(path):
    """A recording's solve at the recording's own frames, with what the SDK said of them:
    (skeleton, world rotations and positions (F, J, ...), tracking states (F, 25), the SDK's
    orientations turned into the solve's world (F, 25, 4; w first))."""
    from formats import rotations as rot

    rec = bodies.read(path)
    times, _, states, orient, _ = rec.person(0)
    motion = solve_recording(path)
    frames = np.round((times - times[0]) * motion.fps).astype(int)
    keep = np.abs(motion.times[np.clip(frames, 0, motion.frames - 1)] - (times - times[0])) < 1e-3
    wr, wp = motion.world()
    turn = rot.from_matrix(np.array(motion.meta["solve"]["body"]["camera_to_world"])[:3, :3])
    sdk = rot.mul(turn, rot.normalize(np.where(np.linalg.norm(orient, axis=-1, keepdims=True) > 0, orient, 1.0)))
    return motion.skeleton, wr[frames[keep]], wp[frames[keep]], states[keep], sdk[keep]


def roll_about(bone, ours, theirs):
    """Signed angle (degrees) from ``ours`` to ``theirs`` about the unit ``bone`` (all (F, 3))."""
    ours, theirs = (v - np.sum(v * bone, -1, keepdims=True) * bone for v in (ours, theirs))
    return np.degrees(np.arctan2(np.sum(np.cross(ours, theirs) * bone, -1), np.sum(ours * theirs, -1)))


@pytest.mark.parametrize("drop", [0.0, 0.08])
def test_the_hips_sit_where_the_sensor_put_them_under_spinebase(drop):
    """Hips level with SpineBase (MediaPipe's: SpineBase is their midpoint) or 8 cm below it:
    the solved skeleton's hips land on the measured ones, not where the rest's 5 cm drop
    would put them, and the legs below them follow; a hip the sensor only guessed (inferred,
    20 cm off, in most frames) is not measured."""
    from formats import skeletons
    from formats.motion import Motion
    from mocap_cli.simulate import reference_kinect_arrays
    from mocap_cli.solve import kinect as ks

    world, _, _ = reference_kinect_arrays()
    world = world[:60].copy()
    base, spine_mid = NAMES.index("SpineBase"), NAMES.index("SpineMid")
    up = world[:, spine_mid] - world[:, base]
    up /= np.linalg.norm(up, axis=-1, keepdims=True)
    legs = {side: [NAMES.index(f"{n}{side}") for n in ("Hip", "Knee", "Ankle", "Foot")] for side in ("Left", "Right")}
    for side, chain in legs.items():  # each hip moved along the spine to ``drop`` below SpineBase, its leg with it
        hip = world[:, chain[0]] - world[:, base]
        shift = -(np.sum(hip * up, -1, keepdims=True) + drop) * up
        world[:, chain] += shift[:, None]
    state = np.full(world.shape[:2], bodies.TRACKED)
    guessed = np.arange(len(world)) < 35  # most frames' left hip only inferred, and guessed 20 cm off
    state[guessed, legs["Left"][0]] = bodies.INFERRED
    world[guessed, legs["Left"][0], 0] += 0.2
    sk, _ = ks.measured_skeleton(world, state, skeletons.performer(face=False))
    rots = ks.body_rotations(sk, world)
    trans = np.broadcast_to(sk.offsets, (len(world), len(sk), 3)).copy()
    trans[:, sk.index("SpineBase")] = world[:, base] - sk.offsets[sk.parents[sk.index("SpineBase")]]
    _, wp = Motion(sk, np.arange(len(world)) / 30.0, rots, trans, None).world()
    for side, chain in legs.items():
        for j in chain[:3]:
            err = np.linalg.norm(wp[~guessed, sk.index(NAMES[j])] - world[~guessed, j], axis=-1)
            assert np.median(err) < 0.005, (drop, NAMES[j], np.median(err))


def test_a_limb_never_tracked_takes_its_other_side_s_measured_bones():
    """The left arm only inferred (MediaPipe's guess of a hidden arm, foreshortened to 70 %)
    in every frame, the right one tracked (15 % longer than the performer's): the skeleton's
    left upper arm and forearm are as long as the right's measured ones (a Human3.6M photo's hidden arm was 4 cm too long);
    a right forearm measured at a fifth or twice its length is not copied, nor to a left wrist
    tracked now and then (never with its elbow); with neither side tracked, the performer's
    proportions stay."""
    from formats import skeletons
    from mocap_cli.simulate import reference_kinect_arrays
    from mocap_cli.solve import kinect as ks

    world, _, _ = reference_kinect_arrays()
    world = world[:30].copy()
    shoulder, elbow, wrist = (NAMES.index(f"{n}Left") for n in ("Shoulder", "Elbow", "Wrist"))
    world[:, [elbow, wrist]] = world[:, [shoulder]] + 0.7 * (world[:, [elbow, wrist]] - world[:, [shoulder]])
    arm = [NAMES.index(f"{n}Right") for n in ("Elbow", "Wrist", "Hand", "HandTip", "Thumb")]
    shoulder_r = NAMES.index("ShoulderRight")  # the right arm 15 % longer than the performer's
    world[:, arm] = world[:, [shoulder_r]] + 1.15 * (world[:, arm] - world[:, [shoulder_r]])
    state = np.full(world.shape[:2], bodies.TRACKED)
    state[:, [elbow, wrist]] = bodies.INFERRED
    base = skeletons.performer(face=False)
    sk, lengths = ks.measured_skeleton(world, state, base)

    def bone(s, a, b):
        _, rest = s.rest_world()
        return np.linalg.norm(rest[s.index(b)] - rest[s.index(a)])

    for a, b in (("Shoulder", "Elbow"), ("Elbow", "Wrist")):
        right = lengths[f"{a}Right-{b}Right"]
        assert f"{a}Left-{b}Left" not in lengths and abs(right / bone(base, f"{a}Right", f"{b}Right") - 1.15) < 0.01
        assert abs(bone(sk, f"{a}Left", f"{b}Left") - right) < 1e-3, (a, b)
        assert abs(bone(sk, f"{a}Right", f"{b}Right") - right) < 1e-3
    elbow_r, wrist_r = NAMES.index("ElbowRight"), NAMES.index("WristRight")
    default = bone(base, "ElbowLeft", "WristLeft")
    for factor in (0.2, 2.0):  # the right forearm measured at a fifth or twice its length: bad, not copied
        odd = world.copy()
        odd[:, wrist_r] = odd[:, elbow_r] + factor * (odd[:, wrist_r] - odd[:, elbow_r])
        sk, _ = ks.measured_skeleton(odd, state, base)
        assert abs(bone(sk, "ElbowLeft", "WristLeft") - default) < 1e-9, factor
        assert abs(bone(sk, "ShoulderLeft", "ElbowLeft") - lengths["ShoulderRight-ElbowRight"]) < 1e-3
    seen = state.copy()  # the left wrist tracked now and then, never with its elbow: placed where seen, not copied
    seen[::3, wrist] = bodies.TRACKED
    assert abs(bone(ks.measured_skeleton(world, seen, base)[0], "ElbowLeft", "WristLeft") - default) < 1e-9
    state[:, [elbow_r, wrist_r]] = bodies.INFERRED
    sk, _ = ks.measured_skeleton(world, state, base)
    for side in ("Left", "Right"):
        assert abs(bone(sk, f"Elbow{side}", f"Wrist{side}") - bone(base, f"Elbow{side}", f"Wrist{side}")) < 1e-9


def test_a_joint_held_for_a_glitch_leaves_its_tracked_children_where_they_were_seen():
    """The wrist flips for a frame (a glitch, held) while the hand below it was seen: the
    hand (and every other child of the wrist) keeps its world rotation; a child that
    glitched too, or was untracked, is left as held."""
    from formats import rotations as rot
    from formats import skeletons
    from formats.motion import Motion
    from mocap_cli.solve import kinect as ks

    sk = skeletons.performer(face=False)
    F, rng = 5, np.random.default_rng(0)
    before = rot.normalize(rng.normal(size=(F, len(sk), 4)))
    after = before.copy()
    w, h = sk.index("WristLeft"), sk.index("HandLeft")
    after[2, w] = before[1, w]  # frame 2's flip held at frame 1's rotation
    glitch = np.zeros((F, len(sk)), dtype=bool)
    glitch[2, w] = True
    conf = np.ones((F, len(sk)))
    trans = np.broadcast_to(sk.offsets, (F, len(sk), 3)).copy()

    def world(r):
        return Motion(sk, np.arange(F) / 30.0, r, trans, None).world()[0]

    kept = ks.children_kept(sk, before, after, glitch, conf)
    children = np.flatnonzero(sk.parents == w)  # the hand, and the thumb's root on some rigs
    assert h in children
    np.testing.assert_allclose(np.abs(np.sum(world(kept)[2, children] * world(before)[2, children], -1)), 1.0,
                               atol=1e-12)
    np.testing.assert_array_equal(kept[2, w], before[1, w])  # the held wrist stays held
    np.testing.assert_array_equal(np.delete(kept, children, axis=1), np.delete(after, children, axis=1))
    for untrusted in ("glitch", "lost"):
        g, c = glitch.copy(), conf.copy()
        if untrusted == "glitch":
            g[2, h] = True
        else:
            c[2, h] = 0
        np.testing.assert_array_equal(ks.children_kept(sk, before, after, g, c)[2, h], after[2, h])


def test_the_neutral_pose_hangs_a_t_pose_s_arms_and_keeps_the_rest():
    """``engine.neutral``: the performer's T-pose upper arms turned down to 10 degrees from
    the body, every other joint at rest; a rest whose arms already hang is kept whole."""
    from formats import rotations as rot
    from formats import skeletons
    from formats.motion import Motion
    from mocap_cli.solve.engine import neutral

    sk = skeletons.performer(face=False)
    n = neutral(sk)
    pose = Motion(sk, np.zeros(1), n[None], sk.offsets[None].copy(), None)
    _, wp = pose.world()
    for side, out in (("Left", 1.0), ("Right", -1.0)):
        upper = wp[0, sk.index(f"Elbow{side}")] - wp[0, sk.index(f"Shoulder{side}")]
        down = np.degrees(np.arccos(-upper[1] / np.linalg.norm(upper)))
        assert abs(down - 10.0) < 1e-6 and np.sign(upper[0]) == out and abs(upper[2]) < 1e-9
    arms = [sk.index("ShoulderLeft"), sk.index("ShoulderRight")]
    others = [j for j in range(len(sk)) if j not in arms]
    np.testing.assert_allclose(n[others], sk.rest[others])
    hung = sk.replace(rest=n)
    np.testing.assert_allclose(neutral(hung), n, atol=1e-12)
    # a rig whose clavicle's rest is turned (its offsets turned back: the same rest pose) hangs
    # its arm the same way in the world
    from mocap_cli.solve.engine import hold_untracked

    c, s = sk.index("ClavicleLeft"), sk.index("ShoulderLeft")
    q = rot.about(np.array([1.0, 0.0, 0.0]), np.array(0.7))  # about the arm: it does not commute with the hang
    turned = sk.replace(rest=sk.rest.copy(), offsets=sk.offsets.copy())
    turned.rest[c] = rot.mul(sk.rest[c], q)
    turned.offsets[s] = rot.apply(rot.conjugate(q), sk.offsets[s])
    turned.rest[s] = rot.mul(rot.conjugate(q), sk.rest[s])
    _, rest_a = sk.rest_world()
    _, rest_b = turned.rest_world()
    np.testing.assert_allclose(rest_a, rest_b, atol=1e-12)
    _, wb = Motion(turned, np.zeros(1), neutral(turned)[None], turned.offsets[None].copy(), None).world()
    np.testing.assert_allclose(wb[0, sk.index("ElbowLeft")], wp[0, sk.index("ElbowLeft")], atol=1e-12)
    # an arm never seen is held in the neutral pose all along
    conf = np.ones((3, len(sk)), dtype=np.float32)
    conf[:, s] = 0
    lost = hold_untracked(Motion(sk, np.arange(3) / 30.0, np.broadcast_to(sk.rest, (3, len(sk), 4)).copy(),
                                 np.broadcast_to(sk.offsets, (3, len(sk), 3)).copy(), conf))
    np.testing.assert_allclose(np.abs(np.sum(lost.rotations[:, s] * n[s], -1)), 1.0, atol=1e-12)


def test_upper_arm_twist_agrees_with_the_sdk_orientations():
    """The SDK's own bone frames (the orientation of the elbow: Y along the upper arm, X its
    roll; mirrored on the right) against the upper arm's roll the solve finds from the elbow's
    hinge where the elbow is bent (the same within a few degrees: the convention confirmed),
    and the roll the solve takes from them where the arm is too straight to show a hinge."""
    from formats import rotations as rot

    checked = []
    for path in (NTU, KINECTRON):
        sk, wr, wp, states, sdk = solved_against_sdk(path)
        rest_rot, _ = sk.rest_world()
        for side, sign in (("Left", 1.0), ("Right", -1.0)):
            s, e, w = (sk.index(f"{n}{side}") for n in ("Shoulder", "Elbow", "Wrist"))
            upper = wp[:, e] - wp[:, s]
            upper /= np.linalg.norm(upper, axis=-1, keepdims=True)
            fore = wp[:, w] - wp[:, e]
            bend = np.degrees(np.arccos(np.clip(np.sum(upper * fore, -1) / np.linalg.norm(fore, axis=-1), -1, 1)))
            ours = rot.apply(wr[:, s], rot.apply(rot.conjugate(rest_rot[s]), np.array([0.0, 0.0, 1.0])))
            theirs = sign * rot.apply(sdk[:, NAMES.index(f"Elbow{side}")], np.array([1.0, 0.0, 0.0]))
            seen = states[:, NAMES.index(f"Elbow{side}")] == bodies.TRACKED
            roll = roll_about(upper, ours, theirs)
            bent, straight = seen & (bend > 30), seen & (bend < 15)  # the hinge's roll; the SDK's, taken
            assert bent.sum() > 20
            assert np.median(np.abs(roll[bent])) < 5, (path.name, side, np.median(np.abs(roll[bent])))
            assert np.all(np.abs(roll[straight]) < 1), (path.name, side)  # (Kinectron: resampled onto the grid)
            checked.append(int(straight.sum()))
    assert sum(checked) > 10  # straight arms seen in the recordings


def test_forearm_roll_agrees_with_the_sdk_wrist_frame():
    """The forearm's roll the solve finds from the thumb (or holds where the thumb is lost)
    against the SDK's own bone frame of the forearm (the wrist's orientation: Y along the
    forearm, Z the thumb's side, on both sides): a median within 25 degrees on each arm of
    both recordings. The SDK's roll jumps by over 45 degrees between frames in 8-24 % of
    frames, so it checks the solve rather than drives it."""
    from formats import rotations as rot

    for path in (NTU, KINECTRON):
        sk, wr, wp, states, sdk = solved_against_sdk(path)
        rest_rot, _ = sk.rest_world()
        for side in ("Left", "Right"):
            e, w = sk.index(f"Elbow{side}"), sk.index(f"Wrist{side}")
            fore = wp[:, w] - wp[:, e]
            fore /= np.linalg.norm(fore, axis=-1, keepdims=True)
            ours = rot.apply(wr[:, e], rot.apply(rot.conjugate(rest_rot[e]), np.array([0.0, 0.0, 1.0])))
            theirs = rot.apply(sdk[:, NAMES.index(f"Wrist{side}")], np.array([0.0, 0.0, 1.0]))
            seen = states[:, NAMES.index(f"Wrist{side}")] != bodies.NOT_TRACKED
            roll = np.abs(roll_about(fore, ours, theirs))[seen]
            print(path.name, side, f"{seen.sum()} frames, median {np.median(roll):.1f} deg")
            assert seen.sum() > 50 and np.median(roll) < 25, (path.name, side, np.median(roll))


def test_the_root_turns_with_the_hips(tmp_path):
    """The recording turned about the sensor's vertical through the performer, half a turn
    over the clip: the Root's heading follows the hips' (the root motion an engine plays)."""
    lines = NTU.read_text().split("\n")
    frames = int(lines[0])
    i, centre = 1, None
    for f in range(frames):
        rows = [lines[i + 3 + j].split() for j in range(25)]
        xyz = np.array([[float(v) for v in r[:3]] for r in rows])
        centre = xyz[0] if centre is None else centre
        a = np.pi * f / (frames - 1)
        turn = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        xyz = (xyz - centre) @ turn.T + centre
        for j, r in enumerate(rows):
            lines[i + 3 + j] = " ".join([*(f"{x:.7g}" for x in xyz[j]), *r[3:]])
        i += 1 + 27 * int(lines[i])
    path = tmp_path / "turning.skeleton"
    path.write_text("\n".join(lines))
    motion = solved(path)
    sk = motion.skeleton
    wr, wp = motion.world()
    hips = wp[:, sk.index("HipLeft")] - wp[:, sk.index("HipRight")]
    facing = np.cross(hips, [0.0, 1.0, 0.0])
    from formats import rotations as rot

    root = rot.apply(wr[:, sk.index("Root")], np.array([0.0, 0.0, 1.0]))
    off = np.degrees(np.abs(np.angle(np.exp(1j * (np.arctan2(facing[:, 0], facing[:, 2]) -
                                                   np.arctan2(root[:, 0], root[:, 2]))))))
    assert np.abs(rot.apply(wr[:, sk.index("Root")], np.array([0.0, 1.0, 0.0]))[:, 1] - 1).max() < 1e-9  # yaw only
    assert np.median(off) < 10 and off.max() < 30, (np.median(off), off.max())
