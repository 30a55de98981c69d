import numpy as np
import pytest

import formats
from formats import units
from formats import rotations as rot
from tests.conftest import BVH_FILES, DATA, reference_bvh_positions

BVH = DATA / "bvh"


def upright(ref, meta):
    """The file's own positions turned Y up (x, z, -y) when the reader found it Z up."""
    return np.stack([ref[..., 0], ref[..., 2], -ref[..., 1]], axis=-1) if meta.get("up_axis") == "z" else ref


@pytest.mark.parametrize("path", BVH_FILES, ids=lambda p: p.name)
def test_every_file_reads_and_matches_independent_fk(path):
    m = formats.read(path)
    names, ref, size = reference_bvh_positions(path)
    ref = upright(ref, m.meta)
    assert m.frames == len(ref)
    _, wp = m.world()
    idx = m.skeleton.indices(names)
    scale = m.meta["scale"]
    np.testing.assert_allclose(wp[:, idx] / scale, ref, atol=1e-9 * size)


@pytest.mark.parametrize("path", BVH_FILES, ids=lambda p: p.name)
@pytest.mark.parametrize("via", ["bvh", "usda", "usdc"])
def test_round_trips_keep_world_positions(path, via, tmp_path):
    m = formats.read(path)
    names, ref, size = reference_bvh_positions(path)
    ref = upright(ref, m.meta)
    if via == "bvh":
        formats.write(tmp_path / "a.bvh", m)
        back = formats.read(tmp_path / "a.bvh")
        tol = 1e-6
    else:
        formats.write(tmp_path / f"a.{via}", m, precise=False)  # float32 in the path
        formats.write(tmp_path / "b.bvh", formats.read(tmp_path / f"a.{via}"))
        back = formats.read(tmp_path / "b.bvh")
        tol = 1e-5
    assert back.skeleton.names == m.skeleton.names
    _, wp = back.world()
    got = wp[:, back.skeleton.indices(names)] / m.meta["scale"]
    assert np.max(np.abs(got - ref)) <= tol * size


def test_dialect_facts_of_the_real_files():
    cmu = formats.read(BVH / "assimp_01_01.bvh")
    assert cmu.frames == 2752 and cmu.fps == 120.0 and cmu.meta["units"] == "cmu"
    assert cmu.meta["rotation_orders"]["Hips"] == "ZYX" and cmu.meta["rotation_orders"]["LeftUpLeg"] == "ZYX"
    assert 1.4 < cmu.skeleton.height() < 1.9
    walk = formats.read(BVH / "bvhtoolbox_walk01.bvh")
    assert walk.fps == 24.0 and walk.meta["units"] == "cm"
    assert np.isclose(walk.skeleton.offsets[0, 1], 1.03511)  # non-zero root OFFSET, in metres
    sin = formats.read(BVH / "fairmotion_sinusoidal.bvh")  # tabs, no final newline, leaf without End Site
    assert sin.frames == 120 and sin.fps == 60.0 and "child3" in sin.skeleton.names
    mixamo = formats.read(BVH / "bvhpy_test_freebvh.bvh")
    assert "mixamorig:Hips" in mixamo.skeleton.names and len(mixamo.groups["hand_left"]) >= 10
    crlf = formats.read(BVH / "bvhpy_test_mocapbank.bvh")
    assert crlf.frames == 455 and crlf.meta["rotation_orders"]["Chest"] == "ZXY"
    pymo = formats.read(BVH / "pymo_AV_8Walk.bvh")
    assert pymo.meta["rotation_orders"]["Hips"] == "XYZ" and pymo.frames == 1064
    daz = formats.read(BVH / "mocapnet_daz_cmu_49_04.bvh")  # Frame Time: 0.04000000 is 25 fps, not 24
    assert daz.frames == 252 and daz.fps == 25.0 and daz.meta["units"] == "cm"
    makehuman = formats.read(BVH / "mocapnet_makehuman_default.bvh")  # MakeHuman's default unit: decimetres
    assert makehuman.meta["up_axis"] == "z" and makehuman.meta["units"] == "dm" and 1.5 < units.stature(makehuman.skeleton.parents,
                                                                    makehuman.skeleton.offsets) < 2.0


HEADER = """HIERARCHY
ROOT Hips
{{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Spine
\t{{
\t\tOFFSET 0 10 0
\t\tCHANNELS {spine}
\t\t{end} site
\t\t{{
\t\t\tOFFSET 0 5 0
\t\t}}
\t}}
}}
MOTION
Frames: {frames}
Frame Time: 0.0333333
"""


def write_text(tmp_path, text, name="t.bvh", newline="\n"):
    p = tmp_path / name
    p.write_bytes(text.replace("\n", newline).encode())
    return p


@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"])
def test_line_endings_exponents_and_no_final_newline(tmp_path, newline):
    text = HEADER.format(spine="3 Zrotation Xrotation Yrotation", end="End", frames=2)
    text += "1 2 3 10 20 30 1e1 -9.23872e-007 9.27476E-16\n0 0 0 0 0 0 0 0 0"
    m = formats.read(write_text(tmp_path, text, newline=newline), scale=1.0)
    assert m.frames == 2 and m.fps == 30.0
    np.testing.assert_allclose(m.translations[0, 0], [1, 2, 3])
    expect = rot.from_euler([10.0, -9.23872e-7, 9.27476e-16], "ZXY", degrees=True)
    assert np.isclose(abs(np.dot(m.rotations[0, 1], expect)), 1.0)


def test_lowercase_end_site_zero_and_partial_channels(tmp_path):
    text = HEADER.format(spine="0", end="End", frames=1) + "1 2 3 0 0 90\n"
    m = formats.read(write_text(tmp_path, text), scale=1.0)
    assert np.allclose(m.rotations[0, 1], rot.IDENTITY)
    text = HEADER.format(spine="2 Zrotation Xrotation", end="End", frames=1) + "0 0 0 0 0 0 30 40\n"
    m = formats.read(write_text(tmp_path, text), scale=1.0)
    assert np.isclose(abs(np.dot(m.rotations[0, 1], rot.from_euler([30.0, 40.0], "ZX", degrees=True))), 1.0)
    formats.write(tmp_path / "o.bvh", m)
    assert "CHANNELS 2 Zrotation Xrotation" in (tmp_path / "o.bvh").read_text()


def test_frame_count_mismatch_is_a_warning_and_data_kept(tmp_path):
    text = HEADER.format(spine="3 Zrotation Xrotation Yrotation", end="End", frames=1)
    text += "0 0 0 0 0 0 0 0 0\n1 1 1 0 0 0 0 0 0\n"
    m = formats.read(write_text(tmp_path, text), scale=1.0)
    assert m.frames == 2
    assert any("'Frames: 1' but the file holds 2" in w for w in m.meta["warnings"])


def test_several_roots_six_channel_joints_names_with_spaces_and_duplicates(tmp_path):
    text = """HIERARCHY
ROOT mixamorig:Hips
{
  OFFSET 0 100 0
  CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
      JOINT Left Arm
  {
    OFFSET 10 0 0
    CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
  }
  JOINT Left Arm
  {
    OFFSET -10 0 0
    CHANNELS 3 Xrotation Yrotation Zrotation
  }
}
ROOT Prop
{
  OFFSET 0 0 0
  CHANNELS 3 Zrotation Xrotation Yrotation
}
MOTION
Frames: 1
Frame Time: 0.01
0 100 0 0 0 0 12 0 0 0 0 0 0 0 45 0 0 90"""
    m = formats.read(write_text(tmp_path, text), scale=0.01)
    assert m.skeleton.names == ("mixamorig:Hips", "Left Arm", "Left Arm.001", "Prop")
    assert list(m.skeleton.parents) == [-1, 0, 0, -1]
    assert any("repeats" in w for w in m.meta["warnings"])
    np.testing.assert_allclose(m.translations[0, 1], [0.12, 0, 0])  # position channel replaces OFFSET
    formats.write(tmp_path / "o.bvh", m)
    back = formats.read(tmp_path / "o.bvh")  # written in a unit read back as written: metres for a small rig
    assert back.skeleton.names == m.skeleton.names
    np.testing.assert_allclose(back.world()[1], m.world()[1], atol=1e-8)


def human(stature_units: float):
    """A 20-joint human rig in a T-pose, ``stature_units`` tall (hand to foot = 1.35 statures)."""
    names = ["Hips", "Spine", "Chest", "Neck", "Head", "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand",
             "RightShoulder", "RightArm", "RightForeArm", "RightHand", "LeftUpLeg", "LeftLeg", "LeftFoot",
             "RightUpLeg", "RightLeg", "RightFoot", "HeadTop"]
    parents = [-1, 0, 1, 2, 3, 2, 5, 6, 7, 2, 9, 10, 11, 0, 13, 14, 0, 16, 17, 4]
    h = stature_units
    off = {"Spine": (0, .1, 0), "Chest": (0, .15, 0), "Neck": (0, .1, 0), "Head": (0, .08, 0), "HeadTop": (0, .1, 0),
           "LeftShoulder": (.05, .05, 0), "LeftArm": (.12, 0, 0), "LeftForeArm": (.17, 0, 0), "LeftHand": (.15, 0, 0),
           "LeftUpLeg": (.09, -.05, 0), "LeftLeg": (0, -.25, 0), "LeftFoot": (0, -.25, 0)}
    offsets = []
    for n in names:
        v = off.get(n) or off.get(n.replace("Right", "Left"), (0, 0, 0))
        offsets.append((-v[0] if n.startswith("Right") else v[0], v[1], v[2]))
    offsets = np.array(offsets)
    chain = units.longest_chain(parents, offsets)
    return names, parents, offsets * (h * units.CHAIN_PER_STATURE / chain)


@pytest.mark.parametrize("tall,unit", [(170.0, "cm"), (31.0, "cmu"), (1.8, "m"), (1700.0, "mm"), (67.0, "in"), (17.5, "dm")])
def test_unit_detection_from_stature(tall, unit):
    name, scale, why, guess = units.detect(*human(tall))
    assert name == unit and not guess and "human" in why
    assert 1.0 <= tall * scale <= 2.3


def test_unit_detection_says_when_it_guesses():
    assert units.detect(*human(40.0))[3]  # 1.02 m in inches or 2.26 m in CMU units
    names, parents, offsets = human(400.0)  # no unit makes it human: the nearest, said to be a guess
    name, _, why, guess = units.detect(names, parents, offsets)
    assert guess and "no unit" in why
    assert units.detect(["a", "b", "c"], [-1, 0, 1], np.ones((3, 3)))[:2] == ("m", 1.0)  # not a human rig


def test_a_carrier_root_far_from_the_body_does_not_make_a_giant():
    """Bandai-Namco: a rest pose lying along X, and (dataset 2) joint_Root at the origin with the
    Hips 4.5 m away from it, so the rest pose spans 4.3 m."""
    for name in ("bandai_dataset-1_dash_normal_001.bvh", "bandai_dataset-2_wave-left-hand_active_011.bvh"):
        m = formats.read(BVH / name)
        assert m.meta["units"] == "cm" and 1.3 < units.stature(m.skeleton.parents, m.skeleton.offsets) < 1.9
        _, wp = m.world()
        body = wp[:, 1:]
        tall = np.ptp(body[..., 1], axis=1)  # Y up: head to toe in each frame
        assert np.all((tall > 1.2) & (tall < 2.0)), tall.min()


def test_write_rotation_order_and_fps(tmp_path):
    m = formats.read(BVH / "bvhtoolbox_walk01.bvh")
    formats.write(tmp_path / "xyz.bvh", m, rotation_order="XYZ", fps=48)
    text = (tmp_path / "xyz.bvh").read_text()
    assert "Zrotation" in text and "CHANNELS 3 Xrotation Yrotation Zrotation" in text
    back = formats.read(tmp_path / "xyz.bvh")
    assert back.fps == 48.0 and back.frames == 2 * (m.frames - 1) + 1
    np.testing.assert_allclose(back.world()[1][::2], m.world()[1], atol=1e-6)


def test_irregular_motion_is_resampled_for_bvh(take, tmp_path):
    formats.write(tmp_path / "t.bvh", take)
    back = formats.read(tmp_path / "t.bvh")
    assert back.is_regular()
    assert back.skeleton.names == take.skeleton.names
    assert abs(back.fps - take.fps) < 1e-3


def test_bvh_output_is_in_centimetres_for_a_human_unless_asked(tmp_path):
    from tests.conftest import reference_bvh_positions

    m = formats.read(BVH / "assimp_01_01.bvh").slice(0, 0.5)
    formats.write(tmp_path / "cm.bvh", m)
    formats.write(tmp_path / "m.bvh", m, units="m")
    names, cm, _ = reference_bvh_positions(tmp_path / "cm.bvh")  # file units, read independently
    _, metres, _ = reference_bvh_positions(tmp_path / "m.bvh")
    _, wp = m.world()
    ours = wp[:, [m.skeleton.index(n) for n in names]]
    np.testing.assert_allclose(cm * 0.01, ours, atol=1e-6)
    np.testing.assert_allclose(metres, ours, atol=2e-5)  # 6 decimals of a metre, summed down the chain
    assert formats.read(tmp_path / "cm.bvh").meta["units"] == "cm"


def _rest(parents, offsets):
    world = np.zeros_like(offsets)
    for j, p in enumerate(parents):
        world[j] = offsets[j] + (world[p] if p >= 0 else 0)
    return world


def test_standing_height_of_a_rest_on_straight_legs():
    names, parents, offsets = human(1.8)
    world = _rest(parents, offsets)
    assert units.standing_height(names, parents, world) == pytest.approx(np.ptp(world[:, 1]))
    lying = world[:, [1, 0, 2]]  # Y and X swapped: the rig lies along X
    assert units.standing_height(names, parents, lying) is None
    bent = offsets.copy()
    for knee in (names.index("LeftLeg"), names.index("RightLeg")):
        bent[knee] = [0, -0.6 * np.linalg.norm(offsets[knee]), 0.8 * np.linalg.norm(offsets[knee])]  # 37 degrees
    assert units.standing_height(names, parents, _rest(parents, bent)) is None
    no_feet = [n.replace("Foot", "Paw") for n in names]
    assert units.standing_height(no_feet, parents, world) is None
