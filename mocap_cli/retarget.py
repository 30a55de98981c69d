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
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from formats import rotations as rot
from formats import skeletons
from formats.motion import Motion, Skeleton
from formats.units import stature
from mocap_cli.errors import InputError

TARGET_LAYOUT = ("bvh", "rotation_orders", "scale", "units", "unit_source", "fbx_units")  # a target file's writing layout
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
    along = {}  # a spine or neck joint no role names: its bone straightened along its chain
    for top, end in CHAINS:
        path = _path(skeleton, inverse[top], inverse[end]) if top in inverse and end in inverse else None
        for a, b in zip(path[1:-2], path[2:-1]) if path else ():
            if a not in mapping:
                along[a] = b, perf_pos[perf.index(end)] - perf_pos[perf.index(top)]
    correction = np.empty((len(skeleton), 4))
    worst = 0.0
    for j in range(len(skeleton)):
        c = mapping.get(j)
        p = skeleton.parents[j]
        d = target = None
        if j in along:
            d, target = rot.apply(face, rest_pos[along[j][0]] - rest_pos[j]), along[j][1]
        elif c == "SpineBase" and "HipLeft" in inverse and "HipRight" in inverse:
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


@dataclass
class Roles:
    """Each joint's role (a performer name) in a rig and how sure it is."""

    mapping: dict[int, str]  # joint index -> performer name
    confidence: dict[int, float]  # in [0, 1]
    not_humanoid: str | None = None  # why the shape is no humanoid's, None when it is one


def first_pose(motion: Motion) -> np.ndarray | None:
    """World joint positions (J, 3) of ``motion``'s first frame (the forward kinematics of
    that frame alone), None for a motion of no frames."""
    if not motion.frames:
        return None
    one = Motion(motion.skeleton, motion.times[:1], motion.rotations[:1], motion.translations[:1])
    return one.world()[1][0]


BRANCHES = {"SpineBase", "SpineShoulder"}  # where the limbs branch: the shape knows them better than names
LIMB_ROLES = {f"{j}{s}" for s in ("Left", "Right") for j in ("Shoulder", "Elbow", "Wrist", "Hip", "Knee", "Ankle")}


def joint_roles(skeleton: Skeleton, pose: np.ndarray | None = None) -> Roles:
    """The roles of ``skeleton``'s joints from its shape (``rigshape.by_shape``: of its rest,
    else of ``pose``, world positions (J, 3) of a frame, for rigs whose rest is degenerate),
    its names a weak prior: a named role moves to the named joint when that joint lies in the
    limb the shape gives the role (which spine joint is the middle, where the neck starts),
    never across limbs or sides, nor off the joints where the limbs branch; a named joint of a
    limb the shape did not find at all (legs too short to be limbs) keeps its name's role. A
    rig of no humanoid shape keeps its names' roles, with ``not_humanoid`` saying why (unless
    only its rest hides a humanoid's hierarchy and its names give every limb joint)."""
    from mocap_cli.rigshape import NotHumanoid, by_shape, region_of

    _, named = canonical_names(skeleton)
    if skeletons.is_performer(skeleton):  # our own skeleton (a solved take): its names are the roles
        return Roles(named, {j: 1.0 for j in named})
    shape, why, pose_only = None, None, False
    for pos in (None, pose) if pose is not None else (None,):
        try:
            shape = by_shape(skeleton, pos)
            break
        except NotHumanoid as e:
            why, pose_only = why or str(e), e.pose_only
    if shape is None:
        # a humanoid's hierarchy in a rest that shows no shape (every bone along one axis)
        # whose names give every limb joint is taken by its names
        if pose_only and set(LIMB_ROLES) <= set(named.values()):
            why = None
        return Roles(named, {j: 0.5 for j in named}, why)
    mapping, confidence = dict(shape.roles), dict(shape.confidence)
    owner = {c: j for j, c in mapping.items()}

    def drop(joint):
        if joint in mapping:
            del owner[mapping.pop(joint)], confidence[joint]

    regions = set(shape.region.values())
    for j, c in named.items():
        if mapping.get(j) == c:
            confidence[j] = 1.0  # names and shape agree
        elif shape.region.get(j) == region_of(c) and not {c, mapping.get(j)} & BRANCHES:
            drop(owner.get(c))
            drop(j)
            mapping[j], owner[c], confidence[j] = c, j, 0.9
        elif j not in shape.region and region_of(c) not in regions and c not in owner:
            mapping[j], owner[c], confidence[j] = c, j, 0.5  # a limb the shape did not see
    return Roles(mapping, confidence)


def pairs(source: Skeleton, target: Skeleton, user_map: dict[str, str] | None = None,
          ms: dict[int, str] | None = None, mt: dict[int, str] | None = None) -> dict[int, int]:
    """Target joint index -> source joint index, through the shared names (the roles ``ms``,
    ``mt``, found from each rig's shape and names when not given); ``user_map`` (source
    joint name -> target joint name) adds or replaces pairs."""
    ms = joint_roles(source).mapping if ms is None else ms
    mt = joint_roles(target).mapping if mt is None else mt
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


def _share_roles(matched: dict[int, int], ms: dict[int, str], mt: dict[int, str]) -> None:
    """Give both sides of every pair one role (the source's, else the target's), so a joint
    of a rig of unknown names that ``--map`` pairs is brought to the T-pose and measured
    for the leg ratio as exactly as a known one; in place."""
    for k, j in matched.items():
        role = ms.get(j) or mt.get(k)
        if not role:
            continue
        for side, joint in ((ms, j), (mt, k)):
            for other in [o for o, c in side.items() if c == role and o != joint]:
                del side[other]
            side[joint] = role


CHAINS = (("SpineBase", "SpineShoulder"), ("SpineShoulder", "Head"))  # carried joint by joint along their length


def _path(skeleton: Skeleton, top: int, end: int) -> list[int] | None:
    """Joints from ``top`` down to ``end``, or None when ``end`` is not below ``top``."""
    out = [end]
    while out[-1] != top:
        if skeleton.parents[out[-1]] < 0:
            return None
        out.append(int(skeleton.parents[out[-1]]))
    return out[::-1]


def _fractions(skeleton: Skeleton, path: list[int]) -> np.ndarray:
    """Each joint's place along ``path`` by rest bone length, 0 at its first, 1 at its last."""
    lengths = np.linalg.norm(skeleton.offsets[path[1:]], axis=-1)
    total = lengths.sum()
    return np.concatenate([[0.0], np.cumsum(lengths) / total]) if total > 0 else np.linspace(0.0, 1.0, len(path))


def chain_weights(source: Skeleton, target: Skeleton, ms: dict, mt: dict) -> list[tuple[int, list[int], np.ndarray]]:
    """For each target joint without a role strictly inside one of ``CHAINS`` (the spine, the
    neck) whose ends both rigs have: (the joint, the source chain's bones as their joints,
    the weight of each source bone), the weights being how much of the stretch of the chain
    the target joint's bone covers each source bone covers, by length (``chain_worlds``)."""
    by_role_s, by_role_t = {c: j for j, c in ms.items()}, {c: k for k, c in mt.items()}
    out = []
    for top, end in CHAINS:
        if not all(r in by_role_s and r in by_role_t for r in (top, end)):
            continue
        ps, pt = _path(source, by_role_s[top], by_role_s[end]), _path(target, by_role_t[top], by_role_t[end])
        if ps is None or pt is None or len(pt) < 3:
            continue
        u, v = _fractions(source, ps), _fractions(target, pt)
        for m in range(1, len(pt) - 1):
            if pt[m] in mt:
                continue  # a joint with a role of its own follows its source joint
            lo, hi = v[m], v[m + 1]
            weight = np.clip(np.minimum(u[1:], hi) - np.maximum(u[:-1], lo), 0.0, None)
            if weight.sum() <= 0:  # a bone of no length: the source bone where it starts
                weight = ((u[:-1] <= lo) & (lo <= u[1:])).astype(float)
            out.append((pt[m], ps[:-1], weight))
    return out


def chain_worlds(chains, sw: np.ndarray, ts: np.ndarray, tt: np.ndarray) -> dict:
    """World rotations (F, 4) of the ``chain_weights`` joints: the weighted mean of the source
    chain's turns from its T-pose (``sw`` the source's world rotations, ``ts``, ``tt`` both
    rigs' T-pose world rotations), so a target spine of more joints than the roles name
    bends as the source's does instead of staying at rest."""
    out = {}
    for k, bones, weight in chains:
        turns = rot.mul(sw[:, bones], rot.conjugate(ts[bones]))  # (F, n, 4): each source bone's turn
        lead = turns[:, int(np.argmax(weight))]
        dots = np.sum(turns * lead[:, None], -1, keepdims=True)
        mean = np.sum(turns * (np.sign(dots) + (dots == 0)) * weight[None, :, None], axis=1)
        out[k] = rot.mul(mean / np.linalg.norm(mean, axis=-1, keepdims=True), tt[k])
    return out


@dataclass
class Plan:
    """Everything of a retarget that depends on the two rigs only, not on the frames
    (``plan``), so a live stream transfers each frame without working it out again."""

    source: Skeleton
    target: Skeleton
    matched: dict[int, int]
    ms: dict[int, str]
    mt: dict[int, str]
    source_tpose: TPose
    target_tpose: TPose
    chains: list
    src_root: int
    tgt_root: int | None
    ratio: float
    info: dict
    layout: dict
    groups: dict
    anatomy: bool  # the target is the performer: its hinges turn to their anatomical axes
    # worked out from the above once (``__post_init__``), for ``apply``
    mapped: np.ndarray = field(init=False)  # target joints turned as their one source joint
    sources: np.ndarray = field(init=False)  # their source joints
    turn: np.ndarray = field(init=False)  # T_source^-1 * T_target of each such pair
    resting: list = field(init=False)  # target joints at rest under their parents
    root_path: list = field(init=False)  # joints from the target's top down to the root's parent
    source_path: list = field(init=False)  # the source's root joint and its ancestors, top first

    def __post_init__(self):
        along = {k for k, _, _ in self.chains}
        self.mapped = np.array([k for k in self.matched if k not in along], dtype=np.int64)
        self.sources = np.array([self.matched[k] for k in self.mapped], dtype=np.int64)
        self.turn = rot.mul(rot.conjugate(self.source_tpose.world[self.sources]), self.target_tpose.world[self.mapped])
        self.resting = [k for k in range(len(self.target)) if k not in self.matched and k not in along]
        parent = self.target.parents[self.tgt_root] if self.tgt_root is not None else -1
        top = int(np.flatnonzero(self.target.parents < 0)[0])
        self.root_path = (_path(self.target, top, parent) or []) if parent >= 0 else []
        self.source_path = [self.src_root]
        while self.source.parents[self.source_path[0]] >= 0:
            self.source_path.insert(0, int(self.source.parents[self.source_path[0]]))


def plan(source: Skeleton, target: Skeleton, user_map: dict[str, str] | None = None,
         target_meta: dict | None = None, source_pose: np.ndarray | None = None) -> Plan:
    """The retarget of ``source`` onto ``target`` worked out (``source_pose``: world positions
    of a frame, for a source whose rest shows no shape); raises ``InputError`` for rigs that
    cannot be matched."""
    rs = joint_roles(source, source_pose)
    rt = joint_roles(target, (target_meta or {}).get("shape_pose"))
    why = ""
    if (target_meta or {}).get("format") == "gltf" and not target_meta.get("skinned", True):
        why = f" (the target glTF has no skin: its {len(target)} nodes were taken as joints)"
    if not user_map:
        for which, roles in (("source", rs), ("target", rt)):
            if roles.not_humanoid:
                raise InputError(f"the {which} is not a humanoid: {roles.not_humanoid}{why * (which == 'target')}; "
                                 "give a joint map (--map) to retarget it")
    ms, mt = dict(rs.mapping), dict(rt.mapping)
    found = pairs(source, target, None, ms, mt)
    matched = pairs(source, target, user_map, ms, mt) if user_map else found
    if not matched:
        raise InputError(f"no joints of the source match the target{why}; give a joint map (--map)")
    _share_roles(matched, ms, mt)
    ts, tt = tpose(source, ms), tpose(target, mt)
    src_root = next((j for j, c in ms.items() if c == "SpineBase"), int(np.flatnonzero(source.parents < 0)[0]))
    tgt_root = next((k for k, j in matched.items() if j == src_root), None)
    ratio, scaled_by = root_scale(source, target, ms, mt)
    info = {"source_joints": len(source), "target_joints": len(target), "mapped": len(matched),
            "source_tpose": ts.is_tpose, "source_rest_deviation_deg": round(ts.deviation_deg, 2),
            "hip_ratio": ratio, "root_scaled_by": scaled_by,
            "pairs": {target.names[k]: source.names[j] for k, j in sorted(matched.items())},
            "roles": {target.names[k]: mt[k] for k in sorted(matched) if k in mt},
            # how sure the pair is: its joints' roles' confidence, 1 for a pair only the joint map made
            "confidence": {target.names[k]: round(min(rs.confidence.get(j, 0.5), rt.confidence.get(k, 0.5)), 2)
                           if found.get(k) == j else 1.0 for k, j in sorted(matched.items())}}
    layout = {k: v for k, v in (target_meta or {}).items() if k in TARGET_LAYOUT}
    anatomy = skeletons.is_performer(target)
    groups = skeletons.performer_groups(target) if anatomy else skeletons.guess_groups(target.names)
    return Plan(source, target, matched, ms, mt, ts, tt, chain_weights(source, target, ms, mt), src_root, tgt_root,
                ratio, info, layout, groups, anatomy)


def _placed(world: np.ndarray, trans: np.ndarray, path: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """World position (F, 3) and rotation (F, 4) of the last joint of ``path`` (a top joint
    and its descendants down to it) from the joints' world rotations (F, J, 4) and local
    translations (F, J, 3); the origin and identity for an empty path."""
    pos, pw = np.zeros((len(world), 3)), np.broadcast_to(rot.IDENTITY, (len(world), 4))
    for a in path:
        pos = pos + rot.apply(pw, trans[:, a])
        pw = world[:, a]
    return pos, pw


def apply(p: Plan, motion: Motion) -> Motion:
    """``motion`` (on ``p.source``) transferred onto ``p.target`` as the plan says: each
    mapped joint's world rotation ``source_world * T_source^-1 * T_target``, the chains'
    joints their source chain's turns, the others their rest under their parent; local
    rotations from the parents' worlds; the root path scaled."""
    target, matched = p.target, p.matched
    sw = motion.world_rotations()
    F, J = motion.frames, len(target)
    world = np.empty((F, J, 4))
    along = chain_worlds(p.chains, sw, p.source_tpose.world, p.target_tpose.world)
    mapped, sources, resting = p.mapped, p.sources, p.resting
    world[:, mapped] = rot.mul(sw[:, sources], p.turn)
    for k, w in along.items():
        world[:, k] = w
    for k in resting:  # parents first: a joint at rest turns with its parent
        parent = target.parents[k]
        world[:, k] = rot.mul(world[:, parent], target.rest[k]) if parent >= 0 else target.rest[k]
    has_parent = target.parents >= 0
    rots = world.copy()
    rots[:, has_parent] = rot.mul(rot.conjugate(world[:, target.parents[has_parent]]), world[:, has_parent])
    rots[:, resting] = target.rest[resting]
    trans = np.broadcast_to(target.offsets, (F, J, 3)).copy()
    if p.tgt_root is not None:
        pos, pw = _placed(world, trans, p.root_path)  # the world place of the root's parent
        root, _ = _placed(sw, motion.translations, p.source_path)
        trans[:, p.tgt_root] = rot.apply(rot.conjugate(pw), root * p.ratio - pos)
    conf = np.zeros((F, J), dtype=np.float32)
    conf[:, mapped] = motion.confidence[:, sources]
    for k in along:
        conf[:, k] = motion.confidence[:, matched[k]] if k in matched else 1.0
    if p.anatomy:  # the performer's hinges bend about their anatomical axes
        from mocap_cli.limits import align_anatomy

        rots = align_anatomy(Motion(target, motion.times, rots, trans)).rotations
    meta = {**{k: v for k, v in motion.meta.items() if k not in TARGET_LAYOUT}, **p.layout, "retarget": p.info}
    return Motion(target, motion.times.copy(), rots, trans, conf, p.groups, meta)


def retarget(motion: Motion, target: Skeleton, user_map: dict[str, str] | None = None,
             target_meta: dict | None = None) -> Motion:
    """``motion`` transferred onto ``target`` (see the module docstring)."""
    return apply(plan(motion.skeleton, target, user_map, target_meta, first_pose(motion)), motion)
