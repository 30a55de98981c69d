"""The FBX SDK's transform of a model, as numpy arrays over frames.

    Local = T * Roff * Rp * Rpre * R * Rpost^-1 * Rp^-1 * Soff * Sp * S * Sp^-1

(column vectors; ``R`` Euler angles in degrees in the model's ``RotationOrder``, the
pre/post rotations always XYZ), and how each inherit type composes a model with its
parent (``world_state``), from a model's properties as ``fbx._model_transform`` reads them.
Matrices
are (..., 4, 4).
"""

from __future__ import annotations

import numpy as np

from formats import rotations as rot


def euler_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of FBX Euler angles (..., 3) in degrees, X Y Z, the
    axis ``order[0]`` applied first."""
    axes = order[::-1]
    a = np.stack([angles[..., "XYZ".index(c)] for c in axes], axis=-1)
    return rot.to_matrix(rot.from_euler(a, axes, degrees=True))


def affine(linear: np.ndarray, shift: np.ndarray) -> np.ndarray:
    m = np.zeros(np.broadcast_shapes(linear.shape[:-2], shift.shape[:-1]) + (4, 4))
    m[..., :3, :3] = linear
    m[..., :3, 3] = shift
    m[..., 3, 3] = 1.0
    return m


def local_matrices(x: dict, T: np.ndarray, R: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F, 4, 4) local matrices of a model from its (F, 3) translation, rotation and scale,
    and (F, 3, 3) its rotation alone (Rpre R Rpost^-1)."""
    rotation = euler_matrix(x["pre"], "XYZ") @ euler_matrix(R, x["order"]) @ euler_matrix(x["post"], "XYZ").T
    if not any(np.any(x[k]) for k in ("Roff", "Rp", "Soff", "Sp")):  # no pivots nor offsets: T * R * S
        return affine(rotation * np.asarray(S)[..., None, :], T), rotation
    eye = np.eye(3)
    scale = np.zeros(S.shape + (3,))
    scale[..., [0, 1, 2], [0, 1, 2]] = S
    m = affine(eye, T + x["Roff"] + x["Rp"]) @ affine(rotation, np.zeros(3))
    m = m @ affine(eye, -x["Rp"] + x["Soff"] + x["Sp"]) @ affine(scale, np.zeros(3)) @ affine(eye, -x["Sp"])
    return m, rotation


def world_state(x: dict, T, R, S, parent) -> tuple:
    """A model's world state from its (F, 3) channels and its parent's (None for a root):
    the world matrices (F, 4, 4), the world matrices without the model's own scale, the
    scale its children inherit (F, 3), and the scale of the model its ``eInheritRrs``
    children take theirs from (None: none). The inherit type says how a parent's scale
    reaches the child: ``eInheritRSrs`` (1) the matrix product; ``eInheritRrSs`` (0) the
    parent's scale componentwise, along the child's own axes; ``eInheritRrs`` (2) not the
    immediate parent's scale (Maya's segment scale compensation), as ufbx evaluates them."""
    local, rotation = local_matrices(x, T, R, S)
    S = np.broadcast_to(S, local.shape[:-2] + (3,))
    shift = local[..., :3, 3]
    unit = np.all(S == 1.0)  # without a scale of its own, the unscaled matrices are the matrices
    if parent is None:
        return local, local if unit else affine(rotation, shift), S, None
    world, unscaled, inherited, source = parent
    mode = x["inherit"]
    if mode not in (0, 2):
        out = world @ local
        return out, out if unit else world @ affine(rotation, shift), S, None
    from_scale = inherited if mode == 0 else source
    scale = S * from_scale if from_scale is not None else S
    moved = shift * inherited
    out = unscaled @ affine(rotation * scale[..., None, :], moved)
    return out, unscaled @ affine(rotation, moved), scale, inherited if mode == 0 else source


