"""Built-in skeletons: the thesis performer and the Kinect v2 body.

The joint tables live in ``data/skeletons.json`` (offsets as fractions of
the performer's height, from Winter's segment proportions). Every built-in
skeleton is in a T-pose facing +Z with Y up and world-aligned joint frames,
so its rest rotations are the identity; the performer's left is +X.
"""

from __future__ import annotations

import functools
import json
import re
from importlib import resources

import numpy as np

from formats import rotations as rot
from formats.motion import Motion, Skeleton

SIDES = (("Left", 1.0), ("Right", -1.0))
SIDE_FORMS = {"Left": {"S": "Left", "s": "L", "side": "left", "lr": "l"},
              "Right": {"S": "Right", "s": "R", "side": "right", "lr": "r"}}
GROUPS = ("body", "hand_left", "hand_right", "face")
FACE_LANDMARKS = 66


@functools.cache
def _table() -> dict:
    return json.loads(resources.files("formats").joinpath("data/skeletons.json").read_text())


def per_side(template: str):
    """The left/right instances of a table entry's name: ``(name, sign, forms)`` per side,
    with ``sign`` +1 for the left (+X) and -1 for the right, and ``forms`` the values of
    the placeholders ``{S}`` (Left), ``{s}`` (L) and ``{side}`` (left); a name without
    a placeholder is one instance ``(name, 1.0, {})``. Every ``{S}`` table (skeletons,
    limits, name maps) expands through this one function."""
    if "{" not in template:
        return [(template, 1.0, {})]
    return [(template.format(**SIDE_FORMS[side]), sign, SIDE_FORMS[side]) for side, sign in SIDES]


def _expand(rows) -> list[tuple[str, str | None, np.ndarray]]:
    """Instantiate ``{S}`` rows once per side, mirroring x for the right."""
    out = []
    for name, parent, offset in rows:
        for side_name, sign, forms in per_side(name):
            off = np.array(offset, dtype=float) * [sign, 1.0, 1.0]
            out.append((side_name, parent.format(**forms) if parent and forms else parent, off))
    return out


def _depth_first(rows) -> list[tuple[str, str | None, np.ndarray]]:
    """Order rows depth-first (children in table order), the order BVH writes
    joints in, so built-in skeletons keep their joint order through BVH."""
    children: dict[str | None, list] = {}
    for row in rows:
        children.setdefault(row[1], []).append(row)
    known = {r[0] for r in rows}
    orphans = [r[0] for r in rows if r[1] is not None and r[1] not in known]
    if orphans:
        raise ValueError(f"unresolvable parents in skeleton table: {orphans}")
    out: list = []
    stack = list(reversed(children.get(None, [])))
    while stack:
        row = stack.pop()
        out.append(row)
        stack.extend(reversed(children.get(row[0], [])))
    return out


def anim_body_order() -> tuple[str, ...]:
    """The 28 body joint names in the order of the ``.anim`` ``b`` section."""
    return tuple(_table()["performer"]["anim_body_order"])


def anim_hand_order(side: str) -> tuple[str, ...]:
    """The 15 hand joint names (wrist first) of the ``.anim`` ``hl``/``hr`` section."""
    return tuple(n.format(**SIDE_FORMS[side]) for n in _table()["performer"]["anim_hand_order"])


def face_names() -> tuple[str, ...]:
    return tuple(f"Face{i:02d}" for i in range(FACE_LANDMARKS))


IMAGE_ROOT, IMAGE_LANDMARKS = "Image", 33


def image_names() -> tuple[str, ...]:
    """The camera's 2-D landmarks of a video body (MediaPipe Pose's 33, in its order)."""
    return tuple(f"Image{i:02d}" for i in range(IMAGE_LANDMARKS))


def with_image(skeleton: Skeleton, parent: str = "SpineBase") -> Skeleton:
    """``skeleton`` and, under ``parent``, an ``Image`` carrier with the 33 translation-only
    joints of ``image_names`` (every rest offset zero: they stand nowhere until a frame
    places them), group ``image`` of ``performer_groups``."""
    names = (*skeleton.names, IMAGE_ROOT, *image_names())
    J = len(skeleton)
    parents = np.concatenate([skeleton.parents, [skeleton.index(parent)], np.full(IMAGE_LANDMARKS, J)])
    offsets = np.concatenate([skeleton.offsets, np.zeros((IMAGE_LANDMARKS + 1, 3))])
    rest = np.concatenate([skeleton.rest, rot.identity(IMAGE_LANDMARKS + 1)])
    return Skeleton(names, parents, offsets, rest)


@functools.cache
def _performer_rows(height: float):
    t = _table()["performer"]
    body = _expand(t["body"])
    hands = _expand(t["hand"])
    root_name, root_parent, root_off = t["face_root"]
    face = [(root_name, root_parent, np.array(root_off, dtype=float))]
    face_rows = [(n, root_name, np.array(p, dtype=float) / height) for n, p in zip(face_names(), t["face"], strict=True)]
    rows = _depth_first(body + hands + face + face_rows)
    groups = {
        "body": [r[0] for r in body],
        "hand_left": [r[0] for r in hands if r[0].endswith("Left")],
        "hand_right": [r[0] for r in hands if r[0].endswith("Right")],
        "face": [root_name] + [r[0] for r in face_rows],
    }
    return rows, groups


def _build(rows, height: float) -> Skeleton:
    names = [r[0] for r in rows]
    index = {n: i for i, n in enumerate(names)}
    parents = [index[r[1]] if r[1] is not None else -1 for r in rows]
    offsets = np.array([r[2] for r in rows]) * height
    return Skeleton(tuple(names), np.array(parents), offsets, rot.identity(len(names)))


def performer(height: float | None = None, face: bool = True) -> Skeleton:
    """The thesis performer: 28 body joints, 14 finger joints per hand, a face
    root under the head with 66 translation-only landmark joints. ``face=False``, for
    sources that can hold no face: without them, and with ``HeadTop`` above the head at
    the performer's height (the end of the head's bone, which engines draw)."""
    height = float(height or _table()["height"])
    rows, groups = _performer_rows(height)
    if not face:
        landmarks = set(groups["face"])
        rows = [r for r in rows if r[0] not in landmarks]
        parent = {r[0]: (r[1], r[2]) for r in rows}
        head_y, j = 0.0, "Head"
        while j is not None:
            j, offset = parent[j]
            head_y += float(offset[1])
        rows.append(("HeadTop", "Head", np.array([0.0, 1.0 - head_y, 0.0])))
    return _build(rows, height)


def _group_names() -> dict[str, list[str]]:
    """The performer's groups by joint name, a video body's ``image`` too."""
    _, groups = _performer_rows(float(_table()["height"]))
    return {**groups, "image": [IMAGE_ROOT, *image_names()]}


def performer_groups(skeleton: Skeleton) -> dict[str, np.ndarray]:
    """Groups ``body``, ``hand_left``, ``hand_right``, ``face`` (and a video body's ``image``)
    as indices of ``skeleton``."""
    groups = _group_names()
    present = set(skeleton.names)
    return {g: skeleton.indices([n for n in names if n in present]) for g, names in groups.items()
            if any(n in present for n in names)}


def stature(skeleton: Skeleton, rest_positions=None) -> float | None:
    """The standing height (m, Y up) of a rest that stands straight (``units.standing_height``),
    to the top of the head: a performer with face landmarks and no ``HeadTop`` ends at its
    brows, so its stature is its Head joint's height over the share of the stature at which
    the performer's proportions put the Head. None as ``standing_height`` gives."""
    from formats.units import standing_height

    rest = skeleton.rest_world()[1] if rest_positions is None else np.asarray(rest_positions)
    tall = standing_height(skeleton.names, skeleton.parents, rest)
    has_face = any(n.startswith("Face") for n in skeleton.names)
    if tall is None or "HeadTop" in skeleton.names or not has_face or "Head" not in skeleton.names:
        return tall
    body = np.asarray(skeleton.parents) >= 0  # from the lowest joint of the body, not a carrier root
    return float((rest[skeleton.index("Head"), 1] - rest[body, 1].min()) / _head_share())


def _head_share() -> float:
    """The Head joint's height as a share of the performer's stature."""
    sk = performer(face=False)
    rest = sk.rest_world()[1]
    return float((rest[sk.index("Head"), 1] - rest[:, 1].min()) / (rest[:, 1].max() - rest[:, 1].min()))


def is_performer(skeleton: Skeleton) -> bool:
    """True when ``skeleton`` has every body joint of the thesis performer."""
    return set(anim_body_order()) <= set(skeleton.names)


def kinect_v2(height: float | None = None) -> Skeleton:
    """The Kinect v2 25-joint body (SDK joint names), proportions of the performer.

    Joint order is topological, not the SDK's JointType order; see
    ``kinect_v2_order()`` for that.
    """
    perf = performer(height)
    _, world = perf.rest_world()
    joints = _table()["kinect_v2"]["joints"]
    rows = []
    for name, parent in joints:
        p = world[perf.index(name)]
        off = p - world[perf.index(parent)] if parent else p
        rows.append((name, parent, off))
    return _build(_depth_first(rows), 1.0)


@functools.cache
def _rigs() -> dict:
    return json.loads(resources.files("formats").joinpath("data/rigs.json").read_text())["rigs"]


ARM_ROLES = ("Elbow", "Wrist", "Hand", "HandTip", "Thumb", "ThumbMCP", "ThumbIP",
             *(f"{f}{k}" for f in ("Index", "Middle", "Ring", "Little") for k in ("MCP", "PIP", "DIP")))


def game_rig(name: str, height: float | None = None) -> Skeleton:
    """A built-in game or research rig (``data/rigs.json``: Mixamo, Unity Humanoid, VRM 1.0,
    the UE5 mannequin, SMPL): its joint names and hierarchy, each joint where the performer
    of ``height`` has the joint it stands for (``face=False``), facing +Z with Y up, the
    arms lowered by the rig's ``arms_down_deg`` about the forward axis (an A-pose), and
    world-aligned joint frames (identity rest rotations). SMPL keeps its own joint order,
    the others are depth-first as BVH writes them."""
    rig = _rigs()[name]
    base = float(_table()["height"])
    perf = performer(height, face=False)
    _, world = perf.rest_world()
    at = {n: world[i].copy() for i, n in enumerate(perf.names)}
    down = np.radians(rig.get("arms_down_deg", 0.0))
    for side, sign in SIDES:
        turn = rot.exp(np.array([0.0, 0.0, -sign * down]))
        for role in ARM_ROLES:
            at[f"{role}{side}"] = at[f"Shoulder{side}"] + rot.apply(turn, at[f"{role}{side}"] - at[f"Shoulder{side}"])
    rows, placed = [], {}
    for joint, parent, place in rig["joints"]:
        for jname, sign, forms in per_side(joint):
            fill = (lambda x: x.format(**forms)) if forms else (lambda x: x)
            if place == "floor":
                pos = at["SpineBase"] * [1.0, 0.0, 1.0]  # under the pelvis
            elif isinstance(place, str):
                pos = at[fill(place)]
            else:
                a, b, t, *offset = place
                pos = at[fill(a)] + t * (at[fill(b)] - at[fill(a)])
                if offset:
                    pos = pos + np.array(offset[0]) * [sign, 1.0, 1.0] * (height or base) / base
            pname = fill(parent) if parent else None
            placed[jname] = pos
            rows.append((jname, pname, pos - placed[pname] if pname else pos))
    return _build(rows if rig.get("ordered") else _depth_first(rows), 1.0)


def rig_meta(name: str) -> dict:
    """The writing layout of a built-in rig: ``fbx_units`` (the unit its FBX files use)."""
    return {k: v for k, v in _rigs()[name].items() if k == "fbx_units"}


def kinect_v2_order() -> tuple[str, ...]:
    """Kinect SDK 2.0 ``JointType`` order, index 0..24."""
    return tuple(name for name, _ in _table()["kinect_v2"]["joints"])


def kinect_v2_parents() -> dict[str, str | None]:
    """Each Kinect v2 joint's parent in the SDK's body hierarchy (None for SpineBase)."""
    return dict(_table()["kinect_v2"]["joints"])


RIGS = ("mixamo", "unity", "vrm", "ue5", "smpl")
BUILTIN = {"performer": performer, "kinect_v2": kinect_v2,
           **{name: functools.partial(game_rig, name) for name in RIGS}}


def rest_motion(skeleton: Skeleton, frames: int = 1, fps: float = 30.0) -> Motion:
    """A motion holding the rest pose for ``frames`` frames."""
    times = np.arange(frames) / fps
    rots = np.broadcast_to(skeleton.rest, (frames, len(skeleton), 4)).copy()
    return Motion(skeleton, times, rots, meta={"fps": fps})


_FINGER = re.compile(r"thumb|index|middle|ring|pinky|little|finger|carpal|phalan", re.I)
_SIDE_PATTERNS = [
    (re.compile(r"left", re.I), "left"),
    (re.compile(r"right", re.I), "right"),
    (re.compile(r"^(?:\w+:)?L(?=[A-Z_.\s])"), "left"),  # LThumb, mixamorig:LThumb
    (re.compile(r"^(?:\w+:)?R(?=[A-Z_.\s])"), "right"),
    (re.compile(r"^(?:\w+:)?l(?=[A-Z])"), "left"),  # lShldr, lThigh (DAZ, Poser)
    (re.compile(r"^(?:\w+:)?r(?=[A-Z])"), "right"),
    (re.compile(r"(^|[\s_.:])l([\s_.:\d]|$)", re.I), "left"),  # l_index, Finger.L, Bip01 L Finger0
    (re.compile(r"(^|[\s_.:])r([\s_.:\d]|$)", re.I), "right"),
]


def side(name: str) -> str | None:
    """"left", "right" or None, from the naming conventions of common rigs."""
    for pattern, which in _SIDE_PATTERNS:
        if pattern.search(name):
            return which
    return None


def numbered(names) -> list[str]:
    """``names`` made unique: the second ``X`` becomes ``X_1``, the third ``X_2``."""
    seen: dict[str, int] = {}
    out = []
    for n in map(str, names):
        seen[n] = seen.get(n, 0) + 1
        out.append(n if seen[n] == 1 else f"{n}_{seen[n] - 1}")
    return out


def guess_groups(names) -> dict[str, list[int]]:
    """Groups for a skeleton whose file holds none, from its joint names: the thesis
    performer's own names in the performer's groups (so its face, hands and a video body's
    image landmarks come back
    whatever format carried them; an End Site ``X_End`` goes with ``X``), other fingers
    of each hand in ``hand_left``/``hand_right``, everything else in ``body``."""
    known = {n: g for g, members in _group_names().items() for n in members}
    groups: dict[str, list[int]] = {"body": [], "hand_left": [], "hand_right": [], "face": [], "image": []}
    for j, name in enumerate(names):
        own = known.get(name[:-4] if name.endswith("_End") else name)
        which = side(name) if own is None and _FINGER.search(name) else None
        groups[own or (f"hand_{which}" if which else "body")].append(j)
    return {k: v for k, v in groups.items() if v}
