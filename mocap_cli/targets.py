"""Target skeletons for retargeting: built-in by name, or read from BVH, USD or glTF/GLB."""

from __future__ import annotations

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


def gltf_skeleton(path) -> Skeleton:
    """The node hierarchy of a glTF/GLB scene (through trimesh) as a skeleton: every
    node without geometry is a joint; nodes with geometry are left out, their
    transforms composed into their children's."""
    import trimesh

    try:
        scene = trimesh.load(str(path), force="scene")
    except Exception as e:  # trimesh raises many kinds for a broken file
        raise formats.FormatError(path, f"not a readable glTF scene ({e})") from None
    graph = scene.graph
    base = graph.base_frame
    parents_of = dict(graph.transforms.parents)
    order, stack = [], [base]
    children: dict = {}
    for child, parent in parents_of.items():
        children.setdefault(parent, []).append(child)
    while stack:  # depth-first from the scene root, children in name order
        node = stack.pop()
        if node != base:
            order.append(node)
        stack.extend(sorted(children.get(node, []), reverse=True))
    if not order:
        raise formats.FormatError(path, "expected nodes in the glTF scene, found none")
    index = {n: i for i, n in enumerate(order)}
    parents = np.array([index.get(parents_of[n], -1) for n in order])
    local = np.array([graph.transforms.edge_data[(parents_of[n], n)].get("matrix", np.eye(4)) for n in order])
    rotation = local[:, :3, :3] / np.linalg.norm(local[:, :3, :3], axis=1, keepdims=True)
    sk = Skeleton(tuple(str(n) for n in order), parents, local[:, :3, 3], rot.from_matrix(rotation))
    joints = [n for n in order if graph[n][1] is None]
    if len(joints) == len(order):
        return sk
    return skeletons.rest_motion(sk).subset(joints).skeleton

