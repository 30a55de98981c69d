"""Kinect v2 body frames to the thesis performer's body.

Steps: pick the performer (the tracking id tracked longest, handed over to
the nearest body when it is lost); camera space to the world (levelled by
the median floor clip plane, or by the body when none was kept, turned to
face +Z, floor at y = 0; this also undoes the sensor's mirrored view);
left/right swaps undone by continuity; bone lengths measured (median over
tracked frames) into the skeleton's rest offsets; the short bones steadied;
local rotations from positions: each bone points exactly at its measured
child, the pelvis, chest and hands take their second axis from the hip line,
the shoulder line and the thumb. Tracking states become confidence (tracked
1, inferred 0.5, not tracked 0; a glitch of a joint's world rotation 0), untracked
rotations are held (``engine.hold_untracked``; a held glitch's tracked children keep
their world rotations, ``children_kept``), then ``limits.align_anatomy`` gives elbows
and knees their hinge twist and the hand's roll to the forearm, and where a
recording kept the SDK's orientations a straight arm's roll is the SDK's.
The SDK's joint orientations hold no head rotation (its Head has none, its
Neck none about the neck); where a take kept the SDK's face stream, the
head turns, nods and tilts as the face did.
"""

from __future__ import annotations

import numpy as np

from devices import kinect2
from formats import rotations as rot
from formats import skeletons
from mocap_cli.limits import align_anatomy
from mocap_cli.solve.engine import hold_untracked
from formats.motion import Motion, Skeleton
from mocap_cli.solve.track import Track

CONFIDENCE = {kinect2.NOT_TRACKED: 0.0, kinect2.INFERRED: 0.5, kinect2.TRACKED: 1.0}
MIN_MEASURED = 5  # frames with a bone's both ends tracked from which its length is measured
MIRROR_TRUST = (0.75, 1.33)  # a measured bone's length over the performer's, from which its other side takes it


def confidence_of(state: np.ndarray) -> np.ndarray:
    """Confidence (float32, the shape of ``state``) of Kinect tracking states."""
    return np.vectorize(CONFIDENCE.get)(state).astype(np.float32) if np.size(state) else \
        np.zeros(np.shape(state), dtype=np.float32)
# joint -> (child it points at, second axis as (from, to) joints or None)
AIM = {
    "SpineBase": ("SpineMid", ("HipRight", "HipLeft")),
    "SpineMid": ("SpineShoulder", None),
    "SpineShoulder": ("Neck", ("ShoulderRight", "ShoulderLeft")),
    "Neck": ("Head", None),
}
for _side in ("Left", "Right"):
    AIM.update({
        f"Clavicle{_side}": (f"Shoulder{_side}", None), f"Shoulder{_side}": (f"Elbow{_side}", None),
        f"Elbow{_side}": (f"Wrist{_side}", None), f"Wrist{_side}": (f"Hand{_side}", None),
        f"Hand{_side}": (f"HandTip{_side}", (f"Hand{_side}", f"Thumb{_side}")),
        f"Hip{_side}": (f"Knee{_side}", None), f"Knee{_side}": (f"Ankle{_side}", None),
        f"Ankle{_side}": (f"Foot{_side}", None),
    })
SWAP_MARGIN = 0.6  # swap when the mirrored assignment is this much closer to the last frame
GLITCH_WINDOW = 7  # frames of the running median a rotation is compared with
GLITCH_DEG = 40.0  # a rotation this far from its running median (and 4 deviations) is a glitch
HALF_TURN = np.array([0.0, 0.0, 1.0, 0.0])  # half a turn about +Y (w, x, y, z): the sensor faces the performer


def pick_bodies(recs: np.ndarray) -> np.ndarray:
    """Body slot per frame (-1 none): the id tracked in most frames, handed over to the
    tracked body nearest to the last position when that id is gone."""
    tracked = recs["bodies"]["tracked"].astype(bool)
    ids = recs["bodies"]["tracking_id"]
    pos = recs["bodies"]["joints"]["position"][:, :, 0]  # SpineBase
    if not tracked.any():
        return np.full(len(recs), -1)
    values, counts = np.unique(ids[tracked], return_counts=True)
    current = values[np.argmax(counts)]
    last = None
    out = np.full(len(recs), -1)
    for f in range(len(recs)):
        slots = np.flatnonzero(tracked[f])
        if not len(slots):
            continue
        match = slots[ids[f, slots] == current]
        if len(match):
            s = match[0]
        else:
            ref = last if last is not None else np.zeros(3)
            s = slots[np.argmin(np.linalg.norm(pos[f, slots] - ref, axis=-1))]
            current = ids[f, s]
        out[f] = s
        last = pos[f, s]
    return out


def camera_to_world(planes: np.ndarray) -> np.ndarray:
    """4x4 (column-vector) transform from camera space to the world: levelled with the
    median floor plane (``planes`` (F, 4): nx, ny, nz, d with n . p + d = 0; zeros where
    unknown), turned to face the performer along +Z, floor at y = 0."""
    planes = np.asarray(planes, dtype=np.float64).reshape(-1, 4)
    planes = planes[np.linalg.norm(planes[:, :3], axis=1) > 0.5]
    normal, height = (np.array([0.0, 1.0, 0.0]), 0.0) if not len(planes) else \
        (np.median(planes[:, :3], axis=0), float(np.median(planes[:, 3])))
    normal /= np.linalg.norm(normal)
    level = rot.to_matrix(rot.between(normal, np.array([0.0, 1.0, 0.0])))
    turn = np.diag([-1.0, 1.0, -1.0])  # the sensor looks at the performer: turn round to face +Z
    m = np.eye(4)
    m[:3, :3] = turn @ level
    m[1, 3] = height
    return m


def body_floor(pos: np.ndarray, state: np.ndarray) -> np.ndarray:
    """A floor plane (nx, ny, nz, d; camera space) from the body alone, for recordings that
    kept none: up along the median of the line from the ankles' midpoint to the spine's
    top (a person stands upright on average), the floor through the lowest 5 % of the feet."""
    names = list(kinect2.JOINT_TYPES)
    top, ankles = names.index("SpineShoulder"), [names.index("AnkleLeft"), names.index("AnkleRight")]
    feet = [names.index(n) for n in ("AnkleLeft", "AnkleRight", "FootLeft", "FootRight")]
    seen = np.all(state[:, [top, *ankles]] == kinect2.TRACKED, axis=1)
    if seen.sum() < 3:
        return np.zeros(4)
    up = pos[seen, top] - pos[seen][:, ankles].mean(axis=1)
    up = np.median(up / np.linalg.norm(up, axis=-1, keepdims=True), axis=0)
    up /= np.linalg.norm(up)
    heights = pos[:, feet][state[:, feet] == kinect2.TRACKED] @ up
    return np.array([*up, -float(np.percentile(heights, 5))])


SHORT_BONES = [(f"{a}{side}", f"{b}{side}") for side in ("Left", "Right")
               for a, b in (("Wrist", "Hand"), ("Hand", "HandTip"), ("Hand", "Thumb"), ("Ankle", "Foot"))]
SHORT_BONE_S = 0.07  # the sensor's short bones smoothed by a Gaussian of this sigma (seconds)


def steady_short_bones(pos: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Positions (F, 25, 3) with each short bone's vector (wrist to hand, hand to tip and thumb,
    ankle to foot: 4 to 10 cm, against the sensor's 1 to 3 cm of noise, which would swing
    their rotations by tens of degrees a frame) smoothed over time by a Gaussian of
    ``SHORT_BONE_S``, and hung from its (smoothed) parent joint; every other joint as measured."""
    from scipy.ndimage import gaussian_filter1d

    if len(times) < 3:
        return pos
    sigma = SHORT_BONE_S / float(np.median(np.diff(times)))
    names = list(kinect2.JOINT_TYPES)
    out = pos.copy()
    for a, b in SHORT_BONES:
        i, j = names.index(a), names.index(b)
        out[:, j] = out[:, i] + gaussian_filter1d(pos[:, j] - pos[:, i], sigma, axis=0, mode="nearest")
    return out


def unswap(pos: np.ndarray, ok: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Undo left/right confusions by continuity: a frame whose mirrored assignment sits much
    closer to the previous (repaired) frame is swapped back. Returns positions, states and
    which frames were swapped (F,). Mirroring both frames keeps their distance, so whether a frame is swapped
    depends only on whether the one before was: a two-state chain (``rot.two_state``)."""
    names = list(kinect2.JOINT_TYPES)
    mirror = np.array([names.index(n.replace("Left", "#").replace("Right", "Left").replace("#", "Right"))
                       for n in names])
    sided = np.array([("Left" in n or "Right" in n) for n in names])
    if len(pos) < 2:
        return pos.copy(), ok.copy(), np.zeros(len(pos), dtype=bool)
    keep = np.linalg.norm(pos[1:, sided] - pos[:-1, sided], axis=-1).sum(axis=-1)
    cross = np.linalg.norm(pos[1:, mirror][:, sided] - pos[:-1, sided], axis=-1).sum(axis=-1)
    # kept before: swap when the mirror is much closer; swapped before: stay so when that is much closer
    swapped = rot.two_state(np.concatenate([[False], cross < SWAP_MARGIN * keep]),
                            np.concatenate([[False], keep < SWAP_MARGIN * cross]))
    pos, ok = np.where(swapped[:, None, None], pos[:, mirror], pos), np.where(swapped[:, None], ok[:, mirror], ok)
    return pos, ok, swapped


def measured_skeleton(pos: np.ndarray, state: np.ndarray, base: Skeleton | None = None) -> tuple[Skeleton, dict]:
    """The performer with its body bones set to the median measured Kinect bone lengths
    (fingers scaled with the hand, the face and the head's top with the head); a bone both of
    whose ends are tracked in fewer than ``MIN_MEASURED`` frames (every frame of a shorter
    take) keeps the performer's proportions, or, where its joint was never tracked at all (a
    hidden arm), takes its other side's measured length (the left arm as long as the right)
    if that is within ``MIRROR_TRUST`` of the proportions (a portrait's guessed knee, tracked
    now and then, measures a thigh of 17 %: not copied)."""
    sk = base or skeletons.performer()
    names = list(kinect2.JOINT_TYPES)
    parent = skeletons.kinect_v2_parents()
    offsets = sk.offsets.copy()
    _, rest = sk.rest_world()
    lengths, ratios = {}, {}
    for child, par in parent.items():
        if par is None:
            continue
        a, b = names.index(par), names.index(child)
        both = (state[:, a] == kinect2.TRACKED) & (state[:, b] == kinect2.TRACKED)
        if both.sum() < max(1, min(MIN_MEASURED, len(pos))):  # a photo: its one frame
            continue
        length = float(np.median(np.linalg.norm(pos[both, b] - pos[both, a], axis=-1)))
        default = float(np.linalg.norm(rest[sk.index(child)] - rest[sk.index(par)]))
        lengths[f"{par}-{child}"] = length
        ratios[child] = length / default
    for child in parent:  # a joint never tracked (a hidden arm): its bone as the other side's
        other = ratios.get(names[kinect2.MIRROR[names.index(child)]])
        if (other is not None and MIRROR_TRUST[0] <= other <= MIRROR_TRUST[1]
                and not (state[:, names.index(child)] == kinect2.TRACKED).any()):  # (so not measured itself)
            ratios[child] = other
    for child, ratio in ratios.items():
        j = sk.index(child)  # scale every performer offset on the path from the Kinect parent
        while j >= 0 and sk.names[j] != parent[child]:
            offsets[j] = sk.offsets[j] * ratio
            j = sk.parents[j]
    for j, name in enumerate(sk.names):  # fingers follow the hand, the face the head
        if name.startswith(("Thumb", "Index", "Middle", "Ring", "Little")) and name not in names:
            side = "Left" if name.endswith("Left") else "Right"
            offsets[j] = sk.offsets[j] * ratios.get(f"Hand{side}", 1.0)
        elif name.startswith("Face") or name == "HeadTop":
            offsets[j] = sk.offsets[j] * ratios.get("Head", 1.0)
    return _measured_hips(sk.replace(offsets=offsets), pos, state), lengths


def _measured_hips(sk: Skeleton, pos: np.ndarray, state: np.ndarray) -> Skeleton:
    """``sk`` with each hip's offset from SpineBase the median of where the measured hips sit
    in the pelvis's frame (the frame ``body_rotations`` turns SpineBase to), over the frames
    whose pelvis joints are all tracked: a sensor's hips sit below its SpineBase by its own
    amount (a Kinect's by centimetres, MediaPipe's none), and a rest's guess would move the
    legs by that much. Hips directly under SpineBase in the skeleton only."""
    names = list(kinect2.JOINT_TYPES)
    pelvis = [names.index(n) for n in ("SpineBase", "SpineMid", "HipLeft", "HipRight")]
    hips = [sk.index(n) for n in ("HipLeft", "HipRight") if n in sk.names]
    base = sk.index("SpineBase")
    ok = np.all(state[:, pelvis] == kinect2.TRACKED, axis=1)
    if len(hips) < 2 or any(sk.parents[h] != base for h in hips) or ok.sum() < max(1, min(MIN_MEASURED, len(pos))):
        return sk
    world = pos[ok]
    _, p, child, second, a0, b0 = next(a for a in aims(sk) if a[0] == base)
    above, _ = sk.rest_world()  # SpineBase's parents hold their rest in body_rotations
    up = rot.conjugate(above[p]) if p >= 0 else rot.IDENTITY
    a = rot.apply(up, world[:, child] - world[:, names.index("SpineBase")])
    b = rot.apply(up, world[:, second[1]] - world[:, second[0]])
    pelvis_world = rot.mul(above[p] if p >= 0 else rot.IDENTITY, _frame_rotation(a0, b0, a, b))
    offsets = sk.offsets.copy()
    for h, name in zip(hips, ("HipLeft", "HipRight")):
        local = rot.apply(rot.conjugate(pelvis_world), world[:, names.index(name)] - world[:, names.index("SpineBase")])
        offsets[h] = np.median(local, axis=0)
    return sk.replace(offsets=offsets)


def _frame_rotation(a0, b0, a, b):
    """Rotations taking rest axes (a0, b0) onto (a, b): a exactly, b as closely as possible."""
    def basis(u, v):
        u = u / np.linalg.norm(u, axis=-1, keepdims=True)
        w = v - np.sum(v * u, axis=-1, keepdims=True) * u
        w = w / np.maximum(np.linalg.norm(w, axis=-1, keepdims=True), 1e-12)
        return np.stack([u, w, np.cross(u, w)], axis=-1)  # columns

    m = basis(a, b) @ np.swapaxes(basis(np.broadcast_to(a0, a.shape), np.broadcast_to(b0, b.shape)), -1, -2)
    return rot.from_matrix(m)


def aims(sk: Skeleton) -> list[tuple]:
    """How ``body_rotations`` solves ``sk``: per joint it turns (the aimed joints and their
    ancestors, parents first), (joint, parent, SDK index of the child it points at or -1,
    SDK indices (from, to) of its second axis or None, rest direction to the child, rest
    second axis)."""
    names = list(kinect2.JOINT_TYPES)
    _, rest_pos = sk.rest_world()
    needed = set()
    for name in AIM:  # the aimed joints and their ancestors; the others stay at rest
        j = sk.index(name)
        while j >= 0 and j not in needed:
            needed.add(j)
            j = sk.parents[j]
    out = []
    for j in sorted(needed):
        aim = AIM.get(sk.names[j])
        child, second = (aim if aim is not None else (None, None))
        a0 = rest_pos[sk.index(child)] - rest_pos[j] if child else None
        b0 = rest_pos[sk.index(second[1])] - rest_pos[sk.index(second[0])] if second else None
        out.append((j, int(sk.parents[j]), names.index(child) if child else -1,
                    (names.index(second[0]), names.index(second[1])) if second else None, a0, b0))
    return out


def body_rotations(sk: Skeleton, world: np.ndarray) -> np.ndarray:
    """Local rotations (F, J, 4) pointing ``sk``'s body bones at the world positions
    ``world`` (F, 25, 3, SDK order), with SpineBase placed at its measured position."""
    F, J = len(world), len(sk)
    rots = np.broadcast_to(sk.rest, (F, J, 4)).copy()
    wr = np.empty((F, J, 4))
    wp = np.empty((F, J, 3))
    base = sk.index("SpineBase")
    spine_base = world[:, list(kinect2.JOINT_TYPES).index("SpineBase")]
    for j, p, child, second, a0, b0 in aims(sk):
        pw = wr[:, p] if p >= 0 else np.broadcast_to(rot.IDENTITY, (F, 4))
        pp = wp[:, p] if p >= 0 else np.zeros((F, 3))
        trans = sk.offsets[j] if j != base else rot.apply(rot.conjugate(pw), spine_base - pp)
        wp[:, j] = pp + rot.apply(pw, trans)
        if child >= 0:
            inv = rot.conjugate(pw)
            a = rot.apply(inv, world[:, child] - wp[:, j])
            if second is None:
                rots[:, j] = rot.between(np.broadcast_to(a0, a.shape), a)
            else:
                b = rot.apply(inv, world[:, second[1]] - world[:, second[0]])
                rots[:, j] = _frame_rotation(a0, b0, a, b)
        wr[:, j] = rot.mul(pw, rots[:, j])
    return rots


def glitches(rotations: np.ndarray) -> np.ndarray:
    """(F, n) True where a joint's rotation (F, n, 4) is a glitch of the sensor: farther from
    the running median of ``GLITCH_WINDOW`` frames (per component, signs made continuous)
    than ``GLITCH_DEG`` and than 4 of its median deviations from it. A Kinect's short bones
    (wrist to hand, hand to thumb, ankle to foot) flip for a frame or two; nothing in a
    body turns that far and back within a quarter of a second."""
    from scipy.ndimage import median_filter

    q = rot.continuous(rotations)
    if len(q) < GLITCH_WINDOW:
        return np.zeros(q.shape[:2], dtype=bool)
    med = rot.normalize(median_filter(q, size=(GLITCH_WINDOW, 1, 1), mode="nearest"))
    off = np.degrees(rot.angle_between(q, med))
    spread = np.median(off, axis=0, keepdims=True)
    return off > np.maximum(GLITCH_DEG, 4 * spread)


def children_kept(sk: Skeleton, before: np.ndarray, after: np.ndarray, glitch: np.ndarray,
                  conf: np.ndarray) -> np.ndarray:
    """``after`` (F, J, 4 local rotations, glitches held) with each tracked child of a joint
    held for a glitch (``glitch`` (F, J)) turned back to the world rotation it had in
    ``before``: the chest, aimed at a neck a few centimetres away, may flip for a frame, and
    holding it must not swing the arms the clavicles aimed at the shoulders."""
    out = after.copy()
    for j in np.flatnonzero(glitch.any(axis=0)):  # parents first: a kept child's world is final
        f = glitch[:, j]
        undo = rot.mul(rot.conjugate(after[f, j]), before[f, j])  # the held turn, taken back below j
        for k in np.flatnonzero(sk.parents == j):
            keep = (conf[f, k] > 0) & ~glitch[f, k]
            rows = np.flatnonzero(f)[keep]
            out[rows, k] = rot.mul(undo[keep], after[rows, k])
    return out


def sdk_upper_arm_roll(motion: Motion, orientations: np.ndarray, state: np.ndarray, to_world: np.ndarray) -> Motion:
    """``motion`` with each upper arm's roll taken from the SDK's bone frame where the elbow
    is too straight to show its hinge (under ``limits.BENT_DEG``) and the SDK tracked it;
    elsewhere the hinge's roll stays (the two agree within a degree where both exist).
    ``orientations`` (F, 25, 4): the SDK's, w first, camera space (zeros: none); the bone
    frame of the elbow's orientation has Y along the upper arm and X its roll (negated on
    the right); ``to_world``: the camera-to-world rotation (3, 3). World poses keep their
    positions: the twist is the shoulder's and undone in the elbow."""
    from mocap_cli.limits import BENT_DEG, _twist_parent

    sk = motion.skeleton
    names = list(kinect2.JOINT_TYPES)
    rots = motion.rotations.copy()
    rest_rot, _ = sk.rest_world()
    turn = rot.from_matrix(np.asarray(to_world, dtype=np.float64))
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        s, e, w = (sk.index(f"{n}{side}") for n in ("Shoulder", "Elbow", "Wrist"))
        wr, wp = motion.world([s, e, w])
        q = orientations[:, names.index(f"Elbow{side}")]
        upper = wp[:, 1] - wp[:, 0]
        upper /= np.linalg.norm(upper, axis=-1, keepdims=True)
        fore = wp[:, 2] - wp[:, 1]
        bend = np.degrees(np.arccos(np.clip(np.sum(upper * fore, -1) / np.linalg.norm(fore, axis=-1), -1, 1)))
        use = (bend < BENT_DEG) & (state[:, names.index(f"Elbow{side}")] == kinect2.TRACKED) & \
            (np.linalg.norm(q, axis=-1) > 0.5)
        if not use.any():
            continue
        sdk = rot.mul(turn, rot.normalize(np.where(use[:, None], q, rot.IDENTITY)))
        ours = rot.apply(wr[:, 0], rot.apply(rot.conjugate(rest_rot[s]), np.array([0.0, 0.0, 1.0])))
        theirs = sign * rot.apply(sdk, np.array([1.0, 0.0, 0.0]))
        ours, theirs = (v - np.sum(v * upper, -1, keepdims=True) * upper for v in (ours, theirs))
        roll = np.arctan2(np.sum(np.cross(ours, theirs) * upper, -1), np.sum(ours * theirs, -1))
        _twist_parent(rots, s, e, sk.offsets[e] / np.linalg.norm(sk.offsets[e]), np.where(use, roll, 0.0))
    return motion.replace(rotations=rots)


def turn_head(sk: Skeleton, rots: np.ndarray, neck_world: np.ndarray, faces: np.ndarray,
              to_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations ``rots`` (F, J, 4) with the head turned as the SDK's face stream saw
    it, and (F,) where it was seen. ``neck_world`` (F, 4): the Neck's world rotation;
    ``faces`` (F, 4): the face's rotation, camera space, x y z w as the SDK gives it
    (identity: looking into the sensor, upright; zeros: no face); ``to_world``: the
    camera-to-world rotation as a quaternion (4,; w first). The head's world rotation from
    its rest (upright, facing +Z) is ``to_world * face * HALF_TURN``; its twist about the
    neck is shared half and half by the Neck and the Head, as the limits table splits it.
    Unseen frames are left as given."""
    from mocap_cli.limits import _signed_twist, _twist_parent

    faces = np.asarray(faces, dtype=np.float64)
    seen = np.linalg.norm(faces, axis=-1) > 0.5
    rots = rots.copy()
    if not seen.any():
        return rots, seen
    h = sk.index("Head")
    n = int(sk.parents[h])
    face = rot.normalize(np.where(seen[:, None], faces[:, [3, 0, 1, 2]], rot.IDENTITY))
    head = rot.mul(rot.mul(to_world, face), HALF_TURN)
    rest_rot, _ = sk.rest_world()
    rots[seen, h] = rot.mul(rot.conjugate(neck_world[seen]), rot.mul(head[seen], rest_rot[h]))
    axis = sk.offsets[h] / np.linalg.norm(sk.offsets[h])
    _, twist = rot.swing_twist(rots[:, h], axis)
    _twist_parent(rots, n, h, axis, np.where(seen, _signed_twist(twist, axis) / 2, 0.0))
    return rots, seen


def head_from_faces(motion: Motion, faces: np.ndarray, to_world: np.ndarray) -> Motion:
    """``motion`` with the head turned by the face stream (``turn_head``); the Head's
    confidence 1 where the face was seen and 0 elsewhere (held there); a take without
    faces is returned as is."""
    if not (np.linalg.norm(faces, axis=-1) > 0.5).any():
        return motion
    h = motion.skeleton.index("Head")
    neck_world, _ = motion.world([int(motion.skeleton.parents[h])])
    rots, seen = turn_head(motion.skeleton, motion.rotations, neck_world[:, 0], faces,
                           rot.from_matrix(np.asarray(to_world, dtype=np.float64)))
    conf = motion.confidence.copy()
    conf[:, h] = seen
    return motion.replace(rotations=rots, confidence=conf)


def solve(stream, times: np.ndarray, skeleton: Skeleton | None = None) -> Track:
    """The body track of a ``kinect2`` stream (``times``: its samples on the host clock),
    with the head's rotation where the take kept the SDK's face stream."""
    recs = kinect2.decode(stream.payloads)
    slot = pick_bodies(recs)
    have = slot >= 0
    recs, times, slot = recs[have], times[have], slot[have]
    bodies = recs["bodies"][np.arange(len(recs)), slot]
    return solve_positions(bodies["joints"]["position"], bodies["joints"]["state"], recs["floor_plane"], times,
                           skeleton, faces=bodies["face"])


def solve_positions(camera: np.ndarray, state: np.ndarray, planes: np.ndarray, times: np.ndarray,
                    skeleton: Skeleton | None = None, name: str = "kinect-body", meta: dict | None = None,
                    orientations: np.ndarray | None = None, repair: bool = True,
                    faces: np.ndarray | None = None) -> Track:
    """The body track of Kinect joints in camera space: positions (F, 25, 3) in metres and
    tracking states (F, 25) in the SDK's joint order, floor planes (F, 4) (zeros: none),
    the SDK's joint orientations (F, 25, 4) w first where the recording kept them, the
    face stream's rotations (F, 4) x y z w where the take kept them (``head_from_faces``).
    ``repair``: undo one sensor's faults, left/right swaps by continuity and one-frame
    rotation glitches held (False: joints fused from several sensors, whose sides are
    known and whose outliers are already outvoted)."""
    state = np.asarray(state).astype(np.int64)
    planes = np.asarray(planes, dtype=np.float64).reshape(-1, 4)
    floor = "the sensor's floor plane"
    if not (np.linalg.norm(planes[:, :3], axis=1) > 0.5).any():
        planes, floor = body_floor(np.asarray(camera, dtype=np.float64), state)[None], "from the body (no floor plane kept)"
    m = camera_to_world(planes)
    pos = np.asarray(camera, dtype=np.float64) @ m[:3, :3].T + m[:3, 3]
    pos, state, swapped = unswap(pos, state) if repair else (pos, state, np.zeros(len(pos), dtype=bool))
    sk, lengths = measured_skeleton(pos, state, skeleton)
    rots = body_rotations(sk, steady_short_bones(pos, np.asarray(times, dtype=np.float64)))
    body = np.array(sk.indices(skeletons.anim_body_order()))
    base = sk.index("SpineBase")
    F = len(pos)
    trans = np.broadcast_to(sk.offsets, (F, len(sk), 3)).copy()
    trans[:, base] = pos[:, list(kinect2.JOINT_TYPES).index("SpineBase")] - sk.offsets[sk.parents[base]]
    conf_joint = confidence_of(state)
    conf = np.ones((F, len(sk)), dtype=np.float32)
    names = list(kinect2.JOINT_TYPES)
    for j in body:  # a joint is as sure as the joints its rotation is solved from
        name_j = sk.names[j]
        aim = AIM.get(name_j)
        used = [name_j] if name_j in names else []
        if aim:
            used += [aim[0], *(aim[1] or ())]
        conf[:, j] = conf_joint[:, [names.index(n) for n in used]].min(axis=1) if used else \
            conf_joint[:, names.index("SpineBase")]
    if repair:  # a glitch is a turn in the world: a child of a flipping joint turns back locally, not in the world
        glitch = glitches(Motion(sk, times, rots, trans, None).world()[0][:, body])
    else:
        glitch = np.zeros((F, len(body)), dtype=bool)
    conf[:, body] = np.where(glitch, 0.0, conf[:, body])
    motion = Motion(sk, times, rots, trans, conf)
    if faces is not None:
        motion = head_from_faces(motion, faces, m[:3, :3])
        conf = motion.confidence
    # untracked and glitching rotations held before the twist moves to the anatomy's joints, so
    # a wrist's flip is never handed on to the forearm
    held = hold_untracked(motion)
    flagged = np.zeros((F, len(sk)), dtype=bool)
    flagged[:, body] = glitch
    motion = align_anatomy(held.replace(rotations=children_kept(sk, motion.rotations, held.rotations, flagged,
                                                                held.confidence)))
    if orientations is not None:  # the SDK's bone frames, where its labels were not swapped
        sdk = np.where(swapped[:, None, None], 0.0, np.asarray(orientations, dtype=np.float64))
        motion = sdk_upper_arm_roll(motion, sdk, state, m[:3, :3])
    return Track(name, times, body, motion.rotations[:, body], conf[:, body], motion.translations[:, body],
                 {"skeleton": sk, "bone_lengths_m": lengths, "swaps_fixed": int(swapped.sum()), "frames": int(F),
                  "glitches_held": int(glitch.sum()),
                  "camera_to_world": m.tolist(), "floor": floor, **(meta or {})})
