"""glTF 2.0 skeletal animation through pygltflib: ``.glb`` (binary) and ``.gltf``
(JSON, buffers embedded as a data URI when written).

Written: a node per joint (rest translation and rotation), a skin over every
joint with its inverse bind matrices (the rest pose), one animation with a
rotation sampler per joint and a translation sampler per joint that moves, at
the take's own times (irregular takes stay irregular; glTF interpolates
linearly, rotations by slerp), and a simple mannequin: a capsule per bone,
rigidly skinned to its joint, so viewers show a figure (``mesh=False`` leaves
it out). glTF is metres, Y up, right-handed: our own frame.

Read: the first skin's joints (every node when there are no skins), their rest
TRS or matrices with non-joint ancestors composed in, and the first animation's
rotation and translation channels on them, sampled at the union of their key
times. Draco-compressed meshes are not decoded (the skeleton needs none).
"""

from __future__ import annotations

import base64
import binascii
import json
import struct
from pathlib import Path

import numpy as np

from formats import rotations as rot
from formats.atomic import atomic_path
from formats import bounds, gltf_schema
from formats.errors import FormatError
from formats.motion import Motion, take_name
from formats.parsed import Parsed
from formats.resolver import resolve
from formats.skeletons import numbered

GLB_MAGIC, JSON_CHUNK, BIN_CHUNK = b"glTF", 0x4E4F534A, 0x004E4942
FLOAT, USHORT, UINT = 5126, 5123, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
DTYPE = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}


# -- writing ------------------------------------------------------------------


class _Blob:
    """The one binary buffer, its buffer views and accessors, built as numpy arrays go in."""

    def __init__(self):
        self.parts, self.size, self.views, self.accessors = [], 0, [], []

    def add(self, array: np.ndarray, kind: str, target: int | None = None, minmax: bool = False) -> int:
        data = np.ascontiguousarray(array)
        raw = data.tobytes()
        view = {"buffer": 0, "byteOffset": self.size, "byteLength": len(raw)}
        if target:
            view["target"] = target
        self.views.append(view)
        self.parts.append(raw + b"\0" * (-len(raw) % 4))
        self.size += len(raw) + (-len(raw) % 4)
        comp = {np.dtype(np.float32): FLOAT, np.dtype(np.uint16): USHORT, np.dtype(np.uint32): UINT}[data.dtype]
        acc = {"bufferView": len(self.views) - 1, "componentType": comp, "count": int(len(data)), "type": kind}
        if minmax:
            flat = data.reshape(len(data), -1)
            acc["min"], acc["max"] = flat.min(axis=0).tolist(), flat.max(axis=0).tolist()
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def bytes(self) -> bytes:
        return b"".join(self.parts)


def _matrix(q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Column-vector 4x4 matrices of rotations (w, x, y, z) and translations."""
    m = np.zeros(q.shape[:-1] + (4, 4))
    m[..., :3, :3] = rot.to_matrix(q)
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def _mannequin(motion: Motion, blob: _Blob) -> dict | None:
    """A capsule per bone in the rest pose, each vertex bound to the bone's parent joint."""
    import trimesh

    sk = motion.skeleton
    _, wp = sk.rest_world()
    positions, normals, joints, faces = [], [], [], []
    count = 0
    for j, p in enumerate(sk.parents):
        if p < 0:
            continue
        bone = wp[j] - wp[p]
        length = float(np.linalg.norm(bone))
        if length < 1e-4:
            continue
        radius = min(max(0.12 * length, 0.006), 0.06)
        cap = trimesh.creation.capsule(height=max(length - 2 * radius, 1e-4), radius=radius, count=[8, 8])
        axis = bone / length
        frame = trimesh.geometry.align_vectors([0, 0, 1], axis)
        cap.apply_transform(frame)
        cap.apply_translation((wp[p] + wp[j]) / 2)
        positions.append(cap.vertices)
        normals.append(cap.vertex_normals)
        faces.append(cap.faces + count)
        joints.append(np.full(len(cap.vertices), p))
        count += len(cap.vertices)
    if not positions:
        return None
    pos = np.concatenate(positions).astype(np.float32)
    nrm = np.concatenate(normals).astype(np.float32)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    jnt = np.zeros((count, 4), dtype=np.uint16)
    jnt[:, 0] = np.concatenate(joints)
    wgt = np.zeros((count, 4), dtype=np.float32)
    wgt[:, 0] = 1.0
    idx = np.concatenate(faces).astype(np.uint32).ravel()
    attributes = {"POSITION": blob.add(pos, "VEC3", ARRAY_BUFFER, minmax=True),
                  "NORMAL": blob.add(nrm, "VEC3", ARRAY_BUFFER),
                  "JOINTS_0": blob.add(jnt, "VEC4", ARRAY_BUFFER),
                  "WEIGHTS_0": blob.add(wgt, "VEC4", ARRAY_BUFFER)}
    return {"name": "mannequin", "primitives": [{"attributes": attributes,
                                                 "indices": blob.add(idx, "SCALAR", ELEMENT_ARRAY_BUFFER)}]}


def document(motion: Motion, mesh: bool = True) -> tuple[dict, bytes]:
    """The glTF JSON document and its binary buffer for ``motion``."""
    sk = motion.skeleton
    J, F = len(sk), motion.frames
    if F == 0:
        raise ValueError("a glTF animation needs at least one frame")
    blob = _Blob()
    nodes = []
    for j in range(J):
        x = sk.rest[j]
        node = {"name": sk.names[j], "translation": sk.offsets[j].tolist(),
                "rotation": [float(x[1]), float(x[2]), float(x[3]), float(x[0])]}
        kids = np.flatnonzero(sk.parents == j).tolist()
        if kids:
            node["children"] = kids
        nodes.append(node)
    roots = np.flatnonzero(sk.parents < 0).tolist()
    if len(roots) > 1:  # the skin's joints need one common root: a node above them, not a joint
        nodes.append({"name": "skeleton", "children": roots})
        roots = [len(nodes) - 1]
    wr, wp = sk.rest_world()
    inverse_bind = np.linalg.inv(_matrix(wr, wp))
    skin = {"joints": list(range(J)), "skeleton": roots[0], "inverseBindMatrices":
            blob.add(np.swapaxes(inverse_bind, -1, -2).reshape(J, 16).astype(np.float32), "MAT4")}
    times = blob.add(motion.times.astype(np.float32), "SCALAR", minmax=True)
    grid = motion.grid() if motion.frames > 1 else ((float(motion.meta["fps"]), 0.0) if motion.meta.get("fps") else None)
    samplers, channels = [], []
    xyzw = rot.continuous(motion.rotations, axis=0)[..., [1, 2, 3, 0]].astype(np.float32)  # no sign flips between keys
    moves = np.any(np.abs(motion.translations - sk.offsets) > 1e-9, axis=(0, 2))
    for j in range(J):
        samplers.append({"input": times, "output": blob.add(xyzw[:, j], "VEC4"), "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": j, "path": "rotation"}})
        if moves[j]:
            out = blob.add(motion.translations[:, j].astype(np.float32), "VEC3")
            samplers.append({"input": times, "output": out, "interpolation": "LINEAR"})
            channels.append({"sampler": len(samplers) - 1, "target": {"node": j, "path": "translation"}})
    doc = {"asset": {"version": "2.0", "generator": "mocap (formats/gltf.py)"},
           "scene": 0, "scenes": [{"nodes": roots}], "nodes": nodes, "skins": [skin],
           "animations": [{"name": take_name(motion), "samplers": samplers, "channels": channels,
                           "extras": {"fps": grid[0]} if grid is not None and grid[0] > 0 else {}}]}
    figure = _mannequin(motion, blob) if mesh else None
    if figure is not None:
        doc["meshes"] = [figure]
        nodes.append({"name": "mannequin", "mesh": 0, "skin": 0})
        doc["scenes"][0]["nodes"].append(len(nodes) - 1)
    doc["accessors"], doc["bufferViews"] = blob.accessors, blob.views
    data = blob.bytes()
    doc["buffers"] = [{"byteLength": len(data)}]
    return doc, data


def write(path, motion: Motion, mesh: bool = True, progress=None, replace: bool = True, **_options) -> None:
    """Write ``motion`` as ``.glb`` (binary) or ``.gltf`` (JSON, buffer embedded)."""
    try:
        doc, data = document(motion, mesh)
    except ValueError as e:
        raise FormatError(path, str(e)) from None
    binary = Path(path).suffix.lower() == ".glb"
    if binary:
        text = json.dumps(doc, separators=(",", ":")).encode()
        text += b" " * (-len(text) % 4)
        out = (GLB_MAGIC + struct.pack("<II", 2, 12 + 8 + len(text) + 8 + len(data))
               + struct.pack("<II", len(text), JSON_CHUNK) + text + struct.pack("<II", len(data), BIN_CHUNK) + data)
    else:
        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data).decode()
        out = json.dumps(doc, indent=1).encode()
    with atomic_path(path, replace=replace) as tmp:
        tmp.write_bytes(out)
    if progress:
        progress(motion.frames)


# -- reading ------------------------------------------------------------------


def load(path) -> tuple[dict, bytes | None]:
    """The JSON of a ``.gltf``/``.glb`` and the GLB's binary chunk (None for a .gltf)."""
    data = Path(path).read_bytes()
    chunk = None
    try:
        if data[:4] == GLB_MAGIC:
            length, kind = struct.unpack_from("<II", data, 12)
            if kind != JSON_CHUNK:
                raise ValueError("the first chunk is not JSON")
            if 20 + length > len(data):
                raise ValueError(f"its JSON chunk of {length} bytes reaches past the file's {len(data)}")
            at = 20 + length
            if at + 8 <= len(data):
                blen, bkind = struct.unpack_from("<II", data, at)
                if bkind == BIN_CHUNK:
                    chunk = data[at + 8:at + 8 + blen]
                    if len(chunk) < blen:
                        raise ValueError(f"the binary chunk is cut off ({len(chunk)} of {blen} bytes)")
            data = data[20:20 + length]
        doc = json.loads(data)
    except RecursionError:
        raise FormatError(path, "not a readable glTF file (its JSON nests too deep)") from None
    except (ValueError, struct.error, UnicodeDecodeError) as e:
        raise FormatError(path, f"not a readable glTF file ({e})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("nodes"), list):
        raise FormatError(path, "expected a glTF document with nodes")
    gltf_schema.check(doc, path)
    return doc, chunk


class _Source:
    """A document's buffers and accessors, each decoded once: buffers from the GLB chunk,
    a data URI or a file beside the document (``formats.resolver``), accessors bounded
    by the bytes their views really hold. Accessors may read, in all, the buffers' bytes
    and ``bounds.DECODE_FLOOR`` more: accessors that alias one view many times over (a
    file made to decode its bytes a thousand times) are refused."""

    def __init__(self, path, doc: dict, chunk: bytes | None, allow_outside: bool = False):
        self.path, self.doc, self.chunk, self.allow_outside = path, doc, chunk, allow_outside
        self.buffers: dict[int, bytes] = {}
        self.accessors: dict[int, np.ndarray] = {}
        self.budget = bounds.DECODE_FLOOR

    def _spend(self, nbytes: int, what: str) -> None:
        if nbytes > self.budget:
            raise FormatError(self.path, f"{what} reads {nbytes:,} bytes, more than the file's buffers hold for it "
                                         f"({self.budget:,} left: accessors that read the same bytes over and over)")
        self.budget -= nbytes

    def buffer(self, i: int) -> bytes:
        if i in self.buffers:
            return self.buffers[i]
        buf = self.doc["buffers"][i]
        uri = buf.get("uri")
        declared = buf.get("byteLength", 0)
        if uri is None:
            if self.chunk is None:
                raise FormatError(self.path, f"buffer {i} has no uri and the file no binary chunk")
            data = self.chunk
        elif uri.startswith("data:"):
            head, _, body = uri.partition(",")
            if not head.endswith(";base64"):
                raise FormatError(self.path, f"buffer {i}: expected a base64 data URI")
            data = base64.b64decode(body)
        else:
            file = resolve(self.path, uri, uri=True, allow_outside=self.allow_outside, what=f"buffer {i} refers to")
            if not file.is_file():
                raise FormatError(self.path, f"buffer {i}: its file {uri!r} is missing")
            size = file.stat().st_size
            if declared > size:
                raise FormatError(self.path, f"buffer {i} is cut off ({size} of {declared} bytes)")
            with open(file, "rb") as fh:
                data = fh.read(declared if declared else size)
        if len(data) < declared:
            raise FormatError(self.path, f"buffer {i} is cut off ({len(data)} of {declared} bytes)")
        self.budget += len(data)  # each byte of a buffer may be read once
        self.buffers[i] = data
        return data

    def accessor(self, i: int) -> np.ndarray:
        """Accessor ``i`` as a float64 array (count, width), sparse substitutions applied."""
        if i not in self.accessors:
            self.accessors[i] = self._decode(self.doc["accessors"][i], f"accessor {i}")
        return self.accessors[i]

    def _decode(self, acc: dict, what: str) -> np.ndarray:
        width = WIDTH[acc["type"]]
        dtype = np.dtype(DTYPE[acc["componentType"]])
        count = acc["count"]
        if not isinstance(count, int) or count < 0:
            raise FormatError(self.path, f"{what}: expected a count of 0 or more, found {count!r}")
        rows = None
        if "bufferView" in acc:
            view = self.doc["bufferViews"][acc["bufferView"]]
            data = self.buffer(view["buffer"])
            start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
            stride = view.get("byteStride") or dtype.itemsize * width
            need = start + stride * (count - 1) + dtype.itemsize * width if count else start
            inside = min(len(data), view.get("byteOffset", 0) + view.get("byteLength", len(data)))
            if start < 0 or stride < dtype.itemsize * width or need > inside:
                raise FormatError(self.path, f"{what} reaches past its buffer view ({need} > {inside} bytes)")
            raw = np.frombuffer(data, dtype=np.uint8, count=need - start, offset=start) if count \
                else np.zeros(0, np.uint8)
            rows = np.lib.stride_tricks.as_strided(raw, (count, dtype.itemsize * width), (stride, 1)) \
                if count else raw
        self._spend(count * width * dtype.itemsize, what)  # before the array exists
        if rows is None:
            out = np.zeros((count, width))
        else:
            with np.errstate(invalid="ignore"):
                out = np.ascontiguousarray(rows).view(dtype).reshape(count, width).astype(np.float64)
            if not np.all(np.isfinite(out)):
                raise FormatError(self.path, f"{what} holds numbers that are not finite")
            if acc.get("normalized") and dtype.kind in "iu":
                out /= float(np.iinfo(dtype).max)
        sparse = acc.get("sparse")
        if sparse:
            n = sparse["count"]
            index = self._decode({"bufferView": sparse["indices"]["bufferView"], "count": n, "type": "SCALAR",
                                  "byteOffset": sparse["indices"].get("byteOffset", 0),
                                  "componentType": sparse["indices"]["componentType"]}, f"{what}'s sparse indices")
            values = self._decode({"bufferView": sparse["values"]["bufferView"], "count": n, "type": acc["type"],
                                   "byteOffset": sparse["values"].get("byteOffset", 0),
                                   "componentType": acc["componentType"]}, f"{what}'s sparse values")
            index = index[:, 0].astype(np.int64)
            if np.any((index < 0) | (index >= count)):
                raise FormatError(self.path, f"{what}: a sparse index is outside its {count} elements")
            out[index] = values
        return out


def _trs(node: dict) -> tuple[np.ndarray, np.ndarray]:
    """(rotation w x y z, translation) of a node: its matrix (column-major) or its TRS."""
    if "matrix" in node:
        m = np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
        r = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0, keepdims=True)
        return rot.from_matrix(r), m[:3, 3].copy()
    x, y, z, w = node.get("rotation", [0.0, 0.0, 0.0, 1.0])
    return rot.normalize(np.array([w, x, y, z], dtype=np.float64)), np.array(node.get("translation", [0.0, 0.0, 0.0]),
                                                                            dtype=np.float64)


def rest_of(path) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]:
    """Names, parents, rest rotations and offsets (non-joint ancestors composed into the
    roots) of a glTF character's skin: a retargeting target. Buffers are not read, so a
    Draco-compressed or buffer-less file is no obstacle."""
    return _checked(_rest_of, path)


def _rest_of(path):
    doc, _ = load(path)
    _, names, parents, rest, offsets, above = skeleton_of(doc, path)
    rest, offsets = _composed(above, rest, offsets)
    return tuple(names), parents, rest, offsets


def _composed(above: dict, q: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations and translations (..., J, 4 / 3) with each root's non-joint ancestors
    (``above``: joint -> rotation, translation) composed in."""
    q, t = q.copy(), t.copy()
    for j, (aq, at) in above.items():
        q[..., j, :] = rot.mul(aq, q[..., j, :])
        t[..., j, :] = at + rot.apply(aq, t[..., j, :])
    return q, t


def _parents(nodes: list, path) -> dict[int, int]:
    """Each node's parent, from the nodes' ``children``; a node listed as a child twice
    (its own child, or two parents) or an index out of range is refused, so the
    hierarchy is the forest of trees the specification requires."""
    if not all(isinstance(n, dict) and isinstance(n.get("children", []), list) for n in nodes):
        bad = next(i for i, n in enumerate(nodes) if not (isinstance(n, dict) and isinstance(n.get("children", []), list)))
        raise FormatError(path, f"node {bad}: expected a node object with a list of children")
    pairs = [(c, i) for i, n in enumerate(nodes) for c in n.get("children", ())]
    if not pairs:
        return {}
    kids = np.array([c if type(c) is int else -1 for c, _ in pairs], dtype=np.int64)  # a bool or float: refused
    owner = np.array([i for _, i in pairs], dtype=np.int64)
    wrong = np.flatnonzero((kids < 0) | (kids >= len(nodes)))
    if len(wrong):
        raise FormatError(path, f"node {owner[wrong[0]]}: expected children that are node indices, "
                                f"found {pairs[wrong[0]][0]!r}")
    own = np.flatnonzero(kids == owner)
    if len(own):
        raise FormatError(path, f"node {owner[own[0]]} is its own child")
    order = np.argsort(kids, kind="stable")
    twice = np.flatnonzero(np.diff(kids[order]) == 0)
    if len(twice):
        a, b = order[twice[0]], order[twice[0] + 1]
        raise FormatError(path, f"node {kids[a]} is a child of both node {owner[a]} and node {owner[b]}; "
                                "glTF nodes have one parent")
    return dict(zip(kids.tolist(), owner.tolist()))


def _depths(parent_of: dict[int, int], count: int, path) -> np.ndarray:
    """Ancestors of each node, by pointer jumping (each round doubles the reach: log2 of
    the node count rounds over arrays); a cycle of parents is refused."""
    up = np.full(count, -1, dtype=np.int64)
    if parent_of:
        up[np.fromiter(parent_of.keys(), np.int64)] = np.fromiter(parent_of.values(), np.int64)
    depth = (up >= 0).astype(np.int64)
    for _ in range(max(count, 2).bit_length() + 1):
        has = np.flatnonzero(up >= 0)
        if not len(has):
            return depth
        depth[has] += depth[up[has]]
        up[has] = up[up[has]]
    raise FormatError(path, f"the ancestors of node {int(np.flatnonzero(up >= 0)[0])} form a cycle: a node "
                            "hierarchy has none")


def skeleton_of(doc: dict, path) -> tuple[list[int], list[str], np.ndarray, np.ndarray, np.ndarray, dict]:
    """The first skin's joints (every node without skins), parents before children: node
    indices, names, parents, each joint's own rest rotation and translation, and for
    each root the transform of its non-joint ancestors (rotation, translation)."""
    nodes = doc["nodes"]
    parent_of = _parents(nodes, path)
    skins = doc.get("skins") or []
    joints = list(skins[0].get("joints", [])) if skins else list(range(len(nodes)))
    if not joints or not all(type(j) is int for j in joints) or not 0 <= min(joints) <= max(joints) < len(nodes):
        raise FormatError(path, "expected the skin's joints to be node indices")
    depth = _depths(parent_of, len(nodes), path)
    bounds.check_depth(depth[joints], path)
    pos = {j: i for i, j in enumerate(joints)}
    parents_first = all(parent_of.get(j) not in pos or pos[parent_of[j]] < pos[j] for j in joints)
    # the skin's own order when parents come first in it (as mocap writes), else by depth
    order = joints if parents_first else sorted(joints, key=lambda j: (depth[j], pos[j]))
    index = {j: i for i, j in enumerate(order)}
    parents, rests, offsets, above = [], [], [], {}
    for i, j in enumerate(order):
        q, t = _trs(nodes[j])
        aq, at = rot.IDENTITY.copy(), np.zeros(3)
        k = parent_of.get(j)
        while k is not None and k not in index:  # non-joint ancestors (the armature node)
            pq, pt = _trs(nodes[k])
            aq, at = rot.mul(pq, aq), pt + rot.apply(pq, at)
            k = parent_of.get(k)
        if k is None:
            above[i] = (aq, at)
        parents.append(index[k] if k is not None else -1)
        rests.append(q)
        offsets.append(t)
    names = numbered(str(nodes[j].get("name") or f"node{j}") for j in order)  # names must be unique
    return order, names, np.array(parents), np.array(rests), np.array(offsets), above


def _sample(times: np.ndarray, keys: np.ndarray, values: np.ndarray, rotation: bool, step: bool) -> np.ndarray:
    """Keyed values at ``times``: linear (slerp for rotations), or the last key's with
    ``step``; held outside the keys. (Cubic-spline keys are sampled linearly between
    their values.)"""
    if len(keys) == 1:
        return np.broadcast_to(values[0], (len(times),) + values.shape[1:]).copy()
    k = np.clip(np.searchsorted(keys, times, side="right") - 1, 0, len(keys) - 2)
    a = np.clip((times - keys[k]) / np.maximum(keys[k + 1] - keys[k], 1e-12), 0.0, 1.0)
    if step:
        a = (a >= 1.0).astype(np.float64)
    if rotation:
        return rot.slerp(values[k], values[k + 1], a)
    return values[k] + a[:, None] * (values[k + 1] - values[k])


def _regular(times: np.ndarray, fps: float | None) -> tuple[np.ndarray, float | None]:
    """Key times stored as float32 are a regular rate's times rounded: when every one is
    within float32 rounding of ``t0 + k / rate`` (the rate written in the animation's
    extras, else the nearest whole rate), the exact times and that rate."""
    if len(times) < 2:
        return times, None
    step = float(np.median(np.diff(times)))
    for rate in ([fps] if fps else []) + [round(1.0 / step), 1.0 / step]:
        if rate and rate > 0:
            exact = times[0] + np.arange(len(times)) / rate
            if np.all(np.abs(exact - times) <= 4 * np.finfo(np.float32).eps * np.maximum(1.0, np.abs(exact))):
                return exact, float(rate)
    return times, None


def _checked(read, path, *args):
    """``read(path, *args)``, a document missing what the specification requires (a key,
    an index in range, a value of the right type) turned into one FormatError."""
    try:
        return read(path, *args)
    except FormatError:
        raise
    except KeyError as e:
        raise FormatError(path, f"not a valid glTF document: a required {e} is missing") from None
    except (IndexError, TypeError, ValueError, AttributeError, binascii.Error) as e:
        raise FormatError(path, f"not a valid glTF document: {e}") from None


def parse(path, animation: int = 0, take: str | None = None, allow_outside: bool = False, **_options) -> Parsed:
    """Read a glTF/GLB skin's joints and its ``animation``-th animation (``take``: the
    animation of that name) into arrays. Buffer files must lie inside the document's
    folder unless ``allow_outside``."""
    return _checked(_parse, path, animation, take, allow_outside)


def _parse(path, animation: int, take: str | None, allow_outside: bool) -> Parsed:
    doc, chunk = load(path)
    source = _Source(path, doc, chunk, allow_outside)
    if take is not None:
        names = [a.get("name", f"animation {i}") for i, a in enumerate(doc.get("animations") or [])]
        if take not in names:
            raise FormatError(path, f"no animation named {take!r}; the file's animations: "
                                    f"{', '.join(repr(n) for n in names) or 'none'}")
        animation = names.index(take)
    order, names, parents, rest, offsets, above = skeleton_of(doc, path)
    index = {j: i for i, j in enumerate(order)}
    anims = doc.get("animations") or []
    tracks = {}
    if anims:
        if not 0 <= animation < len(anims):
            raise FormatError(path, f"expected an animation from 0 to {len(anims) - 1}, found {animation}")
        anim = anims[animation]
        for ch in anim.get("channels", []):
            target = ch.get("target", {})
            if target.get("node") not in index or target.get("path") not in ("rotation", "translation"):
                continue
            sampler = anim["samplers"][ch["sampler"]]
            keys = source.accessor(sampler["input"])[:, 0]
            values = source.accessor(sampler["output"])
            if sampler.get("interpolation") == "CUBICSPLINE":
                if len(values) != 3 * len(keys):
                    raise FormatError(path, f"animation {animation}: a cubic-spline sampler holds {len(values)} "
                                            f"values for {len(keys)} keys (expected three per key)")
                values = values.reshape(len(keys), 3, -1)[:, 1]  # the keyed values, not the tangents
            if len(keys) == 0 or len(values) != len(keys) or np.any(np.diff(keys) <= 0):
                raise FormatError(path, f"animation {animation}: a sampler's times must increase, one key per value")
            tracks[(index[target["node"]], target["path"])] = (keys, values, sampler.get("interpolation") == "STEP")
    times = np.unique(np.concatenate([k for k, _, _ in tracks.values()])) if tracks else np.zeros(1)
    F, J = len(times), len(order)
    bounds.check_samples(F, J, sum(len(k) for k, _, _ in tracks.values()), path)
    rots = np.broadcast_to(rest, (F, J, 4)).copy()
    trans = np.broadcast_to(offsets, (F, J, 3)).copy()
    for (j, what), (keys, values, step) in tracks.items():
        if what == "rotation":
            rots[:, j] = _sample(times, keys, rot.normalize(values[:, [3, 0, 1, 2]]), True, step)
        else:
            trans[:, j] = _sample(times, keys, values[:, :3], False, step)
    rots, trans = _composed(above, rots, trans)  # the roots' non-joint ancestors (static nodes)
    rest, offsets = _composed(above, rest, offsets)
    extras = (anims[animation].get("extras") or {}) if anims else {}
    hint = extras.get("fps") if isinstance(extras, dict) and isinstance(extras.get("fps"), (int, float)) else None
    times, rate = _regular(times, hint)
    step = float(np.median(np.diff(times))) if F > 1 else 0.0
    meta = {"format": "gltf", "source": str(path), "units": "m",
            "fps": rate or (1.0 / step if step > 0 else hint),  # one frame: the written rate, else none
            "takes": [a.get("name", f"animation {i}") for i, a in enumerate(anims)],
            "take": anims[animation].get("name", f"animation {animation}") if anims else None, "warnings": []}
    return Parsed(tuple(names), parents, offsets, rest, times, rots, trans, meta=meta, up="y")
