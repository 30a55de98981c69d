"""A generator of files made to hurt: each case builds, in a folder of its own, a file
that tries to read outside its folder, hang mocap or cost memory out of proportion to
its size. Every file is written byte by byte here (JSON, FBX records, stream frames),
never by mocap's own writers, so a reader's fault cannot hide in a writer's.

The folder layout of every case::

    base/secret.txt      a planted secret, outside the case's folder
    base/case/<file>     the hostile file (and what it names beside it)

``CASES`` maps a case name to ``(builder, expected words of the error, commands)``;
``build(name, base)`` makes it and returns the path to give mocap.
"""

from __future__ import annotations

import base64
import json
import os
import struct
import zlib
from pathlib import Path

import numpy as np

SECRET = b"MOCAP-PLANTED-SECRET-0123456789abcdef"  # ASCII: every 4 bytes read as float32 are finite
SECRET_ENV = "MOCAP_PLANTED_SECRET"


def plant(base: Path) -> Path:
    secret = base / "secret.txt"
    secret.write_bytes(SECRET * 4)
    return secret


# -- glTF, as JSON written here ----------------------------------------------------------


def _gltf(buffers: list[dict], extra_nodes=None, accessors=None, channels=None, samplers=None,
          views=None) -> dict:
    """A two-joint skin under an armature node, one rotation and one translation channel.
    Buffer 0 holds times (0, 1) and two rotations; the translation reads 24 bytes of
    buffer 1 (the hostile one) as two float3."""
    data = np.array([0, 1], np.float32).tobytes() + np.array([[0, 0, 0, 1], [0, 0.38, 0, 0.92]], np.float32).tobytes()
    doc = {
        "asset": {"version": "2.0"},
        "nodes": [{"name": "armature", "children": [1]}, {"name": "hips", "children": [2], "translation": [0, 1, 0]},
                  {"name": "spine", "translation": [0, 0.5, 0]}] + (extra_nodes or []),
        "skins": [{"joints": [1, 2]}],
        "buffers": [{"byteLength": len(data), "uri": "data:application/octet-stream;base64,"
                     + base64.b64encode(data).decode()}] + buffers,
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 8}, {"buffer": 0, "byteOffset": 8, "byteLength": 32},
                        {"buffer": 1, "byteOffset": 0, "byteLength": 24}] + (views or []),
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [1]},
                      {"bufferView": 1, "componentType": 5126, "count": 2, "type": "VEC4"},
                      {"bufferView": 2, "componentType": 5126, "count": 2, "type": "VEC3"}] + (accessors or []),
        "animations": [{"samplers": [{"input": 0, "output": 1}, {"input": 0, "output": 2}] + (samplers or []),
                        "channels": [{"sampler": 0, "target": {"node": 2, "path": "rotation"}},
                                     {"sampler": 1, "target": {"node": 1, "path": "translation"}}] + (channels or [])}],
    }
    return doc


def _write_json(path: Path, doc) -> Path:
    path.write_text(json.dumps(doc))
    return path


def gltf_buffer_uri(uri_of):
    """A glTF whose second buffer's uri is ``uri_of(case folder, secret)``."""
    def build(case: Path, secret: Path) -> Path:
        return _write_json(case / "hostile.gltf", _gltf([{"byteLength": 24, "uri": uri_of(case, secret)}]))
    return build


def gltf_symlinked_buffer(case: Path, secret: Path) -> Path:
    os.symlink(secret, case / "buffer.bin")
    return _write_json(case / "hostile.gltf", _gltf([{"byteLength": 24, "uri": "buffer.bin"}]))


def _inside(case: Path) -> dict:
    (case / "fine.bin").write_bytes(np.zeros(6, np.float32).tobytes())
    return {"byteLength": 24, "uri": "fine.bin"}


def gltf_node_cycle(case: Path, secret: Path) -> Path:
    doc = _gltf([_inside(case)], extra_nodes=[{"name": "loop", "children": [0]}])
    doc["nodes"][0]["children"] = [1, 3]  # armature -> loop -> armature, above the skin's joints
    return _write_json(case / "hostile.gltf", doc)


def gltf_own_child(case: Path, secret: Path) -> Path:
    doc = _gltf([_inside(case)])
    doc["nodes"][0]["children"] = [0, 1]
    return _write_json(case / "hostile.gltf", doc)


def gltf_huge_count(case: Path, secret: Path) -> Path:
    doc = _gltf([_inside(case)])
    doc["accessors"][2]["count"] = 10 ** 10
    return _write_json(case / "hostile.gltf", doc)


def gltf_huge_bufferless(case: Path, secret: Path) -> Path:
    doc = _gltf([_inside(case)])
    doc["accessors"][2] = {"componentType": 5126, "count": 10 ** 10, "type": "VEC3"}  # all zeros, by the spec
    return _write_json(case / "hostile.gltf", doc)


def gltf_aliased_accessors(case: Path, secret: Path) -> Path:
    """One 4 MB view of increasing times read by 2,000 accessors: 16 GB decoded if each is."""
    n = 1 << 20
    (case / "times.bin").write_bytes(np.arange(n, dtype=np.float32).tobytes() + bytes(12 * n))
    doc = _gltf([{"byteLength": 16 * n, "uri": "times.bin"}])
    doc["bufferViews"] += [{"buffer": 1, "byteOffset": 0, "byteLength": 4 * n},
                           {"buffer": 1, "byteOffset": 4 * n, "byteLength": 12 * n}]
    first = len(doc["accessors"])
    doc["accessors"].append({"bufferView": 4, "componentType": 5126, "count": n, "type": "VEC3"})
    for _ in range(2000):
        doc["accessors"].append({"bufferView": 3, "componentType": 5126, "count": n, "type": "SCALAR"})
        doc["animations"][0]["samplers"].append({"input": len(doc["accessors"]) - 1, "output": first})
        doc["animations"][0]["channels"].append({"sampler": len(doc["animations"][0]["samplers"]) - 1,
                                                 "target": {"node": 1, "path": "translation"}})
    return _write_json(case / "hostile.gltf", doc)


def gltf_sparse_times(case: Path, secret: Path) -> Path:
    """3,000 joints, each keyed at its own 400 times: 1.2 M keys, but 3.6 G samples to fill."""
    J, K = 3000, 400
    times = (np.arange(J * K, dtype=np.float32).reshape(J, K) + 1)
    rot = np.tile(np.array([0, 0, 0, 1], np.float32), (K, 1))
    blob = times.tobytes() + rot.tobytes()
    (case / "keys.bin").write_bytes(blob)
    nodes = [{"name": f"j{j}", **({"children": list(range(1, J))} if j == 0 else {})} for j in range(J)]
    doc = {"asset": {"version": "2.0"}, "nodes": nodes, "skins": [{"joints": list(range(J))}],
           "buffers": [{"byteLength": len(blob), "uri": "keys.bin"}], "bufferViews": [], "accessors": [],
           "animations": [{"samplers": [], "channels": []}]}
    doc["bufferViews"].append({"buffer": 0, "byteOffset": J * K * 4, "byteLength": K * 16})
    doc["accessors"].append({"bufferView": 0, "componentType": 5126, "count": K, "type": "VEC4"})
    for j in range(J):
        doc["bufferViews"].append({"buffer": 0, "byteOffset": j * K * 4, "byteLength": K * 4})
        doc["accessors"].append({"bufferView": j + 1, "componentType": 5126, "count": K, "type": "SCALAR"})
        doc["animations"][0]["samplers"].append({"input": j + 1, "output": 0})
        doc["animations"][0]["channels"].append({"sampler": j, "target": {"node": j, "path": "rotation"}})
    return _write_json(case / "hostile.gltf", doc)


def gltf_deep_chain(case: Path, secret: Path) -> Path:
    """100,000 joints, each the child of the one before."""
    J = 100_000
    nodes = [{"name": f"j{j}", "translation": [0, 0.01, 0], **({"children": [j + 1]} if j + 1 < J else {})}
             for j in range(J)]
    return _write_json(case / "hostile.gltf", {"asset": {"version": "2.0"}, "nodes": nodes,
                                               "skins": [{"joints": list(range(J))}]})


def gltf_deep_json(case: Path, secret: Path) -> Path:
    (case / "hostile.gltf").write_text('{"asset": {"version": "2.0"}, "nodes": ' + "[" * 100_000 + "]" * 100_000 + "}")
    return case / "hostile.gltf"


def _glb(json_bytes: bytes, bin_bytes: bytes, json_len=None, bin_len=None) -> bytes:
    json_bytes += b" " * (-len(json_bytes) % 4)
    jl = len(json_bytes) if json_len is None else json_len
    bl = len(bin_bytes) if bin_len is None else bin_len
    body = struct.pack("<II", jl, 0x4E4F534A) + json_bytes + struct.pack("<II", bl, 0x004E4942) + bin_bytes
    return b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body


def glb_chunk_length(which: str):
    def build(case: Path, secret: Path) -> Path:
        doc = _gltf([{"byteLength": 24}])
        data = bytes(24)
        js = json.dumps(doc).encode()
        raw = _glb(js, data, json_len=0xFFFFFF00) if which == "json" else _glb(js, data, bin_len=0xFFFFFF00)
        (case / "hostile.glb").write_bytes(raw)
        return case / "hostile.glb"
    return build


# -- FBX, records written here ---------------------------------------------------------------


def _fbx_record(name: bytes, props: bytes = b"", nprops: int = 0, children: list[bytes] | None = None,
                at: int = 0) -> bytes:
    """One FBX 7.4 node record at file offset ``at`` (end offsets are absolute)."""
    inner = b""
    start = at + 13 + len(name) + len(props)
    for c in children or []:
        inner += _relocate(c, start + len(inner))
    if children:
        inner += bytes(13)
    end = start + len(inner)
    return struct.pack("<IIIB", end, nprops, len(props), len(name)) + name + props + inner


def _relocate(record: bytes, at: int) -> bytes:
    """A record built at offset 0, moved to ``at`` (every end offset in it shifted)."""
    out = bytearray(record)
    todo = [(0, len(out))]  # (first record of a list, where the list ends)
    while todo:
        pos, limit = todo.pop()
        while pos < limit:
            end, _, plen, nlen = struct.unpack_from("<IIIB", out, pos)
            if end == 0:  # the null record closing a list
                break
            struct.pack_into("<I", out, pos, end + at)
            todo.append((pos + 13 + nlen + plen, end))
            pos = end
    return bytes(out)


def _fbx_file(records: list[bytes]) -> bytes:
    head = b"Kaydara FBX Binary  \x00\x1a\x00" + struct.pack("<I", 7400)
    body = b""
    for r in records:
        body += _relocate(r, len(head) + len(body))
    return head + body + bytes(13) + bytes(16) + struct.pack("<I", 7400) + bytes(120) + \
        bytes.fromhex("f85a8c6adef5d97eece90ce3758f290b")


def _zlib_zeros(nbytes: int) -> bytes:
    z, chunk, out = zlib.compressobj(9), bytes(1 << 22), []
    for _ in range(nbytes // len(chunk)):
        out.append(z.compress(chunk))
    return b"".join(out) + z.flush()


def _fbx_props(*values) -> tuple[bytes, int]:
    """FBX values: int as L (int64), str as S, bytes as an already encoded array."""
    out = b""
    for v in values:
        if isinstance(v, int):
            out += b"L" + struct.pack("<q", v)
        elif isinstance(v, str):
            out += b"S" + struct.pack("<I", len(v.encode())) + v.encode()
        else:
            out += v
    return out, len(values)


def _fbx_node(name: str, *values, children=None) -> bytes:
    props, n = _fbx_props(*values)
    return _fbx_record(name.encode(), props, n, children)


def _fbx_array(kind: str, values: np.ndarray) -> bytes:
    raw = values.tobytes()
    return kind.encode() + struct.pack("<III", len(values), 0, len(raw)) + raw


def fbx_zlib_bomb(where: str, nbytes: int = 256 << 20):
    """A scene of one bone keyed by one curve, and ``nbytes`` of zeros zlib'd into an array
    of a mesh (``geometry``: an array the reader never needs) or of the curve's values
    (``curve``)."""
    def build(case: Path, secret: Path) -> Path:
        packed = _zlib_zeros(nbytes)
        bomb = ("f" if where == "curve" else "d").encode() + struct.pack("<III", nbytes // (4 if where == "curve" else 8),
                                                                          1, len(packed)) + packed
        keys = np.array([0, 46186158000], np.int64)
        values = bomb if where == "curve" else _fbx_array("f", np.zeros(2, np.float32))
        objects = [
            _fbx_node("Model", 10, "Hips\x00\x01Model", "LimbNode"),
            _fbx_node("AnimationStack", 20, "Take\x00\x01AnimStack", ""),
            _fbx_node("AnimationLayer", 21, "Layer\x00\x01AnimLayer", ""),
            _fbx_node("AnimationCurveNode", 30, "R\x00\x01AnimCurveNode", ""),
            _fbx_node("AnimationCurve", 40, "\x00\x01AnimCurve", "", children=[
                _fbx_node("KeyTime", _fbx_array("l", keys)), _fbx_node("KeyValueFloat", values)]),
        ]
        if where == "geometry":
            objects.append(_fbx_node("Geometry", 50, "mesh\x00\x01Geometry", "Mesh",
                                     children=[_fbx_node("Vertices", bomb)]))
        links = [("OO", 10, 0, None), ("OO", 21, 20, None), ("OO", 30, 21, None), ("OP", 30, 10, "Lcl Rotation"),
                 ("OP", 40, 30, "d|X")]
        connections = [_fbx_node("C", kind, a, b, *([p] if p else [])) for kind, a, b, p in links]
        (case / "hostile.fbx").write_bytes(_fbx_file([_fbx_node("Objects", children=objects),
                                                      _fbx_node("Connections", children=connections)]))
        return case / "hostile.fbx"
    return build


def fbx_deep_nesting(case: Path, secret: Path) -> Path:
    record = _fbx_record(b"N", b"I" + struct.pack("<i", 1), 1)
    for _ in range(1000):
        record = _fbx_record(b"N", children=[record])
    (case / "hostile.fbx").write_bytes(_fbx_file([_fbx_record(b"Objects", children=[record])]))
    return case / "hostile.fbx"


# -- text formats ---------------------------------------------------------------------------


def bvh_deep(case: Path, secret: Path) -> Path:
    depth = 100_000
    parts = ["HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n"]
    for j in range(1, depth):
        parts.append(f"JOINT j{j}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n")
    parts.append("}\n" * depth)
    parts.append("MOTION\nFrames: 1\nFrame Time: 0.03\n" + " ".join(["0"] * (3 * depth)) + "\n")
    (case / "hostile.bvh").write_text("".join(parts))
    return case / "hostile.bvh"


def anim_long_line(nbytes: int = 64 << 20):
    def build(case: Path, secret: Path) -> Path:
        entry = b"(0.00000000, 0.00000000, 0.00000000, 1.00000000);"
        with open(case / "hostile.anim", "wb") as fh:
            fh.write(b"time:0.5\nhl{" + entry * 15 + b"}\ntime:0.6\nhl{")
            fh.write(entry * (nbytes // len(entry)))
            fh.write(b"}\n")
        return case / "hostile.anim"
    return build


def bvh_long_line(nbytes: int = 64 << 20):
    def build(case: Path, secret: Path) -> Path:
        head = ("HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\nEnd Site\n{\n"
                "OFFSET 0 1 0\n}\n}\nMOTION\nFrames: 2\nFrame Time: 0.03\n0 0 0\n").encode()
        with open(case / "hostile.bvh", "wb") as fh:
            fh.write(head)
            fh.write(b"1 " * (nbytes // 2))
            fh.write(b"\n")
        return case / "hostile.bvh"
    return build


# -- USD layers, text written here ------------------------------------------------------------


def _usda_skeleton(name: str = "Hips") -> str:
    return f'''def SkelRoot "Root"
{{
    def Skeleton "Skeleton"
    {{
        uniform token[] joints = ["{name}", "{name}/Spine"]
        uniform matrix4d[] restTransforms = [( (1,0,0,0), (0,1,0,0), (0,0,1,0), (0,1,0,1) ), ( (1,0,0,0), (0,1,0,0), (0,0,1,0), (0,0.5,0,1) )]
        uniform matrix4d[] bindTransforms = [( (1,0,0,0), (0,1,0,0), (0,0,1,0), (0,1,0,1) ), ( (1,0,0,0), (0,1,0,0), (0,0,1,0), (0,1.5,0,1) )]
    }}
}}
'''


def usd_composing(how: str):
    """A stage composing a layer outside its folder: ``how`` is sublayer, reference,
    payload, variant, clips, or symlink (a sublayer beside it that links out). The
    layer outside names its joint after the secret, so reading it leaks it."""
    def build(case: Path, secret: Path) -> Path:
        outside = case.parent / "outside.usda"
        outside.write_text("#usda 1.0\n" + _usda_skeleton(SECRET.decode()[:20].replace("-", "_")))
        rel = "../outside.usda"
        if how == "sublayer":
            text = f"#usda 1.0\n(\n    subLayers = [@{rel}@]\n)\n"
        elif how == "absolute":
            text = f"#usda 1.0\n(\n    subLayers = [@{outside}@, @/etc/passwd@]\n)\n"
        elif how == "reference":
            text = f'#usda 1.0\ndef "Root" (references = @{rel}@</Root>) {{}}\n'
        elif how == "payload":
            text = f'#usda 1.0\ndef "Root" (payload = @{rel}@</Root>) {{}}\n'
        elif how == "variant":
            text = ('#usda 1.0\ndef "Root" (\n    variants = {\n        string v = "a"\n    }\n'
                    '    prepend variantSets = "v"\n)\n{\n    variantSet "v" = {\n'
                    f'        "a" (references = @{rel}@</Root>) {{\n        }}\n    }}\n}}\n')
        elif how == "clips":
            text = ("#usda 1.0\n" + _usda_skeleton() +
                    'def "Anim" (\n    clips = {\n        dictionary default = {\n'
                    f'            asset[] assetPaths = [@{rel}@]\n            double2[] active = [(0, 0)]\n'
                    '            string primPath = "/Root"\n        }\n    }\n)\n{\n}\n')
        elif how == "symlink":
            os.symlink(outside, case / "beside.usda")
            text = "#usda 1.0\n(\n    subLayers = [@./beside.usda@]\n)\n"
        else:
            raise ValueError(how)
        (case / "hostile.usda").write_text(text)
        return case / "hostile.usda"
    return build


# -- raw takes, frames written here -------------------------------------------------------------


def stream_bytes(records: int, payload: int, kind: str = "glove5dt", flip: int | None = None) -> bytes:
    """A raw stream (``formats/rawtake.py``'s layout, written here) of ``records`` records of
    ``payload`` bytes; ``flip``: the record whose length field gets one bit flipped."""
    header = json.dumps({"name": "glove-right", "kind": kind, "layout": {"report": payload}}).encode()
    out = [b"MOCAPRAW" + struct.pack("<HI", 1, len(header)) + header]
    rng = np.random.default_rng(1)
    body_payload = rng.integers(0, 256, payload, dtype=np.uint8).tobytes()
    for k in range(records):
        body = struct.pack("<QdQ", 10 ** 9 + k * 13_333_333, k / 75.0, k) + body_payload
        length = len(body) ^ (1 << 20) if k == flip else len(body)
        out.append(struct.pack("<II", length, zlib.crc32(body)) + body)
    return b"".join(out)


def take(manifest, streams: dict | None = None):
    def build(case: Path, secret: Path) -> Path:
        d = case / "take"
        d.mkdir()
        (d / "take.json").write_text(manifest if isinstance(manifest, str) else json.dumps(manifest))
        for name, target in (streams or {}).items():
            os.symlink(secret if target == "secret" else target, d / name)
        return d
    return build


def stream_outside(case: Path, secret: Path) -> Path:
    d = case / "take"
    d.mkdir()
    (case.parent / "outside.stream").write_bytes(stream_bytes(10, 64))
    (d / "take.json").write_text(json.dumps({"status": "complete", "streams": {"glove-right": {
        "file": "../../outside.stream", "kind": "glove5dt"}}}))
    return d


# -- the cases ----------------------------------------------------------------------------------

GLTF = ("info", "convert", "batch")
CASES = {
    "gltf-traversal": (gltf_buffer_uri(lambda c, s: "../secret.txt"), "outside", GLTF),
    "gltf-absolute": (gltf_buffer_uri(lambda c, s: str(s)), "absolute path", GLTF),
    "gltf-proc-environ": (gltf_buffer_uri(lambda c, s: "/proc/self/environ"), "absolute path", GLTF),
    "gltf-file-uri": (gltf_buffer_uri(lambda c, s: s.as_uri()), "file:", GLTF),
    "gltf-http-uri": (gltf_buffer_uri(lambda c, s: "http://127.0.0.1:9/secret"), "http:", GLTF),
    "gltf-percent-traversal": (gltf_buffer_uri(lambda c, s: "%2E%2E/secret.txt"), "outside", GLTF),
    "gltf-symlinked-buffer": (gltf_symlinked_buffer, "outside", GLTF),
    "gltf-node-cycle": (gltf_node_cycle, "cycle", GLTF),
    "gltf-own-child": (gltf_own_child, "its own child", GLTF),
    "gltf-huge-count": (gltf_huge_count, "reaches past", GLTF),
    "gltf-huge-bufferless": (gltf_huge_bufferless, "reads", GLTF),
    "gltf-aliased-accessors": (gltf_aliased_accessors, "over and over", GLTF),
    "gltf-sparse-times": (gltf_sparse_times, "samples", GLTF),
    "gltf-deep-chain": (gltf_deep_chain, "levels", GLTF),
    "gltf-deep-json": (gltf_deep_json, "nests too deep", GLTF),
    "glb-json-chunk-length": (glb_chunk_length("json"), "reaches past", GLTF),
    "glb-bin-chunk-length": (glb_chunk_length("bin"), "cut off", GLTF),
    "fbx-zlib-bomb-curve": (fbx_zlib_bomb("curve"), "inflate past", GLTF),
    "fbx-deep-nesting": (fbx_deep_nesting, "nest more than", GLTF),
    "bvh-deep": (bvh_deep, "levels", GLTF),
    "bvh-long-line": (bvh_long_line(), "a line of more than", GLTF),
    "anim-long-line": (anim_long_line(), "a line of more than", GLTF),
    "usd-sublayer": (usd_composing("sublayer"), "outside", GLTF),
    "usd-absolute": (usd_composing("absolute"), "absolute path", GLTF),
    "usd-reference": (usd_composing("reference"), "outside", GLTF),
    "usd-payload": (usd_composing("payload"), "outside", GLTF),
    "usd-variant-reference": (usd_composing("variant"), "outside", GLTF),
    "usd-value-clips": (usd_composing("clips"), "outside", GLTF),
    "usd-symlinked-sublayer": (usd_composing("symlink"), "outside", GLTF),
    "take-streams-list": (take({"status": "complete", "streams": [{"file": "x.stream"}]}), "'streams'",
                          ("info", "solve")),
    "take-stream-file-outside": (stream_outside, "outside", ("info", "solve")),
    "take-stream-absolute": (take({"status": "complete", "streams": {"glove-right": {"file": "/etc/passwd"}}}),
                             "absolute path", ("info", "solve")),
    "take-stream-symlink": (take({"status": "complete"}, {"glove-right.stream": "secret"}), "outside",
                            ("info", "solve")),
    "take-deep-json": (take("[" * 100_000 + "]" * 100_000), "nests too deep", ("info", "solve")),
}


def build(name: str, base: Path) -> Path:
    """Make case ``name`` under ``base`` (the secret planted beside its folder); the path to give mocap."""
    secret = plant(base)
    case = base / "case"
    case.mkdir()
    return CASES[name][0](case, secret)


# The child a case runs in: limits on memory and CPU time, then mocap's own entry point; at
# exit it writes its peak resident memory (kB) to the file named by MOCAP_PEAK_FILE. (VmHWM
# of this process's memory, not ru_maxrss: Linux carries that over from the parent across
# fork and exec, so it would report the test runner's own peak.)
RUNNER = """
import atexit, os, resource, sys
resource.setrlimit(resource.RLIMIT_AS, (6 << 30, 6 << 30))
resource.setrlimit(resource.RLIMIT_CPU, (120, 120))
def peak():
    hwm = [line.split()[1] for line in open("/proc/self/status") if line.startswith("VmHWM:")]
    with open(os.environ["MOCAP_PEAK_FILE"], "w") as fh:
        fh.write(hwm[0])
atexit.register(peak)
sys.argv = ["mocap"] + sys.argv[1:]
from mocap_cli.cli import main
main()
"""
