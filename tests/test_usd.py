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


def test_usd_round_trip_with_double_copies_is_lossless(take, tmp_path):
    formats.write(tmp_path / "t.usdc", take, precise=True)
    back = formats.read(tmp_path / "t.usdc")
    assert back.skeleton.names == take.skeleton.names
    np.testing.assert_array_equal(back.times, take.times)  # irregular times kept as time codes
    np.testing.assert_array_equal(back.rotations, take.rotations)
    np.testing.assert_array_equal(back.translations, take.translations)
    np.testing.assert_array_equal(back.confidence, take.confidence)
    assert {k: list(v) for k, v in back.groups.items()} == {k: list(v) for k, v in take.groups.items()}
    np.testing.assert_allclose(back.skeleton.offsets, take.skeleton.offsets, atol=1e-15)


def test_standard_usd_is_the_payload_and_keeps_float32_precision(take, tmp_path):
    """Without the double copies: rotations (quatf), translations (float3) and confidence
    (float) per joint and frame, face points (float3 + confidence), within 1.3x of that
    payload; read back within float32 precision; confidence as a Skeleton primvar."""
    path = tmp_path / "t.usdc"
    formats.write(path, take)
    face = len(take.groups["face"])
    payload = take.frames * len(take.skeleton) * 32 + take.frames * face * 16
    assert path.stat().st_size <= 1.3 * payload, (path.stat().st_size, payload)
    stage = Usd.Stage.Open(str(path))
    anim = stage.GetPrimAtPath("/Root/Animation")
    assert not [a.GetName() for a in anim.GetAttributes() if a.GetName().endswith("Double")]
    assert not anim.GetAttribute("scales").GetNumTimeSamples()  # authored once
    conf = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Root/Skeleton")).GetPrimvar("mocap:confidence")
    assert conf and conf.GetAttr().GetNumTimeSamples() == take.frames
    back = formats.read(path)
    np.testing.assert_array_equal(back.confidence, take.confidence)
    np.testing.assert_allclose(back.world()[1], take.world()[1], atol=2e-6)  # metres
    np.testing.assert_allclose(np.abs(np.sum(back.rotations * take.rotations, -1)), 1.0, atol=1e-6)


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
    formats.write(path, take, precise=True)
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


def zup_stage(path, mirror_joint=False):
    """A Z-up stage in centimetres whose Skeleton sits under a rotated, moved and scaled
    Xform, with samples at time codes 0, 30 and 31 (irregular)."""
    from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

    st = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(st, 0.01)
    st.SetTimeCodesPerSecond(24)
    world = UsdGeom.Xform.Define(st, "/World")  # an Xform: pxr composes its ops (a typeless prim's it ignores)
    UsdSkel.Root.Define(st, "/World/Char")
    world.AddTranslateOp().Set(Gf.Vec3d(10, 20, 0))
    world.AddRotateXOp().Set(90.0)
    world.AddScaleOp().Set(Gf.Vec3f(2, 2, 2))
    UsdSkel.Skeleton.Define(st, "/World/Char/Empty")  # a first Skeleton with no joints
    sk = UsdSkel.Skeleton.Define(st, "/World/Char/Skel")
    joints = ["hips", "hips/spine", "hips/spine/head"]
    sk.CreateJointsAttr(joints)
    rest = [Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0, 0, z)) for z in (90, 30, 50)]
    sk.CreateRestTransformsAttr(rest)
    sk.CreateBindTransformsAttr(rest)
    anim = UsdSkel.Animation.Define(st, "/World/Char/Skel/Anim")
    anim.CreateJointsAttr(joints)
    UsdSkel.BindingAPI.Apply(sk.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    for code in (0, 30, 31):
        anim.CreateTranslationsAttr().Set(Vt.Vec3fArray([(code, 0, 90), (0, 0, 30), (0, 0, 50)]), code)
        q = Gf.Quatf(float(np.cos(code / 40)), float(np.sin(code / 40)), 0, 0)
        anim.CreateRotationsAttr().Set(Vt.QuatfArray([q, Gf.Quatf(1), Gf.Quatf(1)]), code)
        s = (-1, 1, 1) if mirror_joint else (1, 1, 1)
        anim.CreateScalesAttr().Set(Vt.Vec3hArray([(1, 1, 1), s, (1, 1, 1)]), code)
    st.GetRootLayer().Save()
    return st, sk, world


def pxr_world_positions(path, motion):
    """World joint positions (metres, Y up) of ``motion``'s Skeleton at each of its frames,
    as pxr's UsdSkel computes them (ancestor transforms, joint scales and mirrors in)."""
    stage = Usd.Stage.Open(str(path))
    query = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath(motion.meta["skeleton"])))
    mpu = UsdGeom.GetStageMetersPerUnit(stage)
    out = []
    for t in motion.times:
        code = Usd.TimeCode(t * stage.GetTimeCodesPerSecond())
        p = np.array(query.ComputeJointWorldTransforms(UsdGeom.XformCache(code)), dtype=float).reshape(-1, 4, 4)[:, 3, :3]
        out.append(np.stack([p[:, 0], p[:, 2], -p[:, 1]], axis=1) if UsdGeom.GetStageUpAxis(stage) == "Z" else p)
    return np.array(out) * mpu


def test_a_z_up_stage_under_transforms_reads_as_pxr_poses_it(tmp_path):
    zup_stage(tmp_path / "zup.usda")
    m = formats.read(tmp_path / "zup.usda")
    np.testing.assert_allclose(m.times, [0.0, 30 / 24, 31 / 24])  # samples keep their own times
    assert m.meta["fps"] == pytest.approx(24 / 15.5)  # the sample rate, not timeCodesPerSecond
    assert m.meta["up_axis"] == "z" and m.meta["skeleton"] == "/World/Char/Skel"
    assert m.meta["skeletons"] == {"/World/Char/Empty": 0, "/World/Char/Skel": 3}
    assert m.meta["units"] == "cm" and m.meta["unit_reason"] == "the stage's metersPerUnit"
    _, wp = m.world()
    expect = pxr_world_positions(tmp_path / "zup.usda", m)
    assert expect[0, 0, 0] == pytest.approx(0.1)  # the Xform above moves the root 10 cm along X: it counts
    np.testing.assert_allclose(wp, expect, atol=1e-6)
    with pytest.raises(formats.FormatError, match="no Skeleton there"):
        formats.read(tmp_path / "zup.usda", skeleton="/World/Nope")
    with pytest.raises(formats.FormatError, match="expected joints"):
        formats.read(tmp_path / "zup.usda", skeleton="/World/Char/Empty")


def test_usdz_is_read_and_a_mirrored_joint_keeps_pxrs_positions(tmp_path):
    from pxr import UsdUtils

    zup_stage(tmp_path / "z.usdc")
    assert UsdUtils.CreateNewUsdzPackage(str(tmp_path / "z.usdc"), str(tmp_path / "z.usdz"))
    np.testing.assert_allclose(formats.read(tmp_path / "z.usdz").world()[1], formats.read(tmp_path / "z.usdc").world()[1])
    with pytest.raises(formats.FormatError, match="read, not written"):
        formats.write(tmp_path / "out.usdz", formats.read(tmp_path / "z.usdc"))
    zup_stage(tmp_path / "mirror.usda", mirror_joint=True)
    m = formats.read(tmp_path / "mirror.usda")
    assert any("'spine'" in w and "mirror" in w for w in m.meta["warnings"])
    np.testing.assert_allclose(m.world()[1], pxr_world_positions(tmp_path / "mirror.usda", m), atol=1e-6)
    assert np.allclose(np.linalg.norm(m.rotations, axis=-1), 1.0)


REAL = sorted((DATA / "usd").glob("*.usd*")) + sorted((DATA / "blender").glob("*.usd*"))


@pytest.mark.parametrize("path", REAL, ids=[p.name for p in REAL])
def test_files_of_other_tools_pose_as_pxr_poses_them(path):
    """Pixar's own UsdSkel test stages (Z up, no metersPerUnit, joint scales and a mirrored
    eye, an animated SkelRoot transform) and Blender's export: every joint where pxr puts it."""
    m = formats.read(path)
    assert m.frames >= 1
    np.testing.assert_allclose(m.world()[1], pxr_world_positions(path, m), atol=1e-6)


def skeleton_stage(path, joints, rest=None, bind=None, animate=True):
    from pxr import Gf, Vt

    st = Usd.Stage.CreateNew(str(path))
    UsdSkel.Root.Define(st, "/R")
    sk = UsdSkel.Skeleton.Define(st, "/R/Skel")
    sk.CreateJointsAttr(joints)
    if rest is not None:
        sk.CreateRestTransformsAttr([Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*t)) for t in rest])
    if bind is not None:
        sk.CreateBindTransformsAttr([Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*t)) for t in bind])
    if animate:
        anim = UsdSkel.Animation.Define(st, "/R/Skel/Anim")
        anim.CreateJointsAttr(joints)
        UsdSkel.BindingAPI.Apply(sk.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
        anim.CreateTranslationsAttr().Set(Vt.Vec3fArray([(0, 1, 0)] * len(joints)), 0)
        anim.CreateRotationsAttr().Set(Vt.QuatfArray([Gf.Quatf(1)] * len(joints)), 0)
    st.GetRootLayer().Save()


def test_rest_from_bind_transforms_and_skeleton_faults_name_the_file(tmp_path):
    """Without restTransforms the rest pose comes from the world-space bind transforms;
    a skeleton pxr calls invalid, or one without joints, is one error naming the file."""
    p = tmp_path / "bind.usda"
    skeleton_stage(p, ["a", "a/b", "a/b/c"], bind=[(0, 1, 0), (0, 1.5, 0), (0, 2.25, 0)])
    m = formats.read(p)
    # no metersPerUnit: USD's fallback of centimetres
    np.testing.assert_allclose(m.skeleton.offsets * 100, [[0, 1, 0], [0, 0.5, 0], [0, 0.75, 0]], atol=1e-9)
    np.testing.assert_allclose(m.skeleton.rest_world()[1][:, 1] * 100, [1, 1.5, 2.25], atol=1e-9)
    for name, joints, says in [("order.usda", ["a/b", "a"], "invalid skeleton topology"),
                               ("none.usda", [], "expected joints"),
                               ("norest.usda", ["a", "a/b"], "expected restTransforms or bindTransforms")]:
        skeleton_stage(tmp_path / name, joints, animate=bool(joints) and name != "order.usda")
        with pytest.raises(formats.FormatError, match=says) as e:
            formats.read(tmp_path / name)
        assert str(e.value).startswith(str(tmp_path / name)), str(e.value)
