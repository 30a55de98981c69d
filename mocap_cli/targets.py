"""Target skeletons for retargeting: built-in by name, or read from BVH, USD, FBX or glTF/GLB."""

from __future__ import annotations

from pathlib import Path

import formats
from formats import skeletons
from formats.motion import Skeleton
from mocap_cli.errors import InputError
from mocap_cli.retarget import first_pose

GLTF = (".gltf", ".glb")


def load_target(spec: str, allow_outside: bool = False) -> tuple[Skeleton, dict]:
    """(skeleton, meta) for ``spec``: a built-in name (``performer``, ``kinect_v2``) or a file
    (``allow_outside``: a USD target may compose layers outside its folder)."""
    if spec in skeletons.BUILTIN:
        return skeletons.BUILTIN[spec](), {"format": spec, **(skeletons.rig_meta(spec) if spec in skeletons.RIGS else {})}
    path = Path(spec)
    if not path.exists():
        names = ", ".join(skeletons.BUILTIN)
        raise InputError(f"{spec}: no such file, and not a built-in skeleton ({names})")
    if path.suffix.lower() in GLTF:
        from formats.gltf import load

        skinned = bool(load(path)[0].get("skins"))
        return gltf_skeleton(path), {"format": "gltf", "source": str(path), "skinned": skinned}
    motion = formats.read(path, allow_outside=allow_outside)
    # a rig whose rest is degenerate (every bone along one axis) shows its shape in its first frame
    return motion.skeleton, {**motion.meta, "shape_pose": first_pose(motion)}


def gltf_skeleton(path) -> Skeleton:
    """The skeleton of a glTF/GLB character: the joints of its first skin (``skins[0].joints``),
    their rest pose with the path to the scene root composed in (``formats.gltf.rest_of``)."""
    from formats.gltf import rest_of

    names, parents, rest, offsets = rest_of(path)
    return Skeleton(names, parents, offsets, rest)
