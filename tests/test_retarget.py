import json

import numpy as np
import pytest
from click.testing import CliRunner

import formats
from formats import usd
from formats import rotations as rot
from formats import skeletons
from formats.motion import Motion, Skeleton
from mocap_cli.cli import cli
from mocap_cli.retarget import canonical_names, normalise, pairs, retarget, tpose
from mocap_cli.targets import load_target
from tests.conftest import DATA

BVH = DATA / "bvh"


def bone_directions(motion, joints):
    """World directions (F, n, 3) from each joint to each of its children."""
    _, wp = motion.world()
    sk = motion.skeleton
    out, names = [], []
    for j in joints:
        for c in np.flatnonzero(sk.parents == j):
            if np.linalg.norm(sk.offsets[c]) > 1e-6:
                d = wp[:, c] - wp[:, j]
                out.append(d / np.linalg.norm(d, axis=-1, keepdims=True))
                names.append((sk.names[j], sk.names[c]))
    return np.stack(out, 1), names


def test_cmu_to_performer_and_back(tmp_path):
    cmu = formats.read(BVH / "assimp_01_01.bvh")
    perf = retarget(cmu, skeletons.performer())
    assert perf.meta["retarget"]["source_tpose"] is False  # CMU's legs are splayed in its rest
    back = retarget(perf, cmu.skeleton, target_meta=cmu.meta)
    mapped = list(pairs(perf.skeleton, cmu.skeleton))
    d0, names = bone_directions(cmu, mapped)
    d1, _ = bone_directions(back, mapped)
    err = np.degrees(np.arccos(np.clip(np.sum(d0 * d1, -1), -1, 1)))
    print(f"CMU -> performer -> CMU: bone direction error mean {err.mean():.2e}, max {err.max():.2e} degrees "
          f"over {len(names)} bones")
    assert err.mean() < 5.0 and err.max() < 15.0
    # the root path through the performer is the CMU path scaled by the leg ratio
    def leg(sk, hip, knee, ankle):  # hip to knee to ankle, from the rest positions
        _, p = sk.rest_world()
        return np.linalg.norm(p[sk.index(knee)] - p[sk.index(hip)]) + np.linalg.norm(p[sk.index(ankle)] - p[sk.index(knee)])

    perf_leg = np.mean([leg(skeletons.performer(), f"Hip{s}", f"Knee{s}", f"Ankle{s}") for s in ("Left", "Right")])
    cmu_leg = np.mean([leg(cmu.skeleton, f"{s}UpLeg", f"{s}Leg", f"{s}Foot") for s in ("Left", "Right")])
    ratio = perf_leg / cmu_leg  # the mean leg, hip to knee to ankle
    hips, base = cmu.skeleton.index("Hips"), perf.skeleton.index("SpineBase")
    np.testing.assert_allclose(perf.world()[1][:, base], cmu.world()[1][:, hips] * ratio, atol=1e-9)
    np.testing.assert_allclose(back.world()[1][:, hips], cmu.world()[1][:, hips], atol=1e-9)
    # both outputs open: USD validation and mocap info
    short = [m.slice(0, 2.0) for m in (perf, back)]
    for name, m in zip(("perf", "back"), short):
        formats.write(tmp_path / f"{name}.usdc", m)
        formats.write(tmp_path / f"{name}.bvh", m)
        assert usd.validate(tmp_path / f"{name}.usdc") == []
        for ext in ("usdc", "bvh"):
            r = CliRunner().invoke(cli, ["info", str(tmp_path / f"{name}.{ext}"), "--json"])
            assert r.exit_code == 0 and json.loads(r.output)["frames"] == m.frames


def test_performer_bones_follow_the_source_bones():
    cmu = formats.read(BVH / "assimp_01_01.bvh")
    perf = retarget(cmu, skeletons.performer())
    pairs_ = [("LeftUpLeg", "LeftLeg", "HipLeft", "KneeLeft"), ("RightArm", "RightForeArm", "ShoulderRight", "ElbowRight"),
              ("Spine", "Spine1", "SpineMid", "SpineShoulder"), ("LeftFoot", "LeftToeBase", "AnkleLeft", "FootLeft")]
    _, ps = cmu.world()
    _, pp = perf.world()
    for a, b, c, d in pairs_:
        v0 = ps[:, cmu.skeleton.index(b)] - ps[:, cmu.skeleton.index(a)]
        v1 = pp[:, perf.skeleton.index(d)] - pp[:, perf.skeleton.index(c)]
        cos = np.sum(v0 * v1, -1) / np.linalg.norm(v0, axis=-1) / np.linalg.norm(v1, axis=-1)
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 1e-4, a


def test_mixamo_onto_the_performer_maps_fingers(tmp_path):
    mix = formats.read(BVH / "bvhpy_test_freebvh.bvh")
    conv, mapping = canonical_names(mix.skeleton)
    assert conv == "mixamo"
    perf = retarget(mix, skeletons.performer())
    sk = perf.skeleton
    for hand in ("hand_left", "hand_right"):
        assert np.all(perf.confidence[:, perf.groups[hand]] == 1)  # all 14 finger joints of each hand mapped
    assert perf.meta["retarget"]["mapped"] >= 49
    for ext in ("anim", "usda", "bvh"):
        formats.write(tmp_path / f"mix.{ext}", perf)
    assert usd.validate(tmp_path / "mix.usda") == []
    r = CliRunner().invoke(cli, ["info", str(tmp_path / "mix.anim"), "--json"])
    info = json.loads(r.output)
    assert info["groups"]["hand_left"]["tracked"] == 1.0
    # the index finger's world bone direction follows the source
    _, ps = mix.world()
    _, pp = perf.world()
    v0 = ps[:, mix.skeleton.index("mixamorig:LeftHandIndex2")] - ps[:, mix.skeleton.index("mixamorig:LeftHandIndex1")]
    v1 = pp[:, sk.index("IndexPIPLeft")] - pp[:, sk.index("IndexMCPLeft")]
    cos = np.sum(v0 * v1, -1) / np.linalg.norm(v0, axis=-1) / np.linalg.norm(v1, axis=-1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 1e-4


@pytest.mark.parametrize("name,convention", [("bvhpy_test_mocapbank.bvh", "biovision"), ("bvhio_example.bvh", "biovision"),
                                             ("bvhtoolbox_walk01.bvh", "cmu"), ("pymo_AV_8Walk.bvh", "cmu")])
def test_conventions_are_recognised(name, convention):
    m = formats.read(BVH / name)
    conv, mapping = canonical_names(m.skeleton)
    assert conv == convention
    names = set(mapping.values())
    assert {"SpineBase", "HipLeft", "KneeRight", "ShoulderLeft", "ElbowRight", "Head"} <= names
    out = retarget(m, skeletons.performer())
    assert np.all(np.isfinite(out.rotations))


def test_names_normalise_and_synonyms():
    assert normalise("mixamorig:LeftArm") == "leftarm" and normalise("Bip01_L_Thigh") == "lthigh"
    sk = skeletons.kinect_v2()
    names = ("Bip01 Pelvis", "Bip01 L Thigh", "Bip01 L Calf", "Bip01 R Thigh", "Bip01 R Calf")

    biped = Skeleton(names, [-1, 0, 1, 0, 3], np.array([[0, 1, 0], [0.1, 0, 0], [0, -0.4, 0], [-0.1, 0, 0], [0, -0.4, 0]]),
                     rot.identity(5))
    _, mapping = canonical_names(biped)
    assert mapping == {0: "SpineBase", 1: "HipLeft", 2: "KneeLeft", 3: "HipRight", 4: "KneeRight"}
    assert tpose(sk, canonical_names(sk)[1]).is_tpose


def test_kinect_and_gltf_targets(tmp_path):
    cmu = formats.read(BVH / "assimp_01_01.bvh").slice(0, 1.0)
    k = retarget(cmu, skeletons.kinect_v2())
    assert len(k.skeleton) == 25 and np.all(np.isfinite(k.rotations))
    gltf = tmp_path / "rig.gltf"
    nodes = [
        {"name": "Armature", "children": [1]},
        {"name": "Hips", "translation": [0, 0.95, 0], "children": [2, 4, 6]},
        {"name": "Spine", "translation": [0, 0.25, 0], "children": [3]},
        {"name": "Head", "translation": [0, 0.45, 0]},
        {"name": "LeftUpLeg", "translation": [0.1, 0, 0], "children": [5]},
        {"name": "LeftLeg", "translation": [0, -0.45, 0], "children": [8]},
        {"name": "RightUpLeg", "translation": [-0.1, 0, 0], "children": [7]},
        {"name": "RightLeg", "translation": [0, -0.45, 0], "children": [9]},
        {"name": "LeftFoot", "translation": [0, -0.45, 0]},
        {"name": "RightFoot", "translation": [0, -0.45, 0]},
    ]
    gltf.write_text(json.dumps({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": nodes}))
    sk, _ = load_target(str(gltf))
    assert set(sk.names) == {n["name"] for n in nodes}
    out = retarget(cmu, sk)
    wp = out.world()[1][0]  # CMU's first frame is its rest: spine straight up
    np.testing.assert_allclose(wp[sk.index("Head")] - wp[sk.index("Hips")], [0, 0.7, 0], atol=0.05)
    formats.write(tmp_path / "rig.usda", out)
    assert usd.validate(tmp_path / "rig.usda") == []


def test_cli_retarget_convert_to_anim_and_user_map(tmp_path):
    runner = CliRunner()
    r = runner.invoke(cli, ["convert", str(BVH / "bvhtoolbox_walk01.bvh"), str(tmp_path / "w.anim")])
    assert r.exit_code == 0, r.output
    assert "retargeted onto the thesis performer" in r.output
    assert formats.read(tmp_path / "w.anim").frames == 101
    jmap = tmp_path / "map.json"
    jmap.write_text(json.dumps({"Hips": "SpineBase", "Nope": "Head"}))
    r = runner.invoke(cli, ["retarget", str(BVH / "bvhtoolbox_walk01.bvh"), "--to", "performer", "-o",
                            str(tmp_path / "m.usdc"), "--map", str(jmap)])
    assert r.exit_code == 2 and "no joint 'Nope'" in r.output
    r = runner.invoke(cli, ["retarget", str(BVH / "bvhtoolbox_walk01.bvh"), "--to", "nothing", "-o", str(tmp_path / "x.bvh")])
    assert r.exit_code == 2 and "not a built-in skeleton" in r.output
    r = runner.invoke(cli, ["retarget", str(tmp_path / "w.anim"), "--to", str(BVH / "assimp_01_01.bvh"), "-o",
                            str(tmp_path / "cmu.bvh")])
    assert r.exit_code == 0, r.output
    back = formats.read(tmp_path / "cmu.bvh")
    assert back.meta["units"] == "cmu" and len(back.skeleton) == 38  # the target file's layout


CMU_AS = {  # CMU's joints under other rigs' names (mocap's own tables are not used to write these)
    "daz": {"Hips": "hip", "Spine": "abdomen", "Spine1": "chest", "Neck1": "neck", "Head": "head",
            "{S}Shoulder": "{s}Collar", "{S}Arm": "{s}Shldr", "{S}ForeArm": "{s}ForeArm", "{S}Hand": "{s}Hand",
            "{S}UpLeg": "{s}Thigh", "{S}Leg": "{s}Shin", "{S}Foot": "{s}Foot", "{S}ToeBase": "{s}Toe"},
    "makehuman": {"Hips": "hip", "Spine": "spine", "Spine1": "chest", "Neck1": "neck", "Head": "head",
                  "{S}Shoulder": "{l}collar", "{S}Arm": "{l}shoulder", "{S}ForeArm": "{l}elbow",
                  "{S}Hand": "{l}wrist", "{S}UpLeg": "{l}hip", "{S}Leg": "{l}knee", "{S}Foot": "{l}ankle"},
    "unreal": {"Hips": "pelvis", "Spine": "spine_01", "Spine1": "spine_03", "Neck1": "neck_01", "Head": "head",
               "{S}Shoulder": "clavicle_{l}", "{S}Arm": "upperarm_{l}", "{S}ForeArm": "lowerarm_{l}",
               "{S}Hand": "hand_{l}", "{S}UpLeg": "thigh_{l}", "{S}Leg": "calf_{l}", "{S}Foot": "foot_{l}",
               "{S}ToeBase": "ball_{l}"},
    "rigify": {"Hips": "DEF-spine", "Spine": "DEF-spine.001", "Spine1": "DEF-spine.003", "Neck1": "DEF-spine.004",
               "Head": "DEF-spine.006", "{S}Shoulder": "DEF-shoulder.{s}", "{S}Arm": "DEF-upper_arm.{s}",
               "{S}ForeArm": "DEF-forearm.{s}", "{S}Hand": "DEF-hand.{s}", "{S}UpLeg": "DEF-thigh.{s}",
               "{S}Leg": "DEF-shin.{s}", "{S}Foot": "DEF-foot.{s}", "{S}ToeBase": "DEF-toe.{s}"},
    "optitrack": {"Hips": "Hip", "Spine": "Ab", "Spine1": "Chest", "Neck1": "Neck", "Head": "Head",
                  "{S}Shoulder": "{s}Shoulder", "{S}Arm": "{s}UArm", "{S}ForeArm": "{s}FArm", "{S}Hand": "{s}Hand",
                  "{S}UpLeg": "{s}Thigh", "{S}Leg": "{s}Shin", "{S}Foot": "{s}Foot", "{S}ToeBase": "{s}Toe"},
}


def renamed(motion, table):
    names = {}
    for cmu, other in table.items():
        for side in ("Left", "Right"):
            names[cmu.replace("{S}", side)] = other.replace("{s}", side[0]).replace("{l}", side[0].lower())
    new = tuple(names.get(n, f"extra_{n}") for n in motion.skeleton.names)
    return motion.replace(skeleton=motion.skeleton.replace(names=new))


@pytest.mark.parametrize("family", sorted(CMU_AS))
def test_other_rigs_names_retarget_as_cmu_does(family):
    cmu = formats.read(BVH / "assimp_01_01.bvh").slice(0, 3.0)
    expect = retarget(cmu, skeletons.performer())
    got = retarget(renamed(cmu, CMU_AS[family]), skeletons.performer())
    assert got.meta["retarget"]["mapped"] >= 19, got.meta["retarget"]
    sk = got.skeleton
    wr_e, wp_e = expect.world()
    wr_g, wp_g = got.world()
    limbs = [sk.index(f"{j}{s}") for j in ("Shoulder", "Elbow", "Wrist", "Hip", "Knee", "Ankle") for s in ("Left", "Right")]
    np.testing.assert_allclose(wp_g[:, limbs], wp_e[:, limbs], atol=1e-6)
    for upper, mid, lower in (("Shoulder", "Elbow", "Wrist"), ("Hip", "Knee", "Ankle")):  # elbows and knees bend
        a, b, c = (sk.index(f"{j}Left") for j in (upper, mid, lower))
        u, v = wp_g[:, b] - wp_g[:, a], wp_g[:, c] - wp_g[:, b]
        bend = np.degrees(np.arccos(np.clip(np.sum(u * v, -1) / np.linalg.norm(u, axis=-1) / np.linalg.norm(v, axis=-1),
                                            -1, 1)))
        assert bend.max() > 10.0, (family, mid)


def test_bandai_namco_takes_retarget_and_limit(tmp_path):
    from mocap_cli.steps import Limits

    m = formats.read(BVH / "bandai_dataset-2_wave-left-hand_active_011.bvh")
    out = retarget(m, skeletons.performer())
    assert out.meta["retarget"]["mapped"] >= 18
    _, wp = out.world()
    assert 1.2 < np.ptp(wp[0, out.groups["body"], 1]) < 2.1  # a human, standing
    Limits()(out)  # no 'parallel to its bone axis'


def test_a_degenerate_source_is_refused_not_scaled_to_a_giant():
    cmu = formats.read(BVH / "assimp_01_01.bvh").slice(0, 0.5)
    sk = cmu.skeleton
    flat = sk.offsets.copy()
    flat[[sk.index(n) for n in ("LeftLeg", "LeftFoot", "RightLeg", "RightFoot")]] = 0.0
    with pytest.raises(ValueError, match="legs (have no length|do not point away)"):
        retarget(cmu.replace(skeleton=sk.replace(offsets=flat), translations=np.broadcast_to(flat, cmu.translations.shape).copy()),
                 skeletons.performer())


def test_gltf_target_joints_come_from_the_skin(tmp_path):
    """A character as exporters write it: a mesh node and an armature node above the skin's
    joints (the armature turned 90° about X), plus a joint-less helper node."""
    nodes = [
        {"name": "Armature", "rotation": [0.7071068, 0, 0, 0.7071068], "children": [1, 4]},
        {"name": "hips", "translation": [0, 0, 1.0], "children": [2]},
        {"name": "spine", "translation": [0, 0.3, 0], "children": [3]},
        {"name": "head", "translation": [0, 0.5, 0]},
        {"name": "helper_no_joint", "translation": [5, 5, 5]},
        {"name": "Body", "mesh": 0, "skin": 0},
    ]
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 5]}], "nodes": nodes,
           "skins": [{"joints": [1, 2, 3]}], "meshes": [{"primitives": [{"attributes": {}}]}],
           "extensionsUsed": ["KHR_draco_mesh_compression"]}
    body = json.dumps(doc).encode()
    body += b" " * (-len(body) % 4)
    glb = tmp_path / "char.glb"
    glb.write_bytes(b"glTF" + (2).to_bytes(4, "little") + (12 + 8 + len(body)).to_bytes(4, "little")
                    + len(body).to_bytes(4, "little") + b"JSON" + body)
    sk, meta = load_target(str(glb))
    assert sk.names == ("hips", "spine", "head") and list(sk.parents) == [-1, 0, 1]
    _, world = sk.rest_world()
    # +90° about X turns the armature's +Z into -Y and +Y into +Z
    np.testing.assert_allclose(world[0], [0, -1.0, 0], atol=1e-6)
    np.testing.assert_allclose(world[2], [0, -1.0, 0.8], atol=1e-6)


LIMBS = [(f"{a}{s}", f"{b}{s}") for s in ("Left", "Right")
         for a, b in (("Shoulder", "Elbow"), ("Elbow", "Wrist"), ("Hip", "Knee"), ("Knee", "Ankle"))]
# each rig's own upper arm, forearm, thigh and shin: joint names as LIMBS lists them, {s} = side
RIGS = {
    "bvh/mocapnet_daz_cmu_49_04.bvh": ("{s}shoulder", "{s}elbow", "{s}hand", "{s}hip", "{s}knee", "{s}foot"),
    "bvh/mocapnet_daz_friendly_cmu.bvh": ("{s}Shldr", "{s}ForeArm", "{s}Hand", "{s}Thigh", "{s}Shin", "{s}Foot"),
    "bvh/mocapnet_makehuman_default.bvh": ("upperarm01.{S}", "lowerarm01.{S}", "wrist.{S}", "upperleg01.{S}",
                                           "lowerleg01.{S}", "foot.{S}"),
    "usd/pixar_testUsdImagingGLSkeleton_skeleton.usda": ("{S}Arm", "{S}Elbow", "{S}Hand", "{S}Leg", "{S}Knee", "{S}Foot"),
    "bvh/bandai_dataset-1_dash_normal_001.bvh": ("UpperArm_{S}", "LowerArm_{S}", "Hand_{S}", "UpperLeg_{S}",
                                                 "LowerLeg_{S}", "Foot_{S}"),
}


@pytest.mark.parametrize("name", sorted(RIGS))
def test_real_rigs_upper_and_lower_limbs_follow_their_source(name):
    """Files of DAZ/Poser, MakeHuman, Pixar and Bandai-Namco rigs: each of the performer's
    upper arms, forearms, thighs and shins points where the source's own bone between the
    same joints points, in every frame (so elbows and knees bend as the source's do)."""
    src = formats.read(DATA / name)
    sh, el, wr, hi, kn, an = RIGS[name]
    out = retarget(src, skeletons.performer())
    _, ps = src.world()
    _, pp = out.world()
    limbs = []
    for side in ("Left", "Right"):
        own = [n.format(s=side[0].lower(), S=side[0]) for n in (sh, el, wr, hi, kn, an)]
        for (a, b), (c, d) in zip([(f"Shoulder{side}", f"Elbow{side}"), (f"Elbow{side}", f"Wrist{side}"),
                                   (f"Hip{side}", f"Knee{side}"), (f"Knee{side}", f"Ankle{side}")],
                                  [(own[0], own[1]), (own[1], own[2]), (own[3], own[4]), (own[4], own[5])]):
            v0 = ps[:, src.skeleton.index(d)] - ps[:, src.skeleton.index(c)]
            v1 = pp[:, out.skeleton.index(b)] - pp[:, out.skeleton.index(a)]
            cos = np.sum(v0 * v1, -1) / np.linalg.norm(v0, axis=-1) / np.linalg.norm(v1, axis=-1)
            assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 0.01, (a, b, c, d)
            limbs.append(v1)
    assert 1.2 < np.ptp(pp[0, out.groups["body"], 1]) < 2.1  # a human, standing
    if src.frames >= 30:  # elbows and knees move: the angle between upper and lower limb changes
        for upper, lower in zip(limbs[0::2], limbs[1::2]):
            angle = np.degrees(np.arccos(np.clip(np.sum(upper * lower, -1) / np.linalg.norm(upper, axis=-1)
                                                 / np.linalg.norm(lower, axis=-1), -1, 1)))
            assert np.ptp(angle) > 5.0


def test_cli_retargets_a_usd_source(tmp_path):
    """The USD reader's --skeleton option and the target skeleton are different things."""
    src = DATA / "usd" / "pixar_testUsdImagingGLSkeleton_skeleton.usda"
    r = CliRunner().invoke(cli, ["retarget", str(src), "--to", "performer", "-o", str(tmp_path / "p.anim")])
    assert r.exit_code == 0, r.output
    assert formats.read(tmp_path / "p.anim").frames == 3


def _bone_pairs(src, out):
    """(target joint, target child, source joint, source child) for every target bone whose
    two ends both took a source joint's motion, the source child the source joint's own child,
    along chains (a joint with one such child: a branching joint such as the pelvis aligns
    one of its bones, not all, when the rigs' proportions differ)."""
    pairs = {out.skeleton.index(t): src.skeleton.index(s) for t, s in out.meta["retarget"]["pairs"].items()}
    found = []
    for k2, j2 in pairs.items():
        k = out.skeleton.parents[k2]
        while k >= 0 and k not in pairs:
            k = out.skeleton.parents[k]
        if k >= 0:
            j, up = pairs[k], src.skeleton.parents[j2]
            while up >= 0 and up != pairs[k]:
                up = src.skeleton.parents[up]
            if up == j:
                found.append((k, k2, j, j2))
    ends = [k for k, _, _, _ in found]
    direct = [f for f in found if out.skeleton.parents[f[1]] == f[0] and src.skeleton.parents[f[3]] == f[2]]
    return [f for f in direct if ends.count(f[0]) == 1]


@pytest.mark.parametrize("source,target", [
    ("bvh/assimp_01_01.bvh", "performer"),  # CMU's rest: arms 25 degrees down, legs splayed
    ("bvh/assimp_01_01.bvh", "fbx/mixamo_punching_left.fbx"),  # a target with rest rotations of its own
    ("bvh/mocapnet_daz_cmu_49_04.bvh", "performer"),
    ("fbx/mixamo_punching_left.fbx", "bvh/bvhtoolbox_walk01.bvh"),
])
def test_every_bone_between_mapped_joints_points_as_the_sources_does(source, target):
    """Hands, feet, fingers and spine too, not only the long limbs: the world direction of
    every target bone whose ends both took source joints is the source bone's, in every frame."""
    from mocap_cli.targets import load_target

    src = formats.read(DATA / source).slice(0, 3.0)
    sk, meta = load_target(target if target == "performer" else str(DATA / target))
    out = retarget(src, sk, target_meta=meta)
    _, ps = src.world()
    _, pt = out.world()
    pairs = _bone_pairs(src, out)
    assert len(pairs) >= 8
    worst = {}
    for k, k2, j, j2 in pairs:
        v0, v1 = ps[:, j2] - ps[:, j], pt[:, k2] - pt[:, k]
        n0, n1 = np.linalg.norm(v0, axis=-1), np.linalg.norm(v1, axis=-1)
        if n0.min() < 1e-6 or n1.min() < 1e-6:
            continue
        cos = np.sum(v0 * v1, -1) / n0 / n1
        worst[out.skeleton.names[k2]] = float(np.degrees(np.arccos(np.clip(cos, -1, 1))).max())
    bad = {n: round(a, 2) for n, a in worst.items() if a > 1.0}
    assert not bad, bad


def test_a_joint_without_a_bone_of_its_own_keeps_its_parents_turn_into_the_t_pose():
    """A performer whose rest holds the arms 45 degrees down and who has no hand tips: its
    hands have no bone to be turned into the T-pose by, so they turn with their forearms.
    Its rest pose retargeted onto the (T-pose) performer keeps the wrists straight."""
    sk = skeletons.performer()
    keep = [n for n in sk.names if not n.startswith(("HandTip", "Face"))]
    src = skeletons.rest_motion(sk, 2).subset(keep)
    rest = src.skeleton.rest.copy()
    for side, sign in (("Left", -1.0), ("Right", 1.0)):
        rest[src.skeleton.index(f"Shoulder{side}")] = rot.exp(np.array([0.0, 0.0, sign * np.pi / 4]))
    a_pose = src.skeleton.replace(rest=rest)
    src = skeletons.rest_motion(a_pose, 2)
    out = retarget(src, skeletons.performer())
    _, p = out.world()
    sk = out.skeleton
    for side in ("Left", "Right"):
        fore = p[0, sk.index(f"Wrist{side}")] - p[0, sk.index(f"Elbow{side}")]
        hand = p[0, sk.index(f"HandTip{side}")] - p[0, sk.index(f"Hand{side}")]
        down = np.degrees(np.arcsin(-fore[1] / np.linalg.norm(fore)))
        wrist = np.degrees(np.arccos(np.dot(fore, hand) / np.linalg.norm(fore) / np.linalg.norm(hand)))
        assert abs(down - 45.0) < 1.0 and wrist < 1.0, (side, down, wrist)


def test_the_root_path_comes_through_a_turned_top_joint():
    """A source whose hips hang under a turned node (an ``Armature`` a quarter turn about X,
    as Z-up exports have, the hips turned back under it) moves the target's root as the
    hips move in the world: the same path as the source without that node."""
    cmu = formats.read(BVH / "assimp_01_01.bvh").slice(0, 2.0)
    sk = cmu.skeleton
    q = rot.exp(np.array([np.pi / 2, 0.0, 0.0]))
    back = rot.conjugate(q)
    rest = np.concatenate([q[None], sk.rest])
    rest[1] = rot.mul(back, sk.rest[0])
    offsets = np.concatenate([np.zeros((1, 3)), sk.offsets])
    offsets[1] = rot.apply(back, sk.offsets[0])
    parents = np.concatenate([[-1], np.where(sk.parents >= 0, sk.parents + 1, 0)])
    turned = Skeleton(("Armature",) + tuple(sk.names), parents, offsets, rest)
    F = cmu.frames
    rots = np.concatenate([np.broadcast_to(q, (F, 1, 4)), cmu.rotations], axis=1)
    rots[:, 1] = rot.mul(back, cmu.rotations[:, 0])
    trans = np.concatenate([np.zeros((F, 1, 3)), cmu.translations], axis=1)
    trans[:, 1] = rot.apply(back, cmu.translations[:, 0])
    under = Motion(turned, cmu.times, rots, trans)
    np.testing.assert_allclose(under.world()[1][:, 1:], cmu.world()[1], atol=1e-9)  # the same pose in the world
    plain, through = (retarget(m, skeletons.performer()) for m in (cmu, under))
    base = plain.skeleton.index("SpineBase")
    np.testing.assert_allclose(through.world()[1][:, base], plain.world()[1][:, base], atol=1e-6)
