"""Target skeletons for retargeting: built-in by name, or read from BVH, USD or glTF/GLB."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

import formats
from formats import rotations as rot
from formats import skeletons
from formats.motion import Skeleton
from mocap_cli.errors import InputError

GLTF = (".gltf", ".glb")


def load_target(spec: str) -> tuple[Skeleton, dict]:
    """(skeleton, meta) for ``spec``: a built-in name (``performer``, ``kinect_v2``) or a file."""
    if spec in skeletons.BUILTIN:
        return skeletons.BUILTIN[spec](), {"format": spec}
    path = Path(spec)
    if not path.exists():
        names = ", ".join(skeletons.BUILTIN)
        raise InputError(f"{spec}: no such file, and not a built-in skeleton ({names})")
    if path.suffix.lower() in GLTF:
        return gltf_skeleton(path), {"format": "gltf", "source": str(path)}
    motion = formats.read(path)
    return motion.skeleton, motion.meta


GLB_MAGIC, JSON_CHUNK = b"glTF", 0x4E4F534A


def gltf_json(path) -> dict:
    """The JSON of a ``.gltf`` file, or of a ``.glb``'s first chunk (binary chunks, meshes and
    their Draco compression are not decoded: the skeleton needs none of them)."""
    data = Path(path).read_bytes()
    try:
        if data[:4] == GLB_MAGIC:
            length, kind = struct.unpack_from("<II", data, 12)
            if kind != JSON_CHUNK:
                raise ValueError("the first chunk is not JSON")
            data = data[20:20 + length]
        doc = json.loads(data)
    except (ValueError, struct.error, UnicodeDecodeError) as e:
        raise formats.FormatError(path, f"not a readable glTF file ({e})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("nodes"), list):
        raise formats.FormatError(path, "expected a glTF document with nodes")
    return doc


def _node_transform(node: dict) -> tuple[np.ndarray, np.ndarray]:
    """(rotation w x y z, translation) of a glTF node: its matrix (column-major) or its TRS."""
    if "matrix" in node:
        m = np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
        r = m[:3, :3] / np.linalg.norm(m[:3, :3], axis=0, keepdims=True)
        return rot.from_matrix(r), m[:3, 3]
    x, y, z, w = node.get("rotation", [0.0, 0.0, 0.0, 1.0])
    return rot.normalize(np.array([w, x, y, z], dtype=np.float64)), np.array(node.get("translation", [0.0, 0.0, 0.0]))


def gltf_skeleton(path) -> Skeleton:
    """The skeleton of a glTF/GLB character: the joints of its first skin (``skins[0].joints``),
    their rest TRS, parents from the node hierarchy (a joint whose parent is not a joint has
    the path to the scene root composed in); a file without skins uses every node."""
    doc = gltf_json(path)
    nodes = doc["nodes"]
    parent_of = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    skins = doc.get("skins") or []
    joints = list(skins[0].get("joints", [])) if skins else list(range(len(nodes)))
    if not joints or any(not isinstance(j, int) or not 0 <= j < len(nodes) for j in joints):
        raise formats.FormatError(path, "expected the skin's joints to be node indices")
    depth = {}
    for j in joints:
        d, k = 0, j
        while k in parent_of:
            k, d = parent_of[k], d + 1
        depth[j] = d
    order = sorted(joints, key=lambda j: (depth[j], joints.index(j)))  # parents before children
    index = {j: i for i, j in enumerate(order)}
    parents, rests, offsets = [], [], []
    for j in order:
        q, t = _node_transform(nodes[j])
        k = parent_of.get(j)
        while k is not None and k not in index:  # compose non-joint ancestors (the armature node)
            pq, pt = _node_transform(nodes[k])
            q, t = rot.mul(pq, q), pt + rot.apply(pq, t)
            k = parent_of.get(k)
        parents.append(index[k] if k is not None else -1)
        rests.append(q)
        offsets.append(t)
    names = [str(nodes[j].get("name") or f"node{j}") for j in order]
    return Skeleton(tuple(names), np.array(parents), np.array(offsets), np.array(rests))
