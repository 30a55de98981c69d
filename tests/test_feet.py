"""Feet on the floor: real walks with damage we add and know, held to the undamaged take.
Every measure here comes from the written BVH files through the test's own reader
(``reference_bvh_positions``), with the test's own idea of a standing foot."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

import formats
from formats import rotations as rot
from mocap_cli.cli import cli
from tests.conftest import DATA, reference_bvh_positions

WALK = DATA / "bvh" / "pymo_AV_8Walk.bvh"  # 120 fps, 8.9 s of walking
JUMPS = DATA / "bvh" / "assimp_01_01.bvh"  # CMU 01_01: forward jumps and turns, 23 s
BANDAI_WALK = DATA / "bvh" / "bandai_dataset-1_walk_normal_001.bvh"  # Bandai-Namco: a walk, 30 fps
BANDAI_DANCE = DATA / "bvh" / "bandai_dataset-1_dance-short_normal_001.bvh"  # a dance, 1,901 frames at 30 fps
NTU = DATA / "kinect" / "ntu_S001C001P001R001A001.skeleton"
LEGS = {"Left": ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"),
        "Right": ("RightUpLeg", "RightLeg", "RightFoot", "RightToeBase")}
BANDAI_LEGS = {"Left": ("UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L"),
               "Right": ("UpperLeg_R", "LowerLeg_R", "Foot_R", "Toes_R")}
UPPER = {"cmu": (("LeftHand", "RightHand"), ("Hips", "LeftUpLeg", "RightUpLeg", "Head")),
         "bandai": (("Hand_L", "Hand_R"), ("Hips", "UpperLeg_L", "UpperLeg_R", "Head"))}
OPTI_WALK = DATA / "bvh" / "optitrack_slow_walk.bvh"  # OptiTrack Motive export: a slow walk, 100 fps
OPTI_RUN = DATA / "bvh" / "optitrack_run.bvh"  # OptiTrack: a run (both feet off the floor at times), 100 fps
TAKES = {WALK: "cmu", JUMPS: "cmu", BANDAI_WALK: "bandai", BANDAI_DANCE: "bandai", OPTI_WALK: "cmu",
         OPTI_RUN: "cmu"}  # the rig's names (Motive's MotionBuilder names are CMU's)


def world_m(path):
    """Joint names, world positions in metres and the rate of a BVH file."""
    names, world, _ = reference_bvh_positions(path)
    text = path.read_text()
    step = float(text.split("Frame Time:")[1].split()[0])
    unit = float(formats.read(path).meta["scale"])  # metres per file unit (CMU's, inches, centimetres)
    return names, world * unit, 1.0 / step


def standing(height: np.ndarray) -> np.ndarray:
    """The test's low frames of one foot joint: within 2 cm of its own low height."""
    return height < np.percentile(height, 10) + 0.02


def slide_cm_s(names, world, rate, legs=LEGS) -> float:
    """Mean horizontal speed (cm/s) of the heels and toes where they stand: low, and slower
    than 0.5 m/s (a foot landing or leaving moves faster)."""
    speeds = []
    for joints in legs.values():
        for name in joints[2:]:
            p = world[:, names.index(name)]
            v = np.linalg.norm(np.diff(p[:, [0, 2]], axis=0), axis=-1) * rate
            speeds.append(v[standing(p[:-1, 1]) & standing(p[1:, 1]) & (v < 0.5)])
    return 100 * float(np.concatenate(speeds).mean())


def knee_acceleration(names, world, rate, legs=LEGS) -> float:
    """The 99th percentile of |d2 knee angle / dt2| (rad/s2) over both knees, at the take's
    own rate (at 120 fps a locked foot's knee takes up the hips' sub-millimetre jitter,
    which the second difference multiplies by 14,400: the lock must not pass it on)."""
    out = []
    for hip, knee, ankle, _ in legs.values():
        a = world[:, names.index(knee)] - world[:, names.index(hip)]
        b = world[:, names.index(ankle)] - world[:, names.index(knee)]
        angle = np.arccos(np.clip(np.sum(a * b, -1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1), -1, 1))
        out.append(np.abs(np.diff(angle, 2)) * rate ** 2)
    return float(np.percentile(np.concatenate(out), 99))


def knee_planes(names, world, legs=LEGS):
    """Per knee: the unit normal (F, 3) of the plane of thigh and shin, and the bend (F,) in degrees."""
    out = []
    for hip, knee, ankle, _ in legs.values():
        thigh = world[:, names.index(knee)] - world[:, names.index(hip)]
        shin = world[:, names.index(ankle)] - world[:, names.index(knee)]
        normal = np.cross(thigh, shin)
        cos = np.sum(thigh * shin, -1) / np.linalg.norm(thigh, axis=-1) / np.linalg.norm(shin, axis=-1)
        bend = np.degrees(np.arccos(np.clip(cos, -1, 1)))
        out.append((normal / np.linalg.norm(normal, axis=-1, keepdims=True), bend))
    return out


def upper_body_distances(names, world, rig="cmu"):
    """Distances (F, n) from each hand to the hips, both hip joints and the head: the upper
    body's pose relative to the hips, whatever turns the take as a whole."""
    hands = [names.index(n) for n in UPPER[rig][0]]
    refs = [names.index(n) for n in UPPER[rig][1]]
    return np.linalg.norm(world[:, hands][:, :, None] - world[:, refs][:, None], axis=-1).reshape(len(world), -1)


def damaged(source, kind, path, legs=LEGS):
    """``source`` with known damage written to ``path``: the root drifting 5 cm/s, floating
    5 cm, a tilted and raised floor, or the take copied onto legs 15 % longer or shorter
    (the same rotations, the hips' height scaled with the legs as a retargeter scales it, the
    path across the floor not: the feet skate)."""
    m = formats.read(source)
    sk = m.skeleton
    root = int(np.flatnonzero(sk.parents < 0)[0])
    trans, rots = m.translations.copy(), m.rotations.copy()
    if kind == "drift":
        trans[:, root, 0] += 0.05 * (m.times - m.times[0])
    elif kind == "float":
        trans[:, root, 1] += 0.05
    elif kind == "tilt":
        tilt = rot.exp(np.array([np.radians(3.0), 0.0, 0.0]))
        rots[:, root] = rot.mul(tilt, rots[:, root])
        trans[:, root] = rot.apply(tilt, trans[:, root]) + np.array([0.0, 0.1, 0.0])
    elif kind.startswith("legs"):
        scale = float(kind[4:])
        offsets = sk.offsets.copy()
        for joints in legs.values():
            for name in joints[1:3]:
                offsets[sk.index(name)] *= scale
                trans[:, sk.index(name)] *= scale
        sk = sk.replace(offsets=offsets)
        trans[:, sk.index("Hips")] *= np.array([1.0, scale, 1.0])  # the hips' height follows the legs
    formats.write(path, m.replace(skeleton=sk, rotations=rots, translations=trans))


def run(*args):
    r = CliRunner().invoke(cli, [str(a) for a in args])
    assert r.exit_code == 0, r.output
    return r.output


@pytest.mark.parametrize("source", list(TAKES), ids=lambda p: p.stem)
@pytest.mark.parametrize("kind", ["none", "drift", "float", "legs1.15", "legs0.87"])
def test_standing_feet_stay_planted_on_real_takes_with_known_damage(source, kind, tmp_path):
    rig = TAKES[source]
    legs = BANDAI_LEGS if rig == "bandai" else LEGS
    clean = world_m(source)
    hurt, out = tmp_path / "hurt.bvh", tmp_path / "out.bvh"
    if kind == "none":
        hurt = source
    else:
        damaged(source, kind, hurt, legs)
    before = world_m(hurt)
    run("feet", hurt, "-o", out)
    names, world, rate = after = world_m(out)
    assert names == before[0]
    assert slide_cm_s(*after, legs) <= slide_cm_s(*clean, legs) + 2.0, (slide_cm_s(*after, legs),
                                                                        slide_cm_s(*clean, legs))
    if kind != "none":  # the damage made the feet slide; the step took that away
        assert slide_cm_s(*before, legs) > slide_cm_s(*after, legs) + 1.0
    toes = world[:, [names.index(legs[s][3]) for s in legs], 1]
    assert 0.0 <= np.median(toes[standing(toes[:, 0]), 0]) <= 0.03  # standing toes on the floor
    assert 0.0 <= np.median(toes[standing(toes[:, 1]), 1]) <= 0.03
    assert toes.min() >= -0.01  # no toe under the floor
    moved = np.abs(upper_body_distances(names, world, rig) - upper_body_distances(*before[:2], rig))
    assert moved.max() <= 0.01  # the upper body relative to the hips: as it was
    assert knee_acceleration(*after, legs) <= 2.0 * knee_acceleration(*before, legs)
    for (n0, bend0), (n1, bend1) in zip(knee_planes(*before[:2], legs), knee_planes(names, world, legs)):
        bent = (bend0 > 20) & (bend1 > 20)  # each knee in its own plane (turned as a moved foot needs)
        turned = np.degrees(np.arccos(np.clip(np.sum(n0 * n1, -1)[bent], -1, 1)))
        assert bent.sum() > 20 and np.percentile(turned, 95) < 10 and turned.max() < 45, np.percentile(turned, 95)


def test_a_tilted_raised_floor_is_found_and_levelled(tmp_path):
    hurt, out = tmp_path / "tilted.bvh", tmp_path / "level.bvh"
    damaged(WALK, "tilt", hurt)
    report = run("feet", hurt, "-o", out, "--report")
    tilt = float(report.split(" deg levelled")[0].rsplit("tilt ", 1)[1])
    assert 2.5 < tilt < 3.6, report  # 3 degrees added to the walk's own (0.4)
    names, world, _ = world_m(out)
    _, tilted, _ = world_m(hurt)
    for joint in ("LeftToeBase", "RightToeBase"):
        toe, t = world[:, names.index(joint)], tilted[:, names.index(joint)]
        down = standing(toe[:, 1])
        assert np.ptp(toe[down][:, [0, 2]], axis=0).max() > 2.0  # the walk covers metres...
        spread = lambda h: np.percentile(h, 95) - np.percentile(h, 5)  # noqa: E731
        assert spread(toe[down, 1]) < 0.015  # ...on a level floor
        assert spread(t[down, 1]) > 0.08  # which the damaged take did not stand on (3 deg: 10 cm in 2 m)


def test_the_report_and_a_given_floor(tmp_path):
    out = tmp_path / "out.bvh"
    report = run("feet", WALK, "-o", out, "--report")
    for line in ("floor: from the standing toes", "contacts left heel:", "contacts right toe:",
                 "standing feet slide:", "lowest toe:"):
        assert line in report
    contacts = int(report.split("contacts left toe: ")[1].split()[0])
    assert 7 <= contacts <= 11  # 8.9 s of walking: a step about every second per foot
    _, auto, _ = world_m(out)
    run("feet", WALK, "-o", tmp_path / "given.bvh", "--floor", "0.1")
    names, given, _ = world_m(tmp_path / "given.bvh")
    source_names, source, _ = world_m(WALK)
    lowered = given[:, names.index("Hips"), 1] - source[:, source_names.index("Hips"), 1]
    assert abs(np.median(lowered) + 0.1) < 5e-3  # the floor given moved to y = 0 (the hips lower where a leg
    # cannot reach), no tilt found:
    assert np.abs(given[:, names.index("Head"), 1] - source[:, source_names.index("Head"), 1] - lowered).max() < 1e-3


def test_bad_input_to_feet_is_one_line(tmp_path):
    for args, expected in ((["--floor", "low"], "--floor low: expected auto or the floor's height"),
                           ([], "no left leg found")):
        source = DATA / "bvh" / ("fairmotion_sinusoidal.bvh" if not args else "pymo_AV_8Walk.bvh")
        r = CliRunner().invoke(cli, ["feet", str(source), "-o", str(tmp_path / "x.bvh"), *args])
        assert r.exit_code == 2 and expected in r.output and len(r.output.strip().splitlines()) == 1, r.output
        assert not (tmp_path / "x.bvh").exists()


def test_solve_locks_a_kinect_recordings_feet_by_default(tmp_path):
    run("solve", NTU, "-o", tmp_path / "feet.bvh")
    run("solve", NTU, "--no-feet", "-o", tmp_path / "as.bvh")
    legs = {s: (f"Hip{s}", f"Knee{s}", f"Ankle{s}", f"Foot{s}") for s in ("Left", "Right")}
    names, world, rate = feet = world_m(tmp_path / "feet.bvh")
    assert slide_cm_s(*feet, legs) < slide_cm_s(*world_m(tmp_path / "as.bvh"), legs)
    root = world[:, names.index("Root")]
    assert np.abs(root[:, 1]).max() < 1e-6  # the Root on the floor the feet found
    toes = world[:, [names.index("FootLeft"), names.index("FootRight")], 1]
    assert toes.min() >= -0.01 and 0.0 <= np.median(toes[standing(toes[:, 0]), 0]) <= 0.03


def test_batch_feet_for_files_and_recordings(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    (src / "walk.bvh").write_bytes(WALK.read_bytes())
    (src / NTU.name).write_bytes(NTU.read_bytes())
    run("batch", src, "-o", tmp_path / "plain", "--format", "bvh", "--jobs", "1")
    run("batch", src, "-o", tmp_path / "feet", "--format", "bvh", "--jobs", "1", "--feet")
    run("feet", WALK, "-o", tmp_path / "walk.bvh")
    plain, fed, direct = (world_m(tmp_path / d / "walk.bvh")[1] for d in ("plain", "feet", "."))
    np.testing.assert_allclose(fed, direct, atol=1e-4)  # batch --feet is 'mocap feet'
    assert np.abs(plain - fed).max() > 0.01  # a file is converted as it is without --feet
    run("solve", NTU, "-o", tmp_path / "solved.bvh")  # a recording is solved as 'mocap solve' does: feet on
    np.testing.assert_allclose(world_m(tmp_path / "plain" / "ntu_S001C001P001R001A001.bvh")[1],
                               world_m(tmp_path / "solved.bvh")[1], atol=1e-4)
    records = [json.loads(x) for x in (tmp_path / "feet" / "batch.jsonl").read_text().splitlines()]
    assert {r["status"] for r in records if r.get("status") != "started"} == {"ok"}


def test_contacts_do_not_flicker():
    """A foot lifted for less than 0.1 s between two contacts is the threshold flickering
    (hysteresis missing) or the sensor's noise, not a step: CMU 01_01's jumps land and
    stand without one, and so does a Kinectron recording's standing performer."""
    from mocap_cli.feet import feet

    from mocap_cli.solve.recording import solved

    found = feet(formats.read(JUMPS)).meta["feet"]["contacts"]
    gaps = [b[0] - a[1] for parts in found.values() for runs in parts.values() for a, b in zip(runs, runs[1:])]
    assert len(gaps) > 40 and min(gaps) >= 0.1, sorted(gaps)[:5]
    # a Kinect toe jumps 5 cm for a frame or two while it stands: one contact, not eight
    found = feet(solved(DATA / "kinect" / "kinectron_recorded_skeleton.json")).meta["feet"]["contacts"]
    gaps = [b[0] - a[1] for parts in found.values() for runs in parts.values() for a, b in zip(runs, runs[1:])]
    assert gaps and min(gaps) >= 0.1, sorted(gaps)[:5]
