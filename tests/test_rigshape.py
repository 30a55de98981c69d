"""Retargeting rigs of any names: joints mapped by the skeleton's shape, the map shown and
reused, game rigs built in. The truth for a rig's roles is its names read through the
curated name tables (``retarget.canonical_names``), and for a retarget's result the source's
own world bone directions, computed here."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

import formats
from formats import skeletons
from formats.motion import Skeleton
from mocap_cli.cli import cli
from mocap_cli.errors import InputError
from mocap_cli.retarget import canonical_names, joint_roles, retarget
from mocap_cli.rigshape import NotHumanoid, by_shape
from mocap_cli.targets import load_target
from tests.conftest import DATA

CMU = DATA / "bvh" / "assimp_01_01.bvh"
MIXAMO = DATA / "fbx" / "mixamo_punching_left.fbx"
CESIUM = DATA / "gltf" / "khronos_cesiumman_skeleton.gltf"
FOX = DATA / "gltf" / "khronos_fox_skeleton.gltf"
LIMB_ROLES = [f"{j}{s}" for s in ("Left", "Right") for j in ("Shoulder", "Elbow", "Wrist", "Hip", "Knee", "Ankle")]
LIMBS = [(f"{a}{s}", f"{b}{s}") for s in ("Left", "Right")
         for a, b in (("Shoulder", "Elbow"), ("Elbow", "Wrist"), ("Hip", "Knee"), ("Knee", "Ankle"))]


def mocap(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def meaningless(skeleton: Skeleton) -> Skeleton:
    """The rig with its joints named j000... in a shuffled order: the names say nothing."""
    ids = np.random.default_rng(len(skeleton)).permutation(len(skeleton))
    return skeleton.replace(names=tuple(f"j{i:03d}" for i in ids))


def named_roles(skeleton: Skeleton) -> dict[str, int]:
    return {c: j for j, c in canonical_names(skeleton)[1].items()}


DETAIL_ROLES = ["SpineBase", "SpineShoulder", "Neck", "Head", "ClavicleLeft", "ClavicleRight", "FootLeft", "FootRight",
                "HandLeft", "HandTipLeft", "ThumbLeft", "ThumbMCPLeft", "ThumbIPLeft",
                *(f"{f}{k}{s}" for f in ("Index", "Middle", "Ring", "Little") for k in ("MCP", "PIP", "DIP")
                  for s in ("Left", "Right"))]
AMBIGUOUS = {  # roles the name tables give to another joint than the shape for a stated reason
    "bvh/assimp_01_01.bvh": ("Neck",),  # two neck joints: the table names the upper one
    "unity": ("SpineShoulder",), "vrm": ("SpineShoulder",),  # the tables name Chest; the arms hang from UpperChest
    "ue5": ("SpineShoulder",),  # the table names spine_03 (UE4's chest); UE5's clavicles hang from spine_05
    "performer": ("HandTipLeft",),  # a lone tip joint beside five fingers: no shape tells it
}


@pytest.mark.parametrize("rig", ["bvh/assimp_01_01.bvh", "fbx/mixamo_punching_left.fbx", "bvh/mocapnet_daz_cmu_49_04.bvh",
                                 "bvh/mocapnet_makehuman_default.bvh", "bvh/bvhtoolbox_walk01.bvh",
                                 "blender/blender_walk01_export.glb", "usd/pixar_testUsdImagingGLSkeleton_skeleton.usda",
                                 "bvh/bandai_dataset-1_walk_normal_001.bvh", "kinect_v2", "performer", "mixamo", "unity",
                                 "vrm", "ue5", "smpl"])
def test_the_shape_finds_the_limbs_the_names_say(rig):
    """Every arm and leg joint the rig's names give, the shape alone finds at the same joint
    (Bandai's rest has every bone along one axis: its first frame shows the shape)."""
    sk, meta = load_target(rig if "/" not in rig else str(DATA / rig))
    truth = named_roles(sk)
    pose = meta.get("shape_pose")
    try:
        shape = by_shape(sk)
    except NotHumanoid:
        shape = by_shape(sk, pose)
    found = {c: j for j, c in shape.roles.items()}
    wanted = [r for r in LIMB_ROLES + DETAIL_ROLES if r in truth and r not in AMBIGUOUS.get(rig, ())]
    assert len(wanted) >= 17
    wrong = {r: (sk.names[found[r]] if r in found else None, sk.names[truth[r]]) for r in wanted
             if found.get(r) != truth[r]}
    assert not wrong, wrong


def test_a_measured_skeleton_with_unequal_sides_maps_by_its_shape(tmp_path):
    """A Kinect recording solved onto the performer has bones measured from the person: its
    arms differ left to right by centimetres. Renamed, its shape still gives every limb."""
    r = mocap("solve", DATA / "kinect" / "ntu_S001C001P001R001A001.skeleton", "--no-feet", "-o", tmp_path / "ntu.bvh")
    assert r.exit_code == 0, r.output
    sk = formats.read(tmp_path / "ntu.bvh").skeleton
    arms = [np.linalg.norm(sk.offsets[sk.index(f"Wrist{s}")]) for s in ("Left", "Right")]
    assert abs(arms[0] - arms[1]) > 0.01  # a forearm of each side, measured
    found = {c: j for j, c in by_shape(meaningless(sk)).roles.items()}
    assert all(found[r] == sk.index(r) for r in LIMB_ROLES + ["SpineBase", "SpineShoulder"])


def test_two_pairs_of_limbs_on_one_joint_are_no_humanoid():
    star = Skeleton(("c", "a0", "a1", "b0", "b1", "c0", "c1", "d0", "d1"), np.array([-1, 0, 1, 0, 3, 0, 5, 0, 7]),
                    np.array([[0, 1, 0], [0.3, 0, 0], [0.3, 0, 0], [-0.3, 0, 0], [-0.3, 0, 0], [0, 0, 0.3], [0, 0, 0.3],
                              [0, 0, -0.3], [0, 0, -0.3]], dtype=float), np.tile([1.0, 0, 0, 0], (9, 1)))
    with pytest.raises(NotHumanoid, match="not joined by a spine"):
        by_shape(star)


def test_a_pair_is_sure_when_no_other_joints_fit_and_not_when_twist_joints_compete():
    sure = by_shape(load_target(str(CESIUM))[0])  # three joints an arm: no other choice
    assert min(sure.confidence.values()) >= 0.9
    makehuman = load_target(str(DATA / "bvh" / "mocapnet_makehuman_default.bvh"))[0]
    shape = by_shape(makehuman)  # shoulder01, upperarm01 and upperarm02 all start the upper arm
    upper = next(j for j, c in shape.roles.items() if c == "ShoulderLeft")
    assert shape.confidence[upper] < 0.6


def limb_errors(source, out, out_roles: dict[str, int]) -> dict:
    """Median over frames of the angle between each limb in ``source`` (found by its names)
    and in ``out`` (at ``out_roles``), degrees."""
    src = named_roles(source.skeleton)
    _, p0 = source.world()
    _, p1 = out.world()
    errors = {}
    for a, b in LIMBS:
        d0 = p0[:, src[b]] - p0[:, src[a]]
        d1 = p1[:, out_roles[b]] - p1[:, out_roles[a]]
        cos = np.sum(d0 * d1, -1) / np.linalg.norm(d0, axis=-1) / np.linalg.norm(d1, axis=-1)
        errors[f"{a}-{b}"] = float(np.median(np.degrees(np.arccos(np.clip(cos, -1, 1)))))
    return errors


@pytest.mark.parametrize("target", [MIXAMO, CESIUM, DATA / "bvh" / "mocapnet_daz_friendly_cmu.bvh", "smpl"])
def test_rigs_of_meaningless_names_retarget_every_limb_within_5_degrees(target):
    cmu = formats.read(CMU).slice(0, 6.0)
    blind_source = cmu.replace(skeleton=meaningless(cmu.skeleton))
    sk, meta = load_target(str(target))
    blind = meaningless(sk)
    out = retarget(blind_source, blind, target_meta=meta)
    # the target's limbs where its original names put them (CesiumMan has none: where the named CMU run puts them)
    truth = named_roles(sk) if target != CESIUM else None
    if truth is None:
        by_names = retarget(cmu, sk, target_meta=meta)
        truth = {role: sk.index(name) for name, role in by_names.meta["retarget"]["roles"].items()}
    errors = limb_errors(cmu, out, {r: truth[r] for r in LIMB_ROLES})
    print(f"{target}: limb direction error, median over frames: " +
          ", ".join(f"{k} {v:.2f}" for k, v in errors.items()))
    assert max(errors.values()) <= 5.0, errors


def test_left_and_right_come_from_where_the_toes_point_not_from_names_that_lie():
    cmu = formats.read(CMU).slice(0, 3.0)
    swap = {"Left": "Right", "Right": "Left", "LHip": "RHip", "RHip": "LHip", "LFing": "RFing", "RFing": "LFing",
            "LThu": "RThu", "RThu": "LThu"}
    lying = tuple(next((n.replace(a, b, 1) for a, b in swap.items() if n.startswith(a)), n) for n in cmu.skeleton.names)
    assert lying[cmu.skeleton.index("LeftArm")] == "RightArm"
    out = retarget(cmu.replace(skeleton=cmu.skeleton.replace(names=lying)), skeletons.performer(face=False))
    perf = out.skeleton
    errors = limb_errors(cmu, out, {r: perf.index(r) for r in LIMB_ROLES})
    assert max(errors.values()) < 1.0, errors  # the performer's left arm moves as CMU's geometric left arm


def crab() -> Skeleton:
    """A body with four pairs of legs and two claws, all on one joint."""
    names, parents, offsets = ["body"], [-1], [[0.0, 0.3, 0.0]]
    for k in range(5):
        for sign in (1, -1):
            top = len(names)
            names += [f"leg{k}{'ab'[sign < 0]}{i}" for i in range(3)]
            parents += [0, top, top + 1]
            offsets += [[sign * 0.1, 0.0, 0.1 * k - 0.2], [sign * 0.15, 0.05, 0.0], [sign * 0.1, -0.3, 0.0]]
    return Skeleton(tuple(names), np.array(parents), np.array(offsets), np.tile([1.0, 0, 0, 0], (len(names), 1)))


def hand() -> Skeleton:
    """A hand alone: a wrist and five fingers of three joints."""
    names, parents, offsets = ["wrist"], [-1], [[0.0, 0.0, 0.0]]
    for k, (x, z) in enumerate([(0.03, 0.03), (0.09, 0.02), (0.095, 0.0), (0.09, -0.02), (0.08, -0.04)]):
        top = len(names)
        names += [f"f{k}_{i}" for i in range(3)]
        parents += [0, top, top + 1]
        offsets += [[x, 0.0, z], [0.04, 0.0, 0.0], [0.03, 0.0, 0.0]]
    return Skeleton(tuple(names), np.array(parents), np.array(offsets), np.tile([1.0, 0, 0, 0], (len(names), 1)))


@pytest.mark.parametrize("rig", ["gltf/khronos_fox_skeleton.gltf", "fbx/ufbx_blender_279_sausage_7400_binary.fbx",
                                 "fbx/ufbx_maya_mixed_inherit_mode_7700_ascii.fbx", "usd/pixar_testUsdImagingGLUsdSkel_arm.usda",
                                 "gltf/assimp_quad_skin.glb", "bvh/fairmotion_sinusoidal.bvh", "crab", "hand"])
def test_every_non_humanoid_is_refused_in_one_line_never_mis_mapped(rig, tmp_path):
    if rig in ("crab", "hand"):
        sk = crab() if rig == "crab" else hand()
        path = tmp_path / f"{rig}.bvh"
        formats.write(path, skeletons.rest_motion(sk, 2))
    else:
        path = DATA / rig
    r = mocap("retarget", CMU, "--to", path, "-o", tmp_path / "out.bvh")
    lines = r.output.strip().splitlines()
    assert r.exit_code == 2 and len(lines) == 1, r.output
    assert lines[0].startswith("error: ") and "the target is not a humanoid" in lines[0] and "--map" in lines[0]
    assert not (tmp_path / "out.bvh").exists()
    r = mocap("retarget", path, "--to", "performer", "-o", tmp_path / "out.bvh")
    assert r.exit_code == 2 and "the source is not a humanoid" in r.output


def test_a_quadruped_retargets_with_a_map(tmp_path):
    pairs = {"Hips": "b_Hip_01", "Spine": "b_Spine01_02", "Spine1": "b_Spine02_03", "Neck": "b_Neck_04",
             "Head": "b_Head_05", "LeftArm": "b_LeftUpperArm_09", "LeftForeArm": "b_LeftForeArm_010",
             "RightArm": "b_RightUpperArm_06", "RightForeArm": "b_RightForeArm_07", "LeftUpLeg": "b_LeftLeg01_015",
             "LeftLeg": "b_LeftLeg02_016", "RightUpLeg": "b_RightLeg01_019", "RightLeg": "b_RightLeg02_020"}
    (tmp_path / "fox.json").write_text(json.dumps(pairs))
    r = mocap("retarget", CMU, "--to", FOX, "--map", tmp_path / "fox.json", "-o", tmp_path / "fox.glb")
    assert r.exit_code == 0, r.output
    out = formats.read(tmp_path / "fox.glb")
    assert "mapped 13 of 24" in r.output and out.frames == formats.read(CMU).frames


def degenerate_rest_rig(tmp_path):
    """Bandai-Namco's rig (every bone of its rest along one axis, so no shape shows) with
    meaningless names, written as a one-frame rest take: neither shape nor names map it."""
    bandai = formats.read(DATA / "bvh" / "bandai_dataset-1_walk_normal_001.bvh")
    rest = skeletons.rest_motion(bandai.skeleton, 1)
    named = tmp_path / "bandai_rest.bvh"
    formats.write(named, rest)
    blind = tmp_path / "blind_rest.bvh"
    formats.write(blind, rest.replace(skeleton=meaningless(bandai.skeleton)))
    return bandai.skeleton, named, blind


def test_a_joint_map_onto_a_target_of_unknown_names_retargets_as_the_named_target(tmp_path):
    """``--map`` pairs reach the target side: the T-pose correction and the leg ratio use them."""
    sk, named, blind = degenerate_rest_rig(tmp_path)
    with pytest.raises(InputError, match="the target is not a humanoid"):
        retarget(formats.read(CMU), *load_target(str(blind))[:1])
    blind_names = formats.read(blind).skeleton.names
    cmu = formats.read(CMU).slice(0, 6.0)
    reference = retarget(cmu, *load_target(str(named))[:1])  # CMU onto the named Bandai rig, by names
    user_map = {s: blind_names[sk.index(t)] for t, s in reference.meta["retarget"]["pairs"].items()}
    out = retarget(cmu, formats.read(blind).skeleton, user_map)
    assert out.meta["retarget"]["hip_ratio"] == pytest.approx(reference.meta["retarget"]["hip_ratio"], rel=1e-9)
    _, p0 = reference.world()
    _, p1 = out.world()
    d = []
    for j in range(len(sk)):
        p = sk.parents[j]
        if p >= 0 and np.linalg.norm(sk.offsets[j]) > 1e-6:
            a, b = p0[:, j] - p0[:, p], p1[:, j] - p1[:, p]
            cos = np.sum(a * b, -1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
            d.append(np.degrees(np.arccos(np.clip(cos, -1, 1))).max())
    print(f"--map onto the renamed Bandai rig: largest bone direction difference {max(d):.2e} deg")
    assert max(d) <= 2.0, max(d)


def test_the_written_map_read_back_gives_the_same_output_byte_for_byte(tmp_path):
    blind = tmp_path / "blind.bvh"
    cmu = formats.read(CMU).slice(0, 4.0)
    formats.write(blind, cmu.replace(skeleton=meaningless(cmu.skeleton)))
    for ext in ("bvh", "usda"):
        r = mocap("retarget", blind, "--to", CESIUM, "-o", tmp_path / f"a.{ext}", "--map-out", tmp_path / f"map_{ext}.json")
        assert r.exit_code == 0, r.output
        assert "mapped 19 of 19 target joints" in r.output and "confidence:" in r.output
        doc = json.loads((tmp_path / f"map_{ext}.json").read_text())
        assert len(doc["joints"]) == 19 and set(doc["confidence"]) == set(doc["joints"])
        r = mocap("retarget", blind, "--to", CESIUM, "-o", tmp_path / f"b.{ext}", "--map", tmp_path / f"map_{ext}.json")
        assert r.exit_code == 0, r.output
        assert (tmp_path / f"a.{ext}").read_bytes() == (tmp_path / f"b.{ext}").read_bytes()
    r = mocap("retarget", blind, "--to", CESIUM, "-o", tmp_path / "c.bvh", "--map-out", tmp_path / "map_bvh.json")
    assert r.exit_code == 2 and "exists" in r.output and not (tmp_path / "c.bvh").exists()


def test_retarget_says_what_it_could_not_map_and_reports_how_the_result_follows(tmp_path):
    r = mocap("retarget", CMU, "--to", "ue5", "-o", tmp_path / "ue5.bvh", "--report")
    assert r.exit_code == 0, r.output
    assert "not mapped (kept at rest):" in r.output and "ik_hand_gun" in r.output
    limbs = [line for line in r.output.splitlines() if line.startswith(("upper arm", "forearm", "thigh", "shin"))]
    assert len(limbs) == 8 and all(float(line.split()[-2].rstrip("°")) < 0.01 for line in limbs), limbs
    assert "standing feet slide" in r.output and "WristLeft" in r.output


GAME_RIGS = {
    "mixamo": (["mixamorig:Hips", "mixamorig:LeftArm", "mixamorig:LeftHandIndex1", "mixamorig:RightToeBase"], 0.01),
    "unity": (["Hips", "UpperChest", "LeftUpperArm", "LeftIndexProximal", "RightToes", "LeftEye"], 1.0),
    "vrm": (["hips", "upperChest", "leftUpperArm", "leftThumbMetacarpal", "rightToes", "leftEye"], 1.0),
    "ue5": (["root", "pelvis", "spine_05", "upperarm_l", "index_metacarpal_l", "ball_r", "ik_hand_gun"], 0.01),
    "smpl": (["pelvis", "left_hip", "spine3", "left_collar", "right_hand"], 1.0),
}


@pytest.mark.parametrize("rig", list(GAME_RIGS))
def test_game_rigs_are_built_in_targets_in_their_own_conventions(rig, tmp_path):
    import ufbx

    names, metres_per_unit = GAME_RIGS[rig]
    r = mocap("retarget", CMU, "--to", rig, "-o", tmp_path / "out.fbx", "--report")
    assert r.exit_code == 0, r.output
    limbs = [line for line in r.output.splitlines() if line.startswith(("upper arm", "forearm", "thigh", "shin"))]
    assert len(limbs) == 8 and all(float(line.split()[-2].rstrip("°")) < 0.01 for line in limbs), limbs
    scene = ufbx.load_file(str(tmp_path / "out.fbx"))
    assert scene.settings.unit_meters == pytest.approx(metres_per_unit)
    nodes = {n.name: n for n in scene.nodes}
    assert set(names) <= set(nodes)
    sk = skeletons.BUILTIN[rig]()
    pelvis = next(n for n in names if n in ("mixamorig:Hips", "Hips", "hips", "pelvis"))
    _, wp = sk.rest_world()
    assert wp[sk.index(pelvis), 1] == pytest.approx(0.98, abs=0.02)  # standing on y = 0, metres in memory
    left = next(n for n in names if "Arm" in n or "upperarm" in n or "collar" in n)
    assert wp[sk.index(left), 0] > 0.05  # the rig's left is +X: it faces +Z
    if rig == "smpl":
        assert len(sk) == 24 and sk.names[:3] == ("pelvis", "left_hip", "right_hip")  # SMPL's own order
    if rig == "ue5":  # arms 45 degrees down; the root on the floor
        arm = wp[sk.index("hand_l")] - wp[sk.index("upperarm_l")]
        assert np.degrees(np.arctan2(-arm[1], arm[0])) == pytest.approx(45.0, abs=1.0)
        assert wp[sk.index("root"), 1] == 0.0
    assert joint_roles(sk).not_humanoid is None


def test_batch_retargets_onto_a_game_rig(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    (src / "walk.bvh").write_bytes(CMU.read_bytes())
    r = mocap("batch", src, "-o", tmp_path / "out", "--retarget", "mixamo", "--format", "fbx")
    assert r.exit_code == 0, r.output
    out = formats.read(tmp_path / "out" / "walk.fbx")
    assert "mixamorig:LeftForeArm" in out.skeleton.names and out.meta["units"] == "cm"


def test_feet_find_the_legs_of_a_rig_of_meaningless_names(tmp_path):
    from mocap_cli.feet import feet

    walk = formats.read(DATA / "bvh" / "bvhtoolbox_walk01.bvh")
    named = feet(walk)
    blind = feet(walk.replace(skeleton=meaningless(walk.skeleton)))
    np.testing.assert_allclose(blind.world()[1], named.world()[1], atol=1e-9)
    assert blind.meta["feet"]["after"]["slide_cm_s"] < blind.meta["feet"]["before"]["slide_cm_s"]
