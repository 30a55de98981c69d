"""glTF/GLB: checked by the Khronos glTF-Validator and by an evaluator written here from
the glTF 2.0 specification (not our reader), then read back."""

import base64
import json
import os
import re
import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

import formats
from formats import gltf
from formats import rotations as rot
from tests.conftest import DATA

CMU = DATA / "bvh" / "assimp_01_01.bvh"


@pytest.fixture(scope="session")
def validator(tmp_path_factory):
    """The Khronos glTF-Validator (npm ``gltf-validator``), installed for the session."""
    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.skip("node and npm are needed for the Khronos glTF-Validator")
    version = "2.0.0-dev.3.10"
    where = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "mocap" / f"gltf-validator-{version}"
    if not (where / "node_modules" / "gltf-validator").is_dir():  # installed once, kept for later runs
        try:
            where.mkdir(parents=True, exist_ok=True)
        except OSError:
            where = tmp_path_factory.mktemp("gltf-validator")
        subprocess.run(["npm", "install", "--silent", "--prefix", str(where), f"gltf-validator@{version}"], check=True,
                       capture_output=True, timeout=300)
    script = where / "validate.js"
    script.write_text(
        "const v = require('gltf-validator'); const fs = require('fs'); const path = require('path');\n"
        "const file = process.argv[2];\n"
        "v.validateBytes(new Uint8Array(fs.readFileSync(file)), {uri: path.basename(file)})\n"
        "  .then(r => console.log(JSON.stringify(r.issues)));\n")

    def run(path):
        out = subprocess.run(["node", str(script), str(path)], check=True, capture_output=True, text=True,
                             cwd=where, timeout=120)
        return json.loads(out.stdout)

    return run


def spec_world_positions(path, frames, rest: bool = False):
    """World joint positions at key ``frames`` of the first animation, by the glTF spec:
    node = T * R * S (column vectors), world = parent world * node; accessors read from the
    GLB binary chunk with struct. ``rest``: the nodes' own TRS, no animation."""
    data = path.read_bytes()
    magic, _, _ = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF"
    jlen, _ = struct.unpack_from("<II", data, 12)
    doc = json.loads(data[20:20 + jlen])
    blen, _ = struct.unpack_from("<II", data, 20 + jlen)
    binary = data[28 + jlen:28 + jlen + blen]

    def floats(i):
        acc = doc["accessors"][i]
        view = doc["bufferViews"][acc["bufferView"]]
        n = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc["type"]]
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        return np.array(struct.unpack_from(f"<{acc['count'] * n}f", binary, start)).reshape(acc["count"], n)

    nodes = doc["nodes"]
    anim = doc["animations"][0]
    keyed = {} if rest else {(c["target"]["node"], c["target"]["path"]): floats(anim["samplers"][c["sampler"]]["output"])
                             for c in anim["channels"]}

    def local(i, f):
        x, y, z, w = keyed[(i, "rotation")][f] if (i, "rotation") in keyed else nodes[i].get("rotation", [0, 0, 0, 1])
        t = keyed[(i, "translation")][f] if (i, "translation") in keyed else nodes[i].get("translation", [0, 0, 0])
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]) / (x * x + y * y + z * z + w * w)
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = r, t
        return m

    out = {}
    for f in frames:
        world = {}

        def walk(i, parent):
            world[i] = parent @ local(i, f)
            for c in nodes[i].get("children", []):
                walk(c, world[i])

        for root in doc["scenes"][doc.get("scene", 0)]["nodes"]:
            walk(root, np.eye(4))
        out[f] = {nodes[i].get("name"): m[:3, 3] for i, m in world.items()}
    return out


def test_glb_validates_and_poses_as_the_spec_says(tmp_path, validator):
    m = formats.read(CMU).slice(0, 5.0)
    path = tmp_path / "cmu.glb"
    formats.write(path, m)
    issues = validator(path)
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]
    frames = [0, m.frames // 2, m.frames - 1]
    truth = spec_world_positions(path, frames)
    _, wp = m.world()
    size = m.skeleton.height()
    for f in frames:
        got = np.array([truth[f][n] for n in m.skeleton.names])
        np.testing.assert_allclose(got, wp[f], atol=1e-4 * size)
    doc = gltf.load(path)[0]
    assert doc["meshes"][0]["name"] == "mannequin" and len(doc["skins"][0]["joints"]) == len(m.skeleton)


def test_gltf_json_and_glb_read_back_with_the_take_s_own_times(take, tmp_path, validator):
    for ext in ("gltf", "glb"):
        path = tmp_path / f"t.{ext}"
        formats.write(path, take, mesh=ext == "glb")
        assert validator(path)["numErrors"] == 0
        back = formats.read(path)
        assert back.skeleton.names == take.skeleton.names
        np.testing.assert_allclose(back.times, take.times, atol=1e-6)  # irregular stays irregular
        np.testing.assert_allclose(back.world()[1], take.world()[1], atol=1e-5)
    cmu = formats.read(CMU).slice(0, 2.0)
    formats.write(tmp_path / "c.glb", cmu)
    back = formats.read(tmp_path / "c.glb")
    assert back.fps == cmu.fps and back.is_regular()  # float32 key times of a regular rate come back exact


def test_bad_gltf_files_are_one_line(tmp_path):
    m = formats.read(CMU).slice(0, 1.0)
    formats.write(tmp_path / "a.glb", m)
    data = (tmp_path / "a.glb").read_bytes()
    (tmp_path / "cut.glb").write_bytes(data[: len(data) // 2])
    (tmp_path / "junk.glb").write_bytes(b"glTF" + b"\x00" * 30)
    formats.write(tmp_path / "b.gltf", m)
    doc = json.loads((tmp_path / "b.gltf").read_text())
    doc["buffers"][0]["uri"] = "missing.bin"
    (tmp_path / "nobin.gltf").write_text(json.dumps(doc))
    for name, says in [("cut.glb", "cut off"), ("junk.glb", "not a readable glTF"), ("nobin.gltf", "missing")]:
        with pytest.raises(formats.FormatError, match=says) as e:
            formats.read(tmp_path / name)
        assert str(e.value).startswith(str(tmp_path / name)) and "\n" not in str(e.value)


def test_channels_at_their_own_times_step_keys_and_sparse_accessors(tmp_path):
    """A hand-made file: a root under an armature node turned 90° about X, its translation
    keyed at 0, 1, 2 s (a sparse accessor replaces the last value) and its rotation keyed
    at 0.5 and 1.5 s with STEP; read at the union of the times."""
    f32 = lambda a: np.asarray(a, dtype=np.float32).tobytes()  # noqa: E731
    t_keys, t_vals = f32([0, 1, 2]), f32([[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    r_keys = f32([0.5, 1.5])
    r_vals = f32([[0, 0, 0, 1], [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)]])  # 0 then 90° about Z
    sp_idx, sp_val = np.asarray([2], dtype=np.uint32).tobytes(), f32([[5, 0, 0]])
    blob = t_keys + t_vals + r_keys + r_vals + sp_idx + sp_val
    offs = np.cumsum([0] + [len(b) for b in (t_keys, t_vals, r_keys, r_vals, sp_idx, sp_val)]).tolist()
    views = [{"buffer": 0, "byteOffset": offs[i], "byteLength": offs[i + 1] - offs[i]} for i in range(6)]
    acc = [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "SCALAR"},
           {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3",
            "sparse": {"count": 1, "indices": {"bufferView": 4, "componentType": 5125},
                       "values": {"bufferView": 5}}},
           {"bufferView": 2, "componentType": 5126, "count": 2, "type": "SCALAR"},
           {"bufferView": 3, "componentType": 5126, "count": 2, "type": "VEC4"}]
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
           "nodes": [{"name": "Armature", "rotation": [np.sin(np.pi / 4), 0, 0, np.cos(np.pi / 4)], "children": [1]},
                     {"name": "root", "children": [2]}, {"name": "tip", "translation": [0, 1, 0]}],
           "skins": [{"joints": [1, 2]}], "accessors": acc, "bufferViews": views,
           "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                        + __import__("base64").b64encode(blob).decode()}],
           "animations": [{"samplers": [{"input": 0, "output": 1}, {"input": 2, "output": 3, "interpolation": "STEP"}],
                           "channels": [{"sampler": 0, "target": {"node": 1, "path": "translation"}},
                                        {"sampler": 1, "target": {"node": 1, "path": "rotation"}}]}]}
    path = tmp_path / "hand.gltf"
    path.write_text(json.dumps(doc))
    m = formats.read(path)
    np.testing.assert_allclose(m.times, [0, 0.5, 1, 1.5, 2])
    _, wp = m.world()
    root, tip = m.skeleton.index("root"), m.skeleton.index("tip")
    np.testing.assert_allclose(wp[:, root, 0], [0, 0.5, 1, 3, 5], atol=1e-6)  # linear; the sparse 5 at 2 s
    # the armature turns the tip's +Y to +Z; the STEP rotation (90° about Z, from 1.5 s) turns it to -X first
    np.testing.assert_allclose(wp[:, tip] - wp[:, root], [[0, 0, 1], [0, 0, 1], [0, 0, 1], [-1, 0, 0], [-1, 0, 0]],
                               atol=1e-6)


def test_mutated_gltf_files_raise_format_error_or_read(tmp_path):
    """Damage anywhere in a .gltf or .glb (bytes deleted, inserted, replaced, cut, repeated):
    one FormatError line naming the file, or a whole motion; never another exception."""
    from tests.test_bad_input import mutate

    m = formats.read(DATA / "bvh" / "bvhio_example.bvh")
    for ext in ("gltf", "glb"):
        formats.write(tmp_path / f"s.{ext}", m, mesh=False)
        source = (tmp_path / f"s.{ext}").read_bytes()
        for seed in range(300):
            path = tmp_path / f"m.{ext}"
            path.write_bytes(mutate(source, seed, 1 + seed % 4))
            try:
                back = formats.read(path)
            except formats.FormatError as e:
                assert str(e).startswith(str(path)) and "\n" not in str(e)
            else:
                assert np.isfinite(back.rotations).all() and np.isfinite(back.translations).all()
                assert np.all(np.diff(back.times) > 0)


def test_a_skin_of_several_roots_is_written_under_one_common_root(tmp_path, validator):
    """assimp's quad skin: ten root joints under a scaled armature; what mocap writes of it
    validates (SKIN_NO_COMMON_ROOT before) and poses the joints where the source has them."""
    src = DATA / "gltf" / "assimp_quad_skin.glb"
    m = formats.read(src)
    assert (m.skeleton.parents < 0).sum() == 10
    for ext in ("glb", "gltf"):
        formats.write(tmp_path / f"q.{ext}", m)
        issues = validator(tmp_path / f"q.{ext}")
        assert issues["numErrors"] == 0, issues["messages"][:5]
        back = formats.read(tmp_path / f"q.{ext}")
        assert back.skeleton.names == m.skeleton.names
        np.testing.assert_allclose(back.world()[1], m.world()[1], atol=1e-6)
    doc = gltf.load(tmp_path / "q.glb")[0]
    top = doc["skins"][0]["skeleton"]
    assert top not in doc["skins"][0]["joints"] and sorted(doc["nodes"][top]["children"]) == list(range(10))


INTERNALS = ("' object", "NoneType", "subscriptable", "unpack", "not supported between", "operand", "unhashable",
             "inhomogeneous", "list indices", "could not convert", "an integer is required", "cannot be interpreted")


def test_a_document_breaking_the_schema_is_named_where_never_in_python_words(tmp_path):
    """Values of the wrong kind put anywhere mocap reads (an index that is a string, a list
    where a number goes, a negative count): one line saying where and what was expected."""
    import random

    m = formats.read(DATA / "bvh" / "bvhio_example.bvh")
    formats.write(tmp_path / "s.gltf", m, mesh=False)
    source = json.loads((tmp_path / "s.gltf").read_text())

    def places(x, at=()):
        if isinstance(x, dict):
            for k, v in x.items():
                if k != "uri":
                    yield from places(v, at + (k,))
        elif isinstance(x, list) and x and not all(isinstance(v, (int, float)) for v in x):
            for i, v in enumerate(x[:3]):
                yield from places(v, at + (i,))
        else:
            yield at

    every = list(places(source))
    wrong = ["x", -1, 10 ** 12, [1, 2], None, 1.5, {"a": 1}, True, [], 0]
    rng = random.Random(0)
    refused = 0
    for seed in range(600):
        doc = json.loads(json.dumps(source))
        for _ in range(1 + seed % 2):
            at = rng.choice(every)
            node = doc
            for k in at[:-1]:
                node = node[k]
            node[at[-1]] = rng.choice(wrong)
        path = tmp_path / "m.gltf"
        path.write_text(json.dumps(doc))
        try:
            formats.read(path)
        except formats.FormatError as e:
            refused += 1
            assert not any(w in e.message for w in INTERNALS), e.message
            assert not re.search(r"a required (?!')", e.message), e.message  # a KeyError of a value, not a key
    assert refused > 400


def _doc(nodes, skin_joints, accessors=(), samplers=(), channels=(), blob=b""):
    doc = {"asset": {"version": "2.0"}, "nodes": nodes, "skins": [{"joints": skin_joints}], "scenes": [{"nodes": [0]}]}
    if blob:
        doc["buffers"] = [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                           + base64.b64encode(blob).decode()}]
        doc["bufferViews"] = [{"buffer": 0, "byteOffset": o, "byteLength": n} for o, n in accessors]
        doc["accessors"] = []
    return doc


def test_node_matrices_are_column_major_as_the_specification_says(tmp_path):
    """A root joint whose matrix turns 90 degrees about Z and moves (1, 2, 3), its child one up:
    the child stands at R (0, 1, 0) + (1, 2, 3) = (0, 2, 3)."""
    column_major = [0, 1, 0, 0, -1, 0, 0, 0, 0, 0, 1, 0, 1, 2, 3, 1]  # columns: x' = +y, y' = -x, t = (1,2,3)
    nodes = [{"name": "root", "matrix": column_major, "children": [1]}, {"name": "child", "translation": [0, 1, 0]}]
    (tmp_path / "m.gltf").write_text(json.dumps(_doc(nodes, [0, 1])))
    _, wp = formats.read(tmp_path / "m.gltf").world()
    np.testing.assert_allclose(wp[0, 0], [1, 2, 3], atol=1e-9)
    np.testing.assert_allclose(wp[0, 1], [0, 2, 3], atol=1e-9)


def test_cubic_spline_keys_are_the_values_between_their_tangents(tmp_path):
    times = np.array([0.0, 1.0], np.float32)
    triples = np.array([[100, 100, 100], [0.1, 0.2, 0.3], [-50, -50, -50],  # in-tangent, value, out-tangent
                        [7, 7, 7], [0.4, 0.5, 0.6], [9, 9, 9]], np.float32)
    blob = times.tobytes() + triples.tobytes()
    nodes = [{"name": "root", "children": [1]}, {"name": "child", "translation": [0, 1, 0]}]
    doc = _doc(nodes, [0, 1], accessors=[(0, 8), (8, 72)], blob=blob)
    doc["accessors"] = [{"bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR"},
                        {"bufferView": 1, "componentType": 5126, "count": 6, "type": "VEC3"}]
    doc["animations"] = [{"samplers": [{"input": 0, "output": 1, "interpolation": "CUBICSPLINE"}],
                          "channels": [{"sampler": 0, "target": {"node": 1, "path": "translation"}}]}]
    (tmp_path / "c.gltf").write_text(json.dumps(doc))
    m = formats.read(tmp_path / "c.gltf")
    np.testing.assert_allclose(m.translations[:, 1], [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]], atol=1e-6)


def test_rest_rotations_are_written_as_the_specification_orders_them(tmp_path, validator):
    """Mixamo's rig holds rest rotations that are not the identity: the GLB mocap writes of it
    poses every joint where its source stands, by the spec's own evaluation (x, y, z, w)."""
    m = formats.read(DATA / "fbx" / "mixamo_punching_left.fbx")
    assert np.max(rot.angle(m.skeleton.rest)) > 0.1
    path = tmp_path / "mixamo.glb"
    formats.write(path, m)
    assert validator(path)["numErrors"] == 0
    frames = [0, m.frames - 1]
    truth = spec_world_positions(path, frames)
    _, wp = m.world()
    for f in frames:
        got = np.array([truth[f][n] for n in m.skeleton.names])
        np.testing.assert_allclose(got, wp[f], atol=1e-4 * m.skeleton.height())
    at_rest = spec_world_positions(path, [0], rest=True)[0]  # what a viewer shows of the nodes themselves
    _, rest_pos = m.skeleton.rest_world()
    got = np.array([at_rest[n] for n in m.skeleton.names])
    np.testing.assert_allclose(got, rest_pos, atol=1e-4 * m.skeleton.height())
