import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import formats
from formats import rotations as rot
from formats import skeletons
from formats.motion import Motion, Skeleton


def chain(n=4):
    names = tuple(f"j{i}" for i in range(n))
    parents = np.arange(-1, n - 1)
    offsets = np.tile([0.0, 0.5, 0.0], (n, 1))
    return Skeleton(names, parents, offsets, rot.identity(n))


def scipy_fk(sk, rotations, translations):
    F, J = rotations.shape[:2]
    wr, wp = [None] * J, np.zeros((F, J, 3))
    for j in range(J):
        r = Rotation.from_quat(rotations[:, j], scalar_first=True)
        p = sk.parents[j]
        if p < 0:
            wr[j], wp[:, j] = r, translations[:, j]
        else:
            wr[j] = wr[p] * r
            wp[:, j] = wp[:, p] + wr[p].apply(translations[:, j])
    return np.stack([w.as_quat(scalar_first=True) for w in wr], 1), wp


def test_world_matches_scipy(take):
    wr, wp = take.world()
    ref_r, ref_p = scipy_fk(take.skeleton, take.rotations, take.translations)
    np.testing.assert_allclose(wp, ref_p, atol=1e-12)
    assert np.allclose(np.abs(np.sum(wr * ref_r, -1)), 1.0)


def test_world_of_some_joints_is_the_full_world_at_them(take):
    wr, wp = take.world()
    joints = ["HandLeft", "Root", "FootRight", "Face10"]  # out of order, a leaf, the root
    some_r, some_p = take.world(joints)
    idx = take.skeleton.indices(joints)
    np.testing.assert_allclose(some_p, wp[:, idx], atol=1e-12)
    np.testing.assert_allclose(some_r, wr[:, idx], atol=1e-12)


def test_skeleton_validation():
    with pytest.raises(ValueError, match="unique"):
        Skeleton(("a", "a"), [-1, 0], np.zeros((2, 3)), rot.identity(2))
    with pytest.raises(ValueError, match="before"):
        Skeleton(("a", "b"), [1, -1], np.zeros((2, 3)), rot.identity(2))
    with pytest.raises(ValueError, match="disagree"):
        Skeleton(("a", "b"), [-1], np.zeros((2, 3)), rot.identity(2))


def test_times_must_increase():
    sk = chain(2)
    with pytest.raises(ValueError, match="increase"):
        Motion(sk, [0.0, 0.1, 0.1], rot.identity((3, 2)))


def test_subset_keeps_world_poses(take):
    keep = ["Root", "SpineBase", "Head", "HandLeft", "IndexDIPLeft", "FootRight"]
    sub = take.subset(keep)
    assert set(sub.skeleton.names) == set(keep)
    _, wp = take.world()
    _, swp = sub.world()
    for name in keep:
        np.testing.assert_allclose(swp[:, sub.skeleton.index(name)], wp[:, take.skeleton.index(name)], atol=1e-12)
    assert sub.skeleton.parents[sub.skeleton.index("HandLeft")] == sub.skeleton.index("SpineBase")
    assert set(sub.groups) == {"body", "hand_left"}


def test_slice_and_resample(take):
    t0, t1 = take.times[5], take.times[20]
    s = take.slice(t0, t1)
    assert s.frames == 16 and s.times[0] == t0 and s.times[-1] == t1
    r = take.resample(30)
    assert r.is_regular() and r.fps == 30
    assert r.times[0] == take.times[0] and r.times[-1] <= take.times[-1]
    assert np.allclose(np.linalg.norm(r.rotations, axis=-1), 1.0)
    # every resampled frame lies between its two neighbours' poses
    k = 7
    i = np.searchsorted(take.times, r.times[k]) - 1
    a, b = take.rotations[i], take.rotations[i + 1]
    w = (r.times[k] - take.times[i]) / (take.times[i + 1] - take.times[i])
    total = rot.angle_between(a, b)
    np.testing.assert_allclose(rot.angle_between(a, r.rotations[k]), w * total, atol=1e-9)


def test_resample_interpolates_translation_linearly():
    sk = chain(2)
    trans = np.zeros((2, 2, 3))
    trans[1, 0, 0] = 1.0
    m = Motion(sk, [0.0, 1.0], rot.identity((2, 2)), trans)
    r = m.resample(4)
    np.testing.assert_allclose(r.translations[:, 0, 0], [0, 0.25, 0.5, 0.75, 1.0])


def test_builtin_skeletons_shape_and_proportions():
    sk = skeletons.performer()
    groups = skeletons.performer_groups(sk)
    assert len(groups["body"]) == 28 and len(groups["hand_left"]) == 14 and len(groups["hand_right"]) == 14
    assert len(groups["face"]) == 67 and len(sk) == 28 + 28 + 1 + 66
    assert np.allclose(sk.rest, rot.IDENTITY)  # world-aligned joint frames
    H = 1.75
    _, wp = sk.rest_world()
    length = lambda a, b: np.linalg.norm(wp[sk.index(a)] - wp[sk.index(b)])  # noqa: E731
    assert np.isclose(length("ShoulderLeft", "ElbowLeft"), 0.186 * H)
    assert np.isclose(length("ElbowRight", "WristRight"), 0.146 * H)
    assert np.isclose(length("HipLeft", "KneeLeft"), 0.245 * H)
    assert np.isclose(length("KneeLeft", "AnkleLeft"), 0.246 * H)
    assert np.isclose(length("ShoulderLeft", "ShoulderRight"), 0.259 * H)
    assert np.isclose(wp[sk.index("HipLeft"), 1], 0.530 * H)
    assert np.isclose(wp[sk.index("ShoulderLeft"), 1], 0.818 * H)
    assert wp[sk.index("HandLeft"), 0] > 0  # the performer's left is +X, facing +Z
    assert wp[sk.index("FaceRoot"), 2] > wp[sk.index("Head"), 2]
    assert sk.parents[sk.index("IndexMCPLeft")] == sk.index("HandLeft")
    assert sk.parents[sk.index("FaceRoot")] == sk.index("Head")
    k = skeletons.kinect_v2()
    assert len(k) == 25 and set(k.names) == set(skeletons.kinect_v2_order())
    assert skeletons.kinect_v2_order()[20] == "SpineShoulder"


def test_times_printed_to_six_decimals_or_ntsc_are_regular_and_a_dropped_frame_is_not():
    from formats.motion import uniform_grid

    rate, worst = uniform_grid(np.round(np.arange(27_000) / 30, 6))
    assert rate == 30.0 and worst <= 5e-7
    assert uniform_grid(np.round(np.arange(900) * 1001 / 30000, 6))[0] == 30000 / 1001
    assert uniform_grid(np.delete(np.arange(300) / 30, 150)) is None
    assert uniform_grid(np.arange(300) / 30 + np.random.default_rng(0).normal(0, 0.003, 300)) is None
    assert uniform_grid(np.arange(300) / 30 + 0.0002 * np.sin(np.arange(300))) is not None  # 0.6 % of a frame


def test_a_take_with_six_decimal_times_goes_to_bvh_frame_for_frame(tmp_path, take):
    m = take.resample(30)
    m = m.replace(times=np.round(m.times, 6), meta={})
    assert m.is_regular()
    formats.write(tmp_path / "t.bvh", m)
    back = formats.read(tmp_path / "t.bvh")
    assert back.frames == m.frames and back.fps == 30.0
    _, p0 = m.world()
    _, p1 = back.world()
    assert np.abs(p1 - p0).max() < 1e-5


def test_resampling_in_blocks_is_resampling_whole(take):
    from formats.motion import interpolate

    at = np.linspace(take.times[0], take.times[-1], 97)
    whole = interpolate(take.times, at, take.rotations, take.translations, take.confidence, block=10 ** 9)
    blocks = interpolate(take.times, at, take.rotations, take.translations, take.confidence, block=7)
    for a, b in zip(whole, blocks):
        assert np.array_equal(a, b)
    assert np.all(np.sum(blocks[0][1:] * blocks[0][:-1], axis=-1) >= 0), "sign-continuous across blocks"
