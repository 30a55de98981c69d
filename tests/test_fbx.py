"""FBX: what mocap writes is posed by ufbx (an independent FBX loader, run in a child
process) as mocap's own forward kinematics poses the source; files of Mixamo, Blender,
Maya, MotionBuilder and 3ds Max read as ufbx poses them; every transform feature of the
FBX SDK's formula (rotation orders, pre/post rotation, pivots and offsets, inherit types,
templates, axis systems, units) checked against ufbx on a scene built here."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import formats
from formats import fbx, fbx_curves, fbx_nodes
from formats.fbx_nodes import Int64, Node
from tests.conftest import DATA

CMU = DATA / "bvh" / "assimp_01_01.bvh"
ORACLE = Path(__file__).with_name("ufbx_oracle.py")
OTHER_TOOLS = sorted((DATA / "fbx").glob("*.fbx")) + [DATA / "blender" / "blender_walk01_export.fbx"]


def ufbx_scene(path, times, take=None) -> dict:
    """ufbx's world positions of every node at ``times`` (seconds), in metres and in the
    axes X right, Y up, Z front (from ufbx's own reading of the file's axes and unit)."""
    args = [sys.executable, str(ORACLE), str(path), json.dumps([float(t) for t in times])] + ([take] if take else [])
    out = json.loads(subprocess.run(args, capture_output=True, text=True, check=True, timeout=120).stdout)
    rows = []
    for a in out["axes"]:  # ufbx's enum: +X -X +Y -Y +Z -Z
        v = np.zeros(3)
        v[a // 2] = -1.0 if a % 2 else 1.0
        rows.append(v)
    out["positions"] = np.array(out["frames"]) * out["unit_meters"] @ np.array(rows).T
    return out


def assert_poses_as_ufbx(path, motion, frames, take=None, tolerance=1e-4):
    """World positions of every joint of ``motion`` (read from or written to ``path``) at
    ``frames`` equal ufbx's, within ``tolerance`` of the skeleton's size."""
    u = ufbx_scene(path, motion.times[frames], take)
    names = u["names"]
    joints = [j for j, n in enumerate(motion.skeleton.names) if names.count(n) == 1]
    assert len(joints) == len(motion.skeleton)  # every joint is a node ufbx names alike
    theirs = u["positions"][:, [names.index(motion.skeleton.names[j]) for j in joints]]
    _, ours = motion.world()
    size = max(motion.skeleton.height(), 1e-3)
    np.testing.assert_allclose(ours[frames][:, joints], theirs, atol=tolerance * size)
    return u


def test_written_fbx_is_posed_by_ufbx_as_the_source(tmp_path):
    m = formats.read(CMU)
    formats.write(tmp_path / "c.fbx", m)
    u = assert_poses_as_ufbx(tmp_path / "c.fbx", m, [0, m.frames // 2, m.frames - 1])
    assert u["fps"] == 120.0 and u["unit_meters"] == 1.0
    data = (tmp_path / "c.fbx").read_bytes()
    version, nodes = fbx_nodes.parse(data)
    assert version == 7400
    curves = [n for n in {n.name: n for n in nodes}["Objects"].children if n.name == "AnimationCurve"]
    times = curves[0].value("KeyTime")
    assert len(times) == m.frames and np.all(times == np.round(m.times * fbx_curves.TICKS))
    assert b"KeyTime" in data and data.count(b"x\x01") >= len(curves)  # arrays zlib-compressed, as real exporters do


def test_face_landmarks_are_null_models_with_translation_curves_and_irregular_times_stay(take, tmp_path):
    formats.write(tmp_path / "t.fbx", take)
    assert_poses_as_ufbx(tmp_path / "t.fbx", take, [0, take.frames // 2, take.frames - 1])
    scene = fbx.load(tmp_path / "t.fbx")
    face = set(take.skeleton.names[j] for j in take.groups["face"])
    kinds = {o[1]: o[2] for o in scene.objects.values() if o[0] == "Model"}
    assert {kinds[n] for n in face} == {"Null"} and kinds["SpineBase"] == "LimbNode"
    moved = {scene.objects[parent][1] for kind, _, parent, prop in scene.links if prop == "Lcl Translation"}
    landmarks = {take.skeleton.names[j] for j in take.groups["face"] if np.ptp(take.translations[:, j], axis=0).max() > 0}
    assert len(landmarks) > 60 and landmarks <= moved
    back = formats.read(tmp_path / "t.fbx")
    assert back.skeleton.names == take.skeleton.names  # names kept exactly
    assert {k: sorted(v.tolist()) for k, v in back.groups.items()} == {k: sorted(v.tolist()) for k, v in take.groups.items()}
    np.testing.assert_allclose(back.times, take.times, atol=1e-9)  # irregular stays irregular (ticks)
    np.testing.assert_allclose(back.world()[1], take.world()[1], atol=1e-5)
    assert not back.is_regular()


@pytest.mark.parametrize("path", OTHER_TOOLS, ids=lambda p: p.name)
def test_files_of_other_tools_read_as_ufbx_poses_them(path):
    m = formats.read(path)
    frames = sorted({0, m.frames // 3, m.frames // 2, m.frames - 1})
    assert_poses_as_ufbx(path, m, frames, m.meta["take"])


def test_mixamo_take_units_rate_and_names():
    m = formats.read(DATA / "fbx" / "mixamo_punching_left.fbx")
    assert m.meta["units"] == "cm" and m.meta["up_axis"] == "y" and m.fps == 60.0 and m.frames == 52
    assert m.skeleton.names[0] == "mixamorig:Hips" and len(m.skeleton) == 65
    assert 1.6 < m.skeleton.height() < 2.1  # a human in metres
    head, foot = m.skeleton.index("mixamorig:Head"), m.skeleton.index("mixamorig:LeftFoot")
    _, w = m.world()
    assert np.all(w[:, head, 1] - w[:, foot, 1] > 1.2)
    given = formats.read(DATA / "fbx" / "mixamo_punching_left.fbx", units=0.001, up="z")  # --units, --up
    assert given.meta["unit_reason"] == "given" and given.meta["up_axis"] == "z"
    assert given.skeleton.height() == pytest.approx(m.skeleton.height() / 10)


def test_takes_are_chosen_by_name(tmp_path):
    path = DATA / "fbx" / "ufbx_blender_279_sausage_7400_binary.fbx"
    first = formats.read(path)
    takes = first.meta["takes"]
    assert len(takes) == 3
    for name in takes:
        m = formats.read(path, take=name)
        assert m.meta["take"] == name
        assert_poses_as_ufbx(path, m, [0, m.frames // 2, m.frames - 1], name)
    with pytest.raises(formats.FormatError, match="no take named 'nope'.*" + takes[0]):
        formats.read(path, take="nope")


# -- every transform feature, against ufbx -------------------------------------------------


def _p(name, kind, *values):
    return Node("P", [name, kind, "", "A", *values])


C = fbx_curves
# per curve, each key's interpolation and tangents: linear, cubic (auto, time-independent auto, user,
# weighted, clamped), constant and constant-next
FLAGSETS = ([C.LINEAR, C.CUBIC, C.CONSTANT, C.LINEAR],
            [C.CUBIC | C.TIME_INDEPENDENT, C.CUBIC, C.CUBIC | C.CLAMP_PROGRESSIVE, C.CUBIC],
            [C.CUBIC | C.TANGENT_USER, C.CUBIC | C.TANGENT_USER | C.WEIGHTED_RIGHT | C.WEIGHTED_NEXT_LEFT,
             C.CONSTANT | C.CONSTANT_NEXT, C.CUBIC | C.WEIGHTED_RIGHT],
            [C.CUBIC | C.CLAMP, C.CUBIC | C.WEIGHTED_NEXT_LEFT, C.CUBIC, C.LINEAR])


def _curve(oid, keys, values, flags, rng):
    """An AnimationCurve with per-key flags, slopes (or auto biases, some past 500 %) and
    tangent weights packed as the SDK packs them (two 16-bit ten-thousandths as a float's bits)."""
    weights = (rng.integers(1000, 6000, len(flags)) | (rng.integers(1000, 6000, len(flags)) << 16)).astype("<u4")
    data = np.zeros((len(flags), 4), dtype="<f4")
    data[:, 0] = rng.choice([-650.0, -560.0, -120.0, 0.0, 35.0, 240.0, 560.0, 700.0], len(flags))
    data[:, 1] = rng.uniform(-60, 60, len(flags))
    data[:, 2] = weights.view("<f4")
    return Node("AnimationCurve", [Int64(oid), "\x00\x01AnimCurve", ""], [
        Node("Default", [float(values[0])]), Node("KeyVer", [4008]),
        Node("KeyTime", [np.array(keys, dtype="<i8")]), Node("KeyValueFloat", [np.array(values, dtype="<f4")]),
        Node("KeyAttrFlags", [np.array(flags, dtype="<i4")]),
        Node("KeyAttrDataFloat", [data.reshape(-1)]),
        Node("KeyAttrRefCount", [np.ones(len(flags), dtype="<i4")])])


def feature_scene(axes, unit_cm):
    """A chain of five models, each with its own rotation order, pre/post rotation, pivots,
    offsets, non-uniform scale and inherit type, one taking its order from the template and
    one with RotationActive off (ufbx applies its order and pre/post rotation all the same);
    keyed rotation (every kind of key in ``FLAGSETS``) and
    translation; ``axes`` (coord, up, front as signed 1-based axes) and the unit."""
    ticks = fbx_curves.TICKS // 30
    models, links, objects = [], [], []
    rng = np.random.default_rng(3)
    for j in range(5):
        oid = 100 + j
        props = [_p("Lcl Translation", "Lcl Translation", *map(float, rng.uniform(-20, 20, 3))),
                 _p("Lcl Rotation", "Lcl Rotation", *map(float, rng.uniform(-90, 90, 3))),
                 _p("Lcl Scaling", "Lcl Scaling", *map(float, rng.uniform(0.6, 1.5, 3))),
                 _p("PreRotation", "Vector3D", *map(float, rng.uniform(-60, 60, 3))),
                 _p("PostRotation", "Vector3D", *map(float, rng.uniform(-60, 60, 3))),
                 _p("RotationPivot", "Vector3D", *map(float, rng.uniform(-3, 3, 3))),
                 _p("RotationOffset", "Vector3D", *map(float, rng.uniform(-3, 3, 3))),
                 _p("ScalingPivot", "Vector3D", *map(float, rng.uniform(-3, 3, 3))),
                 _p("ScalingOffset", "Vector3D", *map(float, rng.uniform(-3, 3, 3))),
                 _p("InheritType", "enum", [1, 0, 2, 1, 0][j])]
        if j != 2:
            props.append(_p("RotationOrder", "enum", [0, 1, None, 3, 5][j]))
        if j == 4:
            props.append(_p("RotationActive", "bool", 0))
        models.append(Node("Model", [Int64(oid), f"joint{j}\x00\x01Model", "LimbNode"],
                           [Node("Version", [232]), Node("Properties70", [], props)]))
        links.append(Node("C", ["OO", Int64(oid), Int64(100 + j - 1 if j else 0)]))
    keys = [0, 7 * ticks, 20 * ticks, 30 * ticks]  # unequal spans, so one-sided slopes differ
    objects += [Node("AnimationStack", [Int64(900), "bend\x00\x01AnimStack", ""]),
                Node("AnimationLayer", [Int64(901), "Base\x00\x01AnimLayer", ""])]
    links.append(Node("C", ["OO", Int64(901), Int64(900)]))
    cid = 1000
    for j in range(5):
        for what, prop, scale in (("R", "Lcl Rotation", 70.0), ("T", "Lcl Translation", 8.0)):
            node = cid
            cid += 1
            objects.append(Node("AnimationCurveNode", [Int64(node), f"{what}\x00\x01AnimCurveNode", ""]))
            links += [Node("C", ["OO", Int64(node), Int64(901)]), Node("C", ["OP", Int64(node), Int64(100 + j), prop])]
            for i, a in enumerate("XYZ"):
                values = rng.uniform(-scale, scale, len(keys))
                if (j + i) % 2:  # keys equal to their neighbours: clamped keys flatten there
                    values[1] = values[2]
                    values[0] = values[1] if (j + i) % 4 == 3 else values[0]
                objects.append(_curve(cid, keys, values, FLAGSETS[(j + i) % len(FLAGSETS)], rng))
                links.append(Node("C", ["OP", Int64(cid), Int64(node), f"d|{a}"]))
                cid += 1
    (c, cs), (u, us), (f, fs) = [(abs(a) - 1, 1 if a > 0 else -1) for a in axes]
    settings = [Node("P", ["UpAxis", "int", "Integer", "", u]), Node("P", ["UpAxisSign", "int", "Integer", "", us]),
                Node("P", ["FrontAxis", "int", "Integer", "", f]),
                Node("P", ["FrontAxisSign", "int", "Integer", "", fs]),
                Node("P", ["CoordAxis", "int", "Integer", "", c]),
                Node("P", ["CoordAxisSign", "int", "Integer", "", cs]),
                Node("P", ["UnitScaleFactor", "double", "Number", "", float(unit_cm)]),
                Node("P", ["TimeMode", "enum", "", "", 6])]
    template = Node("ObjectType", ["Model"], [Node("Count", [5]), Node("PropertyTemplate", ["FbxNode"], [
        Node("Properties70", [], [Node("P", ["RotationOrder", "enum", "", "", 4]),
                                  Node("P", ["RotationActive", "bool", "", "", 1])])])])
    return [Node("FBXHeaderExtension", [], [Node("FBXHeaderVersion", [1003]), Node("FBXVersion", [7400])]),
            Node("GlobalSettings", [], [Node("Version", [1000]), Node("Properties70", [], settings)]),
            Node("Definitions", [], [Node("Version", [100]), template]),
            Node("Objects", [], models + objects), Node("Connections", [], links)]


@pytest.mark.parametrize("axes, unit", [((1, 2, 3), 1.0), ((1, 3, -2), 100.0), ((-2, 1, 3), 2.54), ((1, 2, -3), 1.0)],
                         ids=["y-up-cm", "z-up-m", "x-up-inch", "left-handed"])
def test_every_transform_feature_poses_as_ufbx_poses_it(tmp_path, axes, unit):
    path = tmp_path / "features.fbx"
    path.write_bytes(fbx_nodes.encode_binary(feature_scene(axes, unit), 7400, fbx.FOOTER_CODE))
    m = formats.read(path)
    assert m.frames == 31 and m.fps == 30.0  # keys at frames 0, 7, 20 and 30, sampled on the 30 fps grid
    assert_poses_as_ufbx(path, m, list(range(0, 31, 3)))
    assert m.meta["units"] == {1.0: "cm", 100.0: "m", 2.54: "in"}[unit]


# -- bad files -------------------------------------------------------------------------------


def test_bad_fbx_files_are_one_line_and_nothing_is_written(tmp_path):
    m = formats.read(CMU).slice(0, 0.5)
    formats.write(tmp_path / "a.fbx", m)
    data = (tmp_path / "a.fbx").read_bytes()
    (tmp_path / "cut.fbx").write_bytes(data[: len(data) // 2])
    at = data.index(b"KeyValueFloat")
    flip = bytearray(data)
    flip[at + 40:at + 60] = b"\xff" * 20  # inside a zlib stream
    (tmp_path / "zlib.fbx").write_bytes(bytes(flip))
    (tmp_path / "text.fbx").write_text("; FBX 7.4.0 project file\nObjects:  {\n\tModel: 1, \"Model::a\", \"Null\" {\n")
    (tmp_path / "junk.fbx").write_bytes(b"\x00" * 64)
    for name, says in [("cut.fbx", "cut off"), ("zlib.fbx", "does not decompress|unknown|not a readable"),
                       ("text.fbx", "a '}' is missing"), ("junk.fbx", "not an FBX file")]:
        with pytest.raises(formats.FormatError, match=says) as e:
            formats.read(tmp_path / name)
        assert str(e.value).startswith(str(tmp_path / name)) and "\n" not in str(e.value)
    r = subprocess.run([sys.executable, "-m", "mocap_cli.cli", "convert", str(tmp_path / "cut.fbx"),
                        str(tmp_path / "out.bvh")], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and r.stderr.startswith("error: ")
    assert not (tmp_path / "out.bvh").exists()


def test_ascii_errors_name_the_line(tmp_path):
    (tmp_path / "bad.fbx").write_text("; FBX 7.4.0 project file\nObjects:  {\n\tModel: 1, \"Model::a\", \"Null\" {\n"
                                      "\t\tVersion: @@@\n\t}\n}\n")
    with pytest.raises(formats.FormatError, match="unexpected text") as e:
        formats.read(tmp_path / "bad.fbx")
    assert e.value.line == 4 and str(e.value).startswith(f"{tmp_path / 'bad.fbx'}:4: ")


# -- through the commands ------------------------------------------------------------------


def mocap(*args):
    from click.testing import CliRunner

    from mocap_cli.cli import cli

    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_readme_commands_usd_to_fbx_mixamo_to_bvh_and_view(tmp_path):
    usd = tmp_path / "take.usda"
    assert mocap("convert", CMU, usd).exit_code == 0
    r = mocap("convert", usd, tmp_path / "take.fbx")
    assert r.exit_code == 0, r.output
    m = formats.read(tmp_path / "take.fbx")
    assert_poses_as_ufbx(tmp_path / "take.fbx", m, [0, m.frames - 1])
    np.testing.assert_allclose(m.world()[1], formats.read(usd).world()[1], atol=1e-5)
    r = mocap("convert", DATA / "fbx" / "mixamo_punching_left.fbx", tmp_path / "take.bvh")
    assert r.exit_code == 0, r.output
    src, bvh = formats.read(DATA / "fbx" / "mixamo_punching_left.fbx"), formats.read(tmp_path / "take.bvh")
    assert bvh.skeleton.names == src.skeleton.names and bvh.frames == 52 and bvh.fps == 60.0
    np.testing.assert_allclose(bvh.world()[1], src.world()[1], atol=1e-5)
    r = mocap("view", tmp_path / "take.fbx", "-o", tmp_path / "take.html")
    assert r.exit_code == 0, r.output
    info = json.loads(mocap("info", tmp_path / "take.fbx", "--json").output)
    assert info["format"] == "fbx" and info["joints"] == 38 and info["take"] == "take"  # named after take.usda
    from tests.test_view import embedded

    data, positions = embedded(tmp_path / "take.html")
    np.testing.assert_allclose(positions, m.world()[1], atol=1e-5)  # the page holds the FBX's own poses


def test_retarget_onto_an_fbx_character_and_batch_to_fbx(tmp_path):
    character = DATA / "fbx" / "mixamo_punching_left.fbx"
    r = mocap("retarget", CMU, "--to", character, "-o", tmp_path / "on_mixamo.fbx")
    assert r.exit_code == 0, r.output
    out = formats.read(tmp_path / "on_mixamo.fbx")
    target = formats.read(character).skeleton
    assert out.skeleton.names == target.names and out.frames == 2752
    np.testing.assert_allclose(out.skeleton.offsets, target.offsets, atol=1e-6)  # the character's own bones
    assert_poses_as_ufbx(tmp_path / "on_mixamo.fbx", out, [0, 1000, 2751])
    src = tmp_path / "src"
    src.mkdir()
    for name in ("bvhtoolbox_walk01.bvh", "fairmotion_sinusoidal.bvh"):
        (src / name).write_bytes((DATA / "bvh" / name).read_bytes())
    r = mocap("batch", src, "-o", tmp_path / "out", "--format", "fbx", "--jobs", "1")
    assert r.exit_code == 0, r.output
    for name in ("bvhtoolbox_walk01", "fairmotion_sinusoidal"):
        m = formats.read(tmp_path / "out" / f"{name}.fbx")
        np.testing.assert_allclose(m.world()[1], formats.read(src / f"{name}.bvh").world()[1], atol=1e-5)
