"""Joint roles from a skeleton's shape: what each joint of a humanoid rig is, without its names.

The rest pose and the hierarchy are enough. Two sibling branches with the same
number of joints and the same bone lengths (within ``PAIR_TOLERANCE``) are a
mirrored pair of limbs; a humanoid has two long ones (longer than
``LONG_LIMB`` of the rig's span) on a spine: the legs, which point away from
the chest in the rest pose, and the arms, beside a head. Along each limb the
joints are chosen by proportion (a thigh as long as a shin, an upper arm about
1.27 times its forearm, in-between joints on the bones' lines); fingers by the
hand's geometry (the thumb is the one off the hand's axis, the index next to
it). Left is the side to the left of a figure facing where its toes point
(``up x forward``, right-handed). Roles are the performer's joint names.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from formats.motion import Skeleton
from formats.skeletons import side as named_side
from mocap_cli.errors import InputError

PAIR_TOLERANCE = 0.2  # mirrored branches' lengths agree within 20 %
LONG_LIMB = 0.5  # a limb reaches at least half as far as the longest mirrored pair (arms and legs do)
LEGS_AWAY_COS = 0.7  # legs point within 45 deg of away from the chest in the rest pose
# Expected proportions of a limb (Winter's segment lengths as shares of the stature H): upper
# / lower bone, lower bone / the chain beyond it, the two bones' share of the chain, the
# limb's root from the chest or pelvis as a share of the limb's own length
ARM = (1.27, 1.35, 0.6, 0.3)  # upper arm 0.186 H, forearm 0.146, hand 0.108, shoulder 0.13 from the midline
LEG = (1.0, 1.6, 0.7, 0.12)  # thigh 0.245 H, shin 0.246, foot 0.152, hip joint 0.09 from the pelvis
FACE_JOINTS = 5  # a head joint with this many children holds a face's points
HEAD_TOP = 0.13  # above the shoulders by this share of the stature: the top of the head (skull base 0.08, top 0.18)
LEG_SHARE = 0.49  # thigh and shin of the stature (Winter: 0.245 + 0.246)
STATURE_PER_ARM = 1.9  # stature / an arm's reach from the chest (with the hand)
KNUCKLE = 0.25  # a finger joint this share of the hand's length from the wrist is a metacarpal
FINGERS = ("Index", "Middle", "Ring", "Little")


class NotHumanoid(InputError):
    """The rig's shape is not a humanoid's: no spine with two pairs of limbs on it.
    ``pose_only``: its hierarchy is a humanoid's, only the pose given does not show it."""

    def __init__(self, message: str, pose_only: bool = False):
        super().__init__(message)
        self.pose_only = pose_only


@dataclass
class Shape:
    """Roles found: joint index -> performer name, a confidence in [0, 1] per joint,
    and the region (trunk, head, arm_Left, ...) of every joint below a limb's root."""

    roles: dict[int, str]
    confidence: dict[int, float]
    region: dict[int, str] = field(default_factory=dict)
    facing: str = ""


class _Tree:
    def __init__(self, skeleton: Skeleton, pos: np.ndarray | None = None):
        self.pos = skeleton.rest_world()[1] if pos is None else pos
        self.parents = skeleton.parents
        n = len(skeleton)
        self.children = [[] for _ in range(n)]
        for j, p in enumerate(self.parents):
            if p >= 0:
                self.children[p].append(j)
        self.bone = np.array([np.linalg.norm(self.pos[j] - self.pos[p]) if p >= 0 else 0.0
                              for j, p in enumerate(self.parents)])
        order, stack = [], [j for j in range(n) if self.parents[j] < 0]
        while stack:
            j = stack.pop()
            order.append(j)
            stack.extend(self.children[j])
        self.reach = np.zeros(n)  # longest path down to a leaf, metres
        self.count = np.ones(n, dtype=int)  # joints in the subtree
        for j in reversed(order):
            for c in self.children[j]:
                self.reach[j] = max(self.reach[j], self.bone[c] + self.reach[c])
                self.count[j] += self.count[c]
        self.span = self._span(order)

    def _span(self, order) -> float:
        """The longest path between two ends of branches, metres (a root's offset to the body,
        a floor joint's, does not count)."""
        best = 0.0
        for j in order:
            legs = sorted((self.bone[c] + self.reach[c] for c in self.children[j]), reverse=True)[:2]
            if len(legs) == 2:
                best = max(best, sum(legs))
        return best

    def chain(self, j: int) -> list[int]:
        """``j`` and its descendants along the longest way down."""
        out = [j]
        while self.children[out[-1]]:
            out.append(max(self.children[out[-1]], key=lambda c: self.bone[c] + self.reach[c]))
        return out

    def lengths(self, j: int) -> np.ndarray:
        return self.bone[self.chain(j)]

    def subtree(self, j: int) -> list[int]:
        out, stack = [], [j]
        while stack:
            k = stack.pop()
            out.append(k)
            stack.extend(self.children[k])
        return out

    def is_ancestor(self, a: int, b: int) -> bool:
        while b >= 0:
            if b == a:
                return True
            b = self.parents[b]
        return False

    def path(self, a: int, b: int) -> list[int]:
        """Joints from ancestor ``a`` down to ``b``, both included."""
        out = [b]
        while out[-1] != a:
            out.append(self.parents[out[-1]])
        return out[::-1]


def _mirrored(t: _Tree, a: int, b: int) -> bool:
    """Branches of as many joints, as long (their farthest end and all their bones together,
    within ``PAIR_TOLERANCE``): a measured skeleton's two arms differ by a few centimetres."""
    if t.count[a] != t.count[b]:
        return False
    reach = t.bone[a] + t.reach[a], t.bone[b] + t.reach[b]
    total = [float(t.bone[t.subtree(x)].sum()) for x in (a, b)]
    return min(reach) > 0 and all(abs(x - y) <= PAIR_TOLERANCE * max(x, y) for x, y in (reach, total))


def _pairs(t: _Tree) -> list[tuple[int, int, int]]:
    """(node, branch a, branch b) for every mirrored pair of long limbs: sibling branches
    that mirror each other and reach at least ``LONG_LIMB`` of the longest such pair (so
    eyes, fingers and IK helpers at the feet are no limbs)."""
    found = []
    for n, kids in enumerate(t.children):
        used: set[int] = set()
        for i, a in enumerate(kids):
            for b in kids[i + 1:]:
                if a not in used and b not in used and _mirrored(t, a, b):
                    found.append((n, a, b))
                    used |= {a, b}
    longest = max((t.bone[a] + t.reach[a] for _, a, _ in found), default=0.0)
    return [(n, a, b) for n, a, b in found if t.bone[a] + t.reach[a] >= LONG_LIMB * longest]


def _away(t: _Tree, node: int, branches, other: int) -> float:
    """Mean cosine between the limbs' ends (from ``node``) and the way from ``other`` to ``node``."""
    way = t.pos[node] - t.pos[other]
    way = way / (np.linalg.norm(way) or 1.0)
    cos = []
    for b in branches:
        d = t.pos[t.chain(b)[-1]] - t.pos[node]
        cos.append(float(d @ way / (np.linalg.norm(d) or 1.0)))
    return float(np.mean(cos))


def _line_error(t: _Tree, chain: list[int], i: int, k: int) -> float:
    """How far the joints strictly between ``chain[i]`` and ``chain[k]`` are off their line,
    as a share of its length."""
    a, b = t.pos[chain[i]], t.pos[chain[k]]
    ab = b - a
    length = np.linalg.norm(ab)
    if length < 1e-9:
        return 1.0
    worst = 0.0
    for j in chain[i + 1:k]:
        ap = t.pos[j] - a
        worst = max(worst, float(np.linalg.norm(ap - (ap @ ab) / length ** 2 * ab)) / length)
    return worst


def _best_triple(t: _Tree, chain: list[int], limb: tuple[float, float, float, float],
                 origin: int, scale: float) -> tuple[tuple[int, int, int], float]:
    """Indices (root, middle, end) along ``chain`` of a limb's two long bones, and by how
    much the next best choice costs more (infinite when there is no other). ``limb`` holds the expected proportions (``ARM``, ``LEG``): upper / lower
    bone, lower bone / the rest of the chain beyond (a hand, a foot), the two bones' share
    of the chain's length, and the root joint's distance from ``origin`` (the chest, the
    pelvis) as a share of ``scale``. Joints between the chosen ones must lie on their lines."""
    found = []
    n = len(chain)
    ratio, beyond_ratio, share, offset = limb
    beyond = np.concatenate([np.cumsum(t.bone[chain][::-1])[::-1][1:], [0.0]])  # path length after each joint
    total = float(t.bone[chain].sum()) or 1.0
    for i in range(n):
        side = np.linalg.norm(t.pos[chain[i]] - t.pos[origin])
        for k in range(i + 1, n):
            for m in range(k + 1, n):
                upper = np.linalg.norm(t.pos[chain[k]] - t.pos[chain[i]])
                lower = np.linalg.norm(t.pos[chain[m]] - t.pos[chain[k]])
                if upper < 1e-9 or lower < 1e-9:
                    continue
                end = 0.5 * abs(np.log(lower / beyond[m] / beyond_ratio)) if beyond[m] > 1e-9 else 0.6
                c = (0.5 * abs(np.log(upper / lower / ratio)) + end + abs(np.log((upper + lower) / (share * total)))
                     + 0.5 * abs(np.log(max(side, 1e-3 * scale) / (offset * scale)))
                     + 2.0 * (_line_error(t, chain, i, k) + _line_error(t, chain, k, m)) + 0.1 * (m - i - 2))
                found.append((c, (i, k, m)))
    if not found:
        raise NotHumanoid("a limb's joints all lie at one point")
    found.sort()
    cost, best = found[0]

    def same_place(pick):  # a joint of no length of its own chosen instead is the same choice
        return all(np.linalg.norm(t.pos[chain[a]] - t.pos[chain[b]]) <= 0.01 * scale for a, b in zip(pick, best))

    runner_up = next((c for c, pick in found[1:] if not same_place(pick)), np.inf)
    return best, float(runner_up - cost)


def _confidence(margin: float) -> float:
    """How sure a limb's joints are, from how much worse the next best choice was."""
    return float(np.clip(0.4 + margin, 0.3, 1.0))


def _pick(t: _Tree, origin: int, root: int, proportions) -> tuple[list[int], tuple[int, int, int], float]:
    """The limb from ``root``: its chain, its three joints' indices along it (``_best_triple``)
    and how sure that choice is."""
    chain = t.chain(root)
    picked, margin = _best_triple(t, chain, proportions, origin, t.bone[root] + t.reach[root])
    return chain, picked, _confidence(margin)


def _limb(pick, side: str, out: Shape, names) -> None:
    chain, picked, conf = pick
    for idx, role in zip(picked, names):
        out.roles[chain[idx]], out.confidence[chain[idx]] = f"{role}{side}", conf


def _leg(t: _Tree, pick, side: str, out: Shape) -> None:
    _limb(pick, side, out, ("Hip", "Knee", "Ankle"))
    chain, (_, _, a), conf = pick
    if a + 1 < len(chain) and t.bone[chain[a + 1]] > 0:
        out.roles[chain[a + 1]], out.confidence[chain[a + 1]] = f"Foot{side}", conf


def _arm(t: _Tree, pick, side: str, out: Shape) -> None:
    _limb(pick, side, out, ("Shoulder", "Elbow", "Wrist"))
    chain, (s, e, w), conf = pick
    if s > 0:
        out.roles[chain[0]], out.confidence[chain[0]] = f"Clavicle{side}", conf
    _hand(t, chain[w], chain[e], side, out)


def _fingers(t: _Tree, base: int) -> list[int]:
    """The branches below ``base`` of two joints or more (a finger; a lone tip joint is none)."""
    return [c for c in t.children[base] if t.bone[c] + t.reach[c] > 0 and len(t.chain(c)) >= 2]


def _hand(t: _Tree, wrist: int, elbow: int, side: str, out: Shape) -> None:
    """Fingers below the wrist, or below a palm joint under it: a full hand (four fingers
    and a thumb; a Kinect thumb beside the palm too) or, with fewer, the Kinect's hand,
    hand tip and thumb."""
    kids = [c for c in t.children[wrist] if t.bone[c] + t.reach[c] > 0]
    palm = next((c for c in kids if len(_fingers(t, c)) >= 5), None)
    fingers = _fingers(t, palm if palm is not None else wrist)
    conf = 0.7
    if len(fingers) >= 5:
        if palm is not None:
            out.roles[palm], out.confidence[palm] = f"Hand{side}", conf
            beside = [c for c in kids if c != palm]
            if beside:
                thumb = max(beside, key=lambda c: t.bone[c] + t.reach[c])
                out.roles[thumb], out.confidence[thumb] = f"Thumb{side}", conf
        axis = t.pos[wrist] - t.pos[elbow]
        axis /= np.linalg.norm(axis) or 1.0
        hand_len = max(t.bone[c] + t.reach[c] for c in fingers)
        chains = {c: t.chain(c) for c in fingers}

        def direction(c):
            d = t.pos[chains[c][-1]] - t.pos[wrist]
            return d / (np.linalg.norm(d) or 1.0)

        five = sorted(fingers, key=lambda c: -(t.bone[c] + t.reach[c]))[:5]
        thumb = min(five, key=lambda c: direction(c) @ axis)
        rest = [c for c in five if c != thumb]
        rest.sort(key=lambda c: np.linalg.norm(t.pos[chains[c][1 if len(chains[c]) > 1 else 0]]
                                               - t.pos[chains[thumb][-1]]))
        for finger, c in zip(FINGERS, rest):
            joints = chains[c]
            start = 1 if np.linalg.norm(t.pos[joints[0]] - t.pos[wrist]) < KNUCKLE * hand_len and len(joints) > 3 else 0
            for joint, role in zip(joints[start:], ("MCP", "PIP", "DIP")):
                out.roles[joint], out.confidence[joint] = f"{finger}{role}{side}", conf
        joints = chains[thumb]
        start = 1 if np.linalg.norm(t.pos[joints[0]] - t.pos[wrist]) < KNUCKLE * hand_len and len(joints) > 2 else 0
        for joint, role in zip(joints[start:], ("MCP", "IP")):
            out.roles[joint], out.confidence[joint] = f"Thumb{role}{side}", conf
    elif kids:
        main = max(kids, key=lambda c: t.bone[c] + t.reach[c])
        joints = t.chain(main)
        out.roles[joints[0]], out.confidence[joints[0]] = f"Hand{side}", conf
        if len(joints) > 1:  # the tip: the last joint with a bone of its own when an end follows
            tip = joints[-2] if len(joints) >= 3 else joints[-1]
            out.roles[tip], out.confidence[tip] = f"HandTip{side}", conf
        others = [c for c in kids if c != main]
        if others:
            thumb = max(others, key=lambda c: t.bone[c] + t.reach[c])
            out.roles[thumb], out.confidence[thumb] = f"Thumb{side}", conf


def _sides(t: _Tree, pelvis: int, chest: int, legs, arms, names, picks) -> tuple[dict[int, str], str, float]:
    """Which branch of each pair is the left one; how forward was found; its confidence
    (``picks``: the legs' ``_pick``, whose ankles the toes are measured from)."""
    up = t.pos[chest] - t.pos[pelvis]
    up /= np.linalg.norm(up) or 1.0
    forward = np.zeros(3)
    for b in legs:
        chain, (_, _, a), _ = picks[b]
        if a + 1 < len(chain):
            toe = t.pos[chain[-1]] - t.pos[chain[a]]
            forward += toe - (toe @ up) * up
    how, conf = "the toes", 1.0
    if np.linalg.norm(forward) < 1e-6:
        forward, how, conf = np.array([0.0, 0.0, 1.0]), "none found: +Z taken", 0.5
        forward -= (forward @ up) * up
    left = np.cross(up, forward / (np.linalg.norm(forward) or 1.0))
    out = {}
    for a, b in (pair for pair in (legs, arms) if pair):
        first = [t.chain(x)[min(1, len(t.chain(x)) - 1)] for x in (a, b)]
        a_left = (t.pos[first[0]] - t.pos[first[1]]) @ left > 0
        if conf < 1.0:  # no toes: the names' sides, when they say one, beat a guessed facing
            said = named_side(names[a])
            if said is not None:
                a_left = said == "left"
        out[a], out[b] = ("Left", "Right") if a_left else ("Right", "Left")
    return out, how, conf


def _body(t: _Tree, pairs) -> tuple[int, tuple, int, tuple]:
    """(pelvis, legs, chest, arms) from the pairs of long limbs; a rig with legs only or arms
    only (a lower or upper body) has the other pair empty and its chest (the end of the
    spine above the legs) or pelvis (the root below the arms) found along the spine."""
    if len(pairs) > 2 or not pairs:
        raise NotHumanoid(f"it has {len(pairs)} pairs of mirrored limbs, not two (arms and legs)")
    if len(pairs) == 1:
        n, *limbs = pairs[0]
        others = [c for c in t.children[n] if c not in limbs]
        if others:
            top = t.chain(max(others, key=lambda c: t.bone[c] + t.reach[c]))
            if _away(t, n, limbs, top[-1]) >= LEGS_AWAY_COS:
                return n, tuple(limbs), top[-1], ()
            if t.parents[n] >= 0:
                root = t.path(next(r for r in range(len(t.parents)) if t.parents[r] < 0 and t.is_ancestor(r, n)), n)[0]
                return root, (), n, tuple(limbs)
        raise NotHumanoid("it has one pair of mirrored limbs and no spine with a head beside them")
    (na, *ba), (nb, *bb) = pairs
    if na == nb or not (t.is_ancestor(na, nb) or t.is_ancestor(nb, na)):
        raise NotHumanoid("its two pairs of limbs are not joined by a spine")
    if _away(t, na, ba, nb) >= _away(t, nb, bb, na):
        (pelvis, legs), (chest, arms) = (na, ba), (nb, bb)
    else:
        (pelvis, legs), (chest, arms) = (nb, bb), (na, ba)
    if _away(t, pelvis, legs, chest) < LEGS_AWAY_COS:
        raise NotHumanoid("its legs do not point away from its chest in the rest pose (a quadruped?)", pose_only=True)
    if not t.is_ancestor(pelvis, chest):
        raise NotHumanoid("its legs' joint is not above its chest's in the hierarchy")
    return pelvis, tuple(legs), chest, tuple(arms)


def _head(t: _Tree, chain: list[int], level: float, up: np.ndarray, stature: float, out: Shape) -> None:
    """Neck and head along the chain above the chest (face points and a skull's end left out;
    ``level``: the shoulders' height along ``up``)."""
    for j in t.subtree(chain[0]):
        out.region[j] = "head"
    while len(chain) > 1 and t.bone[chain[-1]] <= 0:
        chain = chain[:-1]  # an end of no length (a BVH End Site at its joint)
    for i, j in enumerate(chain):
        if len(t.children[j]) >= FACE_JOINTS:  # a face's points hang from here: the head, or a face
            rise = (t.pos[j] - t.pos[t.parents[j]]) @ up  # root before the head (a bone not upwards)
            chain = chain[:i + 1] if i == 0 or rise > 0.5 * t.bone[j] else chain[:i]
            break
        kids = t.children[j]
        if any(_mirrored(t, a, b) for n, a in enumerate(kids) for b in kids[n + 1:]):  # the eyes
            chain = chain[:i + 1]
            break
    if len(chain) >= 2 and t.pos[chain[-1]] @ up - level > HEAD_TOP * stature:
        chain = chain[:-1]  # the last joint is as high as the top of the head: the skull's end
    if len(chain) > 1:
        out.roles[chain[0]] = "Neck"
    out.roles[chain[-1]] = "Head"


def by_shape(skeleton: Skeleton, pos: np.ndarray | None = None) -> Shape:
    """The roles of ``skeleton``'s joints from its hierarchy and its rest pose (or the world
    joint positions ``pos``, (J, 3), of one pose of it); raises ``NotHumanoid`` with the
    reason when it has no humanoid's shape."""
    t = _Tree(skeleton, pos)
    if not any(len(kids) >= 2 for kids in t.children):
        raise NotHumanoid(f"it is one chain of {len(skeleton)} joints: no limbs branch from it")
    if t.span <= 0:
        raise NotHumanoid("every joint of its rest pose is at one point")
    pelvis, legs, chest, arms = _body(t, _pairs(t))
    picks = {**{b: _pick(t, pelvis, b, LEG) for b in legs}, **{b: _pick(t, chest, b, ARM) for b in arms}}
    side, how, side_conf = _sides(t, pelvis, chest, legs, arms, skeleton.names, picks)
    out = Shape({}, {}, facing=how)
    spine = t.path(pelvis, chest)
    up = t.pos[chest] - t.pos[pelvis]
    up /= np.linalg.norm(up) or 1.0
    for b in legs:
        _leg(t, picks[b], side[b], out)
        for j in t.subtree(b):
            out.region[j] = f"leg_{side[b]}"
    at = {r: t.pos[j] for j, r in out.roles.items()}
    stature = (np.mean([np.linalg.norm(at[f"Knee{s}"] - at[f"Hip{s}"]) + np.linalg.norm(at[f"Ankle{s}"] - at[f"Knee{s}"])
                        for s in ("Left", "Right")]) / LEG_SHARE if legs
               else STATURE_PER_ARM * np.mean([t.bone[b] + t.reach[b] for b in arms]))
    for b in arms:
        _arm(t, picks[b], side[b], out)
        for j in t.subtree(b):
            out.region[j] = f"arm_{side[b]}"
    shoulders = [t.pos[j] for j, r in out.roles.items() if r.startswith("Shoulder")]
    level = float(np.mean(shoulders, axis=0) @ up) if shoulders else float(t.pos[chest] @ up)
    if not arms:  # legs only: the spine ends at the head
        _head(t, spine[1:], level, up, stature, out)
        spine = spine[:-1]
    out.roles[pelvis] = "SpineBase"
    if len(spine) > 1:
        out.roles[spine[-1]] = "SpineShoulder"
    if len(spine) > 2:
        middle = (t.pos[pelvis] + t.pos[spine[-1]]) / 2
        out.roles[min(spine[1:-1], key=lambda j: np.linalg.norm(t.pos[j] - middle))] = "SpineMid"
    root = next(r for r in range(len(t.parents)) if t.parents[r] < 0 and t.is_ancestor(r, pelvis))
    for j in spine + t.path(root, pelvis):
        out.region[j] = "trunk"  # the spine and the joints above the pelvis (a root on the floor)
    heads = [c for c in t.children[chest] if c not in arms and not t.is_ancestor(c, pelvis)] if arms else []
    if heads:
        _head(t, t.chain(max(heads, key=lambda c: t.bone[c] + t.reach[c])), level, up, stature, out)
    for j in out.roles:
        out.confidence[j] = min(out.confidence.get(j, 1.0), side_conf if j not in spine else 1.0)
    return out


def region_of(role: str) -> str:
    """The region a performer role belongs to (``Shape.region``'s values)."""
    for which in ("Left", "Right"):
        if role.endswith(which):
            base = role[: -len(which)]
            return f"leg_{which}" if base in ("Hip", "Knee", "Ankle", "Foot") else f"arm_{which}"
    return "trunk" if role.startswith("Spine") or role == "Root" else "head"
