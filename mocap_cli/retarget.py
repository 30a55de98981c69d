"""Retargeting: joint name mapping and rest-pose compensated transfer through a shared T-pose.

Every skeleton's joints are mapped onto the thesis performer's names (the
shared vocabulary) by the best-fitting built-in convention (performer,
Kinect v2, CMU, Mixamo, Unity Humanoid, SMPL, Biovision), then by
normalised synonyms. Each rig's rest pose is brought to the performer's
T-pose by a world rotation per bone (shortest arc from its rest bone
direction to the T-pose one, after turning the rig to face +Z), so a rest
that is not a T-pose (CMU's splayed legs) is corrected. Transfer per mapped
bone: ``target_world = source_world * T_source^-1 * T_target``, then local
rotations from the parents; unmapped target joints keep their rest rotation.
The root translation is scaled by the ratio of leg lengths (from bone lengths).
"""

from __future__ import annotations

import functools
import json
import re
from dataclasses import dataclass
from importlib import resources

import numpy as np

from formats import rotations as rot
from formats import skeletons
from formats.motion import Motion, Skeleton
from formats.units import stature
from mocap_cli.errors import InputError

TARGET_LAYOUT = ("bvh", "rotation_orders", "scale", "units", "unit_source")  # a target file's writing layout
TPOSE_TOLERANCE_DEG = 10.0  # a rest whose mapped bones are all this close to the T-pose counts as one
_PREFIX = re.compile(r"^(mixamorig\d*[:_]|bip0?1[\s_]|valvebiped[._]bip01[_.]?|armature[|:._]|def-|org-|mch-)", re.I)
_SIDE_WORDS = re.compile(r"left|right|(^|(?<=[\s_.:]))[lr](?=[\s_.:\d]|$)|^[LR](?=[A-Z])|[._][lr]$", re.I)


@functools.cache
def _tables() -> dict:
    return json.loads(resources.files("mocap_cli").joinpath("data/namemaps.json").read_text())


def normalise(name: str) -> str:
    """Lower-case, without rig prefixes (``mixamorig:``, ``Bip01_``, ``ValveBiped.``) and separators."""
    return re.sub(r"[^a-z0-9]", "", _PREFIX.sub("", name).lower())


def _expand(mapping: dict) -> dict[str, str]:
    out = {}
    for pattern, target in mapping.items():
        for name, _, forms in skeletons.per_side(pattern):
            out[normalise(name)] = target.format(**forms) if forms else target
    return out


@functools.cache
def conventions() -> dict[str, dict[str, str]]:
    """Each convention's normalised joint names -> performer names."""
    perf = skeletons.performer().names
    out = {"performer": {normalise(n): n for n in perf},
           "kinect_v2": {normalise(n): n for n in skeletons.kinect_v2_order()}}
    for name, mapping in _tables()["conventions"].items():
        if mapping:
            out[name] = _expand(mapping)
    return out


@functools.cache
def _direction_child() -> dict[str, str]:
    out = {}
    for parent, child in _tables()["direction"].items():
        for name, _, forms in skeletons.per_side(parent):
            out[name] = child.format(**forms) if forms else child
    return out


def canonical_names(skeleton: Skeleton) -> tuple[str, dict[int, str]]:
    """(convention used, joint index -> performer name) for ``skeleton``."""
    norm = [normalise(n) for n in skeleton.names]
    scored = [(sum(n in m for n in norm), name) for name, m in conventions().items()]
    best_score, best = max(scored, key=lambda s: s[0])
    table = conventions()[best]
    mapping: dict[int, str] = {}
    used: set[str] = set()
    for j, n in enumerate(norm):
        c = table.get(n)
        if c and c not in used:
            mapping[j] = c
            used.add(c)
    synonyms = _tables()["synonyms"]
    for j, name in enumerate(skeleton.names):
        if j in mapping:
            continue
        bare = normalise(_SIDE_WORDS.sub("", name))
        c = synonyms.get(bare)
        if c is None:
            continue
        if "{S}" in c:
            which = skeletons.side(name)
            if which is None:
                continue
            c = c.format(**skeletons.SIDE_FORMS[which.capitalize()])
        if c not in used:
            mapping[j] = c
            used.add(c)
    return (best if best_score else "names"), mapping


def _descendant(skeleton: Skeleton, j: int, k: int) -> bool:
    while k >= 0:
        if k == j:
            return True
        k = skeleton.parents[k]
    return False


def _facing(pos, inverse) -> np.ndarray:
    """Rotation about Y that turns the rig so its left side points along +X."""
    for left, right in (("HipLeft", "HipRight"), ("ShoulderLeft", "ShoulderRight"), ("ClavicleLeft", "ClavicleRight")):
        if left in inverse and right in inverse:
            v = pos[inverse[left]] - pos[inverse[right]]
            yaw = np.arctan2(-v[2], v[0])  # angle from +X about +Y
            return rot.exp(np.array([0.0, -yaw, 0.0]))
    return rot.IDENTITY.copy()


@dataclass
class TPose:
    """A rig's rest brought to the shared T-pose: world rotations per joint and how far it was."""

    world: np.ndarray  # (J, 4)
    deviation_deg: float  # largest angle between a mapped rest bone and the T-pose bone
    is_tpose: bool


def tpose(skeleton: Skeleton, mapping: dict[int, str]) -> TPose:
    """World rotations of ``skeleton``'s joints in the shared T-pose (the performer's rest)."""
    rest_rot, rest_pos = skeleton.rest_world()
    perf = skeletons.performer()
    _, perf_pos = perf.rest_world()
    inverse = {c: j for j, c in mapping.items()}
    face = _facing(rest_pos, inverse)
    direction = _direction_child()
    correction = np.empty((len(skeleton), 4))
    worst = 0.0
    for j in range(len(skeleton)):
        c = mapping.get(j)
        p = skeleton.parents[j]
        d = target = None
        if c == "SpineBase" and "HipLeft" in inverse and "HipRight" in inverse:
            # the pelvis is oriented by its hip line, not by the lower spine's lean
            d = rot.apply(face, rest_pos[inverse["HipLeft"]] - rest_pos[inverse["HipRight"]])
            target = perf_pos[perf.index("HipLeft")] - perf_pos[perf.index("HipRight")]
        elif c and inverse.get(direction.get(c)) is not None and _descendant(skeleton, j, inverse[direction[c]]):
            d = rot.apply(face, rest_pos[inverse[direction[c]]] - rest_pos[j])
            target = perf_pos[perf.index(direction[c])] - perf_pos[perf.index(c)]
        if d is not None:
            if np.linalg.norm(d) > 1e-9:
                fix = rot.between(d, target)
                worst = max(worst, float(np.degrees(rot.angle(fix))))
                correction[j] = rot.mul(fix, face)
                continue
        correction[j] = correction[p] if p >= 0 else face
    return TPose(rot.mul(correction, rest_rot), worst, worst <= TPOSE_TOLERANCE_DEG)


def leg_length(skeleton: Skeleton, mapping: dict[int, str]) -> float | None:
    """Hip to knee to ankle, metres, from bone lengths (so a rest pose that lies down or
    stands on its root does not matter); None when no leg is mapped."""
    _, pos = skeleton.rest_world()
    inverse = {c: j for j, c in mapping.items()}
    legs = []
    for side in ("Left", "Right"):
        chain = [inverse.get(f"{n}{side}") for n in ("Hip", "Knee", "Ankle")]
        if None not in chain:
            legs.append(sum(np.linalg.norm(pos[b] - pos[a]) for a, b in zip(chain, chain[1:])))
    return float(np.mean(legs)) if legs else None


def size_of(skeleton: Skeleton) -> float:
    """A rig's size for scaling its root path when it has no legs: its stature from bone
    lengths, else (a single chain, no two ends) the extent of its rest pose; metres."""
    return stature(skeleton.parents, skeleton.offsets) or skeleton.height()


def root_scale(source: Skeleton, target: Skeleton, ms: dict, mt: dict) -> tuple[float, str]:
    """The factor the root path is scaled by, and by what: the ratio of leg lengths when
    both rigs have mapped legs, else of their sizes (``size_of``)."""
    legs = leg_length(source, ms), leg_length(target, mt)
    if None not in legs:
        if not legs[0] > 1e-6:
            raise InputError("the source's legs have no length (its hip, knee and ankle at one point): there is "
                             "nothing to scale its root path by; check its offsets or rest pose")
        return legs[1] / legs[0], "leg lengths"
    sizes = size_of(source), size_of(target)
    if not sizes[0] > 1e-6:
        raise InputError("the source's rest pose has no size (every joint at one point): there is nothing to scale "
                         "its root path by; check its offsets or rest pose")
    return sizes[1] / sizes[0], "the rigs' sizes (no legs on both to compare)"


def pairs(source: Skeleton, target: Skeleton, user_map: dict[str, str] | None = None) -> dict[int, int]:
    """Target joint index -> source joint index, through the shared names; ``user_map``
    (source joint name -> target joint name) adds or replaces pairs."""
    _, ms = canonical_names(source)
    _, mt = canonical_names(target)
    by_name = {c: j for j, c in ms.items()}
    out = {k: by_name[c] for k, c in mt.items() if c in by_name}
    for src_name, tgt_name in (user_map or {}).items():
        if src_name not in source.names:
            raise InputError(f"joint map: the source has no joint {src_name!r}")
        if tgt_name not in target.names:
            raise InputError(f"joint map: the target has no joint {tgt_name!r}")
        k = target.index(tgt_name)
        out = {kk: jj for kk, jj in out.items() if jj != source.index(src_name)}
        out[k] = source.index(src_name)
    return out


def retarget(motion: Motion, target: Skeleton, user_map: dict[str, str] | None = None,
             target_meta: dict | None = None) -> Motion:
    """``motion`` transferred onto ``target`` (see the module docstring)."""
    source = motion.skeleton
    matched = pairs(source, target, user_map)
    if not matched:
        why = ""
        if (target_meta or {}).get("format") == "gltf" and not target_meta.get("skinned", True):
            why = f" (the target glTF has no skin: its {len(target)} nodes were taken as joints)"
        raise InputError(f"no joints of the source match the target{why}; give a joint map (--map)")
    _, ms = canonical_names(source)
    _, mt = canonical_names(target)
    for k, j in matched.items():  # user-mapped joints join the shared vocabulary for the T-pose
        ms.setdefault(j, mt.get(k, ""))
    ts, tt = tpose(source, {j: c for j, c in ms.items() if c}), tpose(target, mt)
    sw, sp = motion.world()
    F, J = motion.frames, len(target)
    rots = np.empty((F, J, 4))
    trans = np.broadcast_to(target.offsets, (F, J, 3)).copy()
    world = np.empty((F, J, 4))
    wpos = np.empty((F, J, 3))
    conf = np.zeros((F, J), dtype=np.float32)

    src_root = next((j for j, c in ms.items() if c == "SpineBase"), int(np.flatnonzero(source.parents < 0)[0]))
    tgt_root = next((k for k, j in matched.items() if j == src_root), None)
    ratio, scaled_by = root_scale(source, target, ms, mt)
    for k in range(J):
        p = target.parents[k]
        pw = world[:, p] if p >= 0 else np.broadcast_to(rot.IDENTITY, (F, 4))
        pp = wpos[:, p] if p >= 0 else np.zeros((F, 3))
        if k in matched:
            j = matched[k]
            wk = rot.mul(sw[:, j], rot.mul(rot.conjugate(ts.world[j]), tt.world[k]))
            rots[:, k] = rot.mul(rot.conjugate(pw), wk)
            conf[:, k] = motion.confidence[:, j]
        else:
            rots[:, k] = target.rest[k]
        world[:, k] = rot.mul(pw, rots[:, k])
        if k == tgt_root:
            trans[:, k] = rot.apply(rot.conjugate(pw), sp[:, src_root] * ratio - pp)
        wpos[:, k] = pp + rot.apply(pw, trans[:, k])
    groups = skeletons.performer_groups(target) if skeletons.is_performer(target) else skeletons.guess_groups(target.names)
    if skeletons.is_performer(target):  # the performer's hinges bend about their anatomical axes
        from mocap_cli.limits import align_anatomy

        rots = align_anatomy(Motion(target, motion.times, rots, trans)).rotations
    info = {"source_joints": len(source), "target_joints": J, "mapped": len(matched),
            "source_tpose": ts.is_tpose, "source_rest_deviation_deg": round(ts.deviation_deg, 2),
            "hip_ratio": ratio, "root_scaled_by": scaled_by,
            "pairs": {target.names[k]: source.names[j] for k, j in sorted(matched.items())}}
    layout = {k: v for k, v in (target_meta or {}).items() if k in TARGET_LAYOUT}
    meta = {**{k: v for k, v in motion.meta.items() if k not in TARGET_LAYOUT}, **layout, "retarget": info}
    return Motion(target, motion.times.copy(), rots, trans, conf, groups, meta)
