import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel

import formats
from formats import usd
from formats import rotations as rot
from tests.conftest import DATA

BVH = DATA / "bvh"


def skel_query_world_positions(path):
    """World joint positions per time code as UsdSkel itself computes them."""
    stage = Usd.Stage.Open(str(path))
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/Root/Skeleton"))
    query = UsdSkel.Cache().GetSkelQuery(skel)
    codes = query.GetAnimQuery().GetJointTransformTimeSamples()
    out = []
    for c in codes:
        xf = query.ComputeJointSkelTransforms(Usd.TimeCode(c))
        out.append(np.array(xf)[:, 3, :3])
    return np.array(out)


@pytest.mark.parametrize("name", ["assimp_01_01.bvh", "bvhpy_test_freebvh.bvh", "usdbvhanim_test_bvh.bvh"])
@pytest.mark.parametrize("ext", ["usda", "usdc", "usd"])
def test_usd_output_validates_and_usdskel_agrees_with_our_fk(name, ext, tmp_path):
    m = formats.read(BVH / name)
    if m.frames > 200:
        m = m.slice(0, m.times[199])
    out = tmp_path / f"take.{ext}"
    formats.write(out, m)
    assert usd.validate(out) == []
    stage = Usd.Stage.Open(str(out))
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/Root/Skeleton"))
    ok, why = UsdSkel.Topology(skel.GetJointsAttr().Get()).Validate()
    assert ok, why
    assert UsdGeom.GetStageUpAxis(stage) == "Y" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == m.fps and stage.GetEndTimeCode() == m.frames - 1
    assert list(skel.GetJointNamesAttr().Get()) == list(m.skeleton.names)  # original names kept
    binds = np.array(skel.GetBindTransformsAttr().Get())
    assert np.all(np.linalg.det(binds[:, :3, :3]) > 0)
    _, wp = m.world()
    np.testing.assert_allclose(skel_query_world_positions(out), wp, atol=1e-5 * m.skeleton.height())


def test_bind_is_concatenated_rest_with_rest_rotations(tmp_path):
    m = formats.read(BVH / "bvhio_example.bvh")
    rest = rot.from_euler(np.random.default_rng(0).uniform(-30, 30, (len(m.skeleton), 3)), "XYZ", degrees=True)
    m = m.replace(skeleton=m.skeleton.replace(rest=rest))
    formats.write(tmp_path / "r.usda", m)
    stage = Usd.Stage.Open(str(tmp_path / "r.usda"))
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/Root/Skeleton"))
    binds = np.array(skel.GetBindTransformsAttr().Get())
    rests = np.array(skel.GetRestTransformsAttr().Get())
    parents = UsdSkel.Topology(skel.GetJointsAttr().Get()).GetParentIndices()
    for j, p in enumerate(parents):
        expect = rests[j] @ binds[p] if p >= 0 else rests[j]
        np.testing.assert_allclose(binds[j], expect, atol=1e-12)
    back = formats.read(tmp_path / "r.usda")
    assert np.allclose(np.abs(np.sum(back.skeleton.rest * m.skeleton.rest, -1)), 1.0)


def test_usd_round_trip_is_lossless(take, tmp_path):
    formats.write(tmp_path / "t.usdc", take)
    back = formats.read(tmp_path / "t.usdc")
    assert back.skeleton.names == take.skeleton.names
    np.testing.assert_array_equal(back.times, take.times)  # irregular times kept as time codes
    np.testing.assert_array_equal(back.rotations, take.rotations)
    np.testing.assert_array_equal(back.translations, take.translations)
    np.testing.assert_array_equal(back.confidence, take.confidence)
    assert {k: list(v) for k, v in back.groups.items()} == {k: list(v) for k, v in take.groups.items()}
    np.testing.assert_allclose(back.skeleton.offsets, take.skeleton.offsets, atol=1e-15)


def test_face_points_prim(take, tmp_path):
    formats.write(tmp_path / "t.usda", take)
    stage = Usd.Stage.Open(str(tmp_path / "t.usda"))
    pts = UsdGeom.Points(stage.GetPrimAtPath("/Root/Face"))
    assert pts
    codes = pts.GetPointsAttr().GetTimeSamples()
    assert len(codes) == take.frames
    p = np.array(pts.GetPointsAttr().Get(codes[3]))
    face = take.skeleton.indices([f"Face{i:02d}" for i in range(66)])
    np.testing.assert_allclose(p, take.world()[1][3, face], atol=1e-6)
    conf = UsdGeom.PrimvarsAPI(pts).GetPrimvar("confidence").Get(codes[9])
    assert np.all(np.array(conf) == 0)  # the frame where the face was lost
    assert usd.validate(tmp_path / "t.usda") == []


def test_edited_float_samples_win_over_stale_precise_ones(take, tmp_path):
    path = tmp_path / "t.usda"
    formats.write(path, take)
    stage = Usd.Stage.Open(str(path))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Root/Animation"))
    code = anim.GetRotationsAttr().GetTimeSamples()[0]
    r = np.array(anim.GetRotationsAttr().Get(code))
    r[1] = [0.0, 0.0, 0.0, 1.0]  # another tool straightens joint 1 (buffer is x, y, z, w)
    from pxr import Vt
    anim.GetRotationsAttr().Set(Vt.QuatfArray.FromNumpy(r.astype(np.float32)), code)
    stage.GetRootLayer().Save()
    back = formats.read(path)
    np.testing.assert_allclose(back.rotations[0, 1], rot.IDENTITY, atol=1e-7)


def test_names_that_are_not_prim_names(tmp_path):
    m = formats.read(BVH / "bvhpy_test_freebvh.bvh")
    assert usd.prim_name("mixamorig:Hips") == "mixamorig_Hips"
    assert usd.prim_name("Left Arm") == "Left_Arm" and usd.prim_name("3D") == "_3D"
    formats.write(tmp_path / "m.usda", m)
    back = formats.read(tmp_path / "m.usda")
    assert back.skeleton.names == m.skeleton.names
    formats.write(tmp_path / "m.bvh", back)
    assert formats.read(tmp_path / "m.bvh").skeleton.names == m.skeleton.names
