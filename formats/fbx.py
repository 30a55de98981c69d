"""FBX skeletal animation: binary FBX 7.4 written, binary (7.x) and ASCII FBX read.

Written (what Blender, Unity, Unreal and Maya import): a ``Model`` of type
``LimbNode`` per joint with its ``NodeAttribute`` (Skeleton), the rest pose as
the models' ``Lcl Translation``/``Lcl Rotation`` (Euler XYZ, degrees), a bind
``Pose`` (rest world matrices), one ``AnimationStack`` + ``AnimationLayer``,
and per joint a rotation ``AnimationCurveNode`` (when it turns) and a
translation one (when it moves) with an ``AnimationCurve`` per channel keyed
at the take's own times in FBX ticks (``TICKS`` per second), linear. The face
group's landmarks are ``Null`` models under their parent joint with
translation curves. ``GlobalSettings``: Y up, +Z front, X right, one unit =
1 m by default (``UnitScaleFactor`` 100: centimetres per unit), the frame rate as a
``TimeMode`` (or ``CustomFrameRate``); centimetres instead (``UnitScaleFactor`` 1) for a
take retargeted onto a built-in rig whose FBX files use them (Mixamo, the UE5 mannequin),
or any unit given. Joint names are kept exactly; each
model's group is a user property ``mocapGroup``.

Read: the models that are limbs (``LimbNode``, ``Root``, ``Limb``) and the
``Null`` models below them (every ``Null`` model when there are no limbs, every
model when there are neither: objects animated as rigid transforms), with
their world transforms evaluated as the FBX SDK defines them::

    World = ParentWorld * T * Roff * Rp * Rpre * R * Rpost^-1 * Rp^-1 * Soff * Sp * S * Sp^-1

(pre/post rotations in XYZ order, ``R`` in the model's ``RotationOrder``, both applied
whatever ``RotationActive`` says, as ufbx does), property templates as defaults, the
inherit type (``fbx_transforms.world_state``), the file's axes and unit, and one take
(``take``: an ``AnimationStack`` by name, default the document's active one)
sampled at its keys (filled to the file's frame grid when keys are sparse):
constant, linear and cubic keys (``formats.fbx_curves``). Positions are
exact; a scale leaves the joint frames (their nearest rotation is kept).
"""

from __future__ import annotations

import datetime
import re
from pathlib import Path

import numpy as np

from formats import fbx_curves, rotations as rot
from formats.atomic import atomic_path
from formats.errors import FormatError
from formats.fbx_curves import LINEAR, TICKS
from formats import bounds
from formats.fbx_nodes import Int64, Node, NodeError, encode_binary, parse as parse_nodes
from formats.motion import Motion, locals_of_worlds, take_name
from formats.parsed import Parsed
from formats.skeletons import numbered
from formats.fbx_transforms import world_state
from formats.units import unit_name

VERSION = 7400
# FileId, CreationTime and the footer code: a matching triple, as the FBX SDK writes it
FILE_ID = bytes.fromhex("2bb72ee6b82ac2c9b4c3b82bad2bfdf4")
CREATION_TIME = "2024-08-04 20:14:37:000"
FOOTER_CODE = bytes.fromhex("fabca80dd7c1dd61b67af78418f12678")
# GlobalSettings' TimeMode enum (FbxTime::EMode) -> frames per second
TIME_MODES = {1: 120.0, 2: 100.0, 3: 60.0, 4: 50.0, 5: 48.0, 6: 30.0, 7: 30.0, 8: 30000 / 1001, 9: 30000 / 1001,
              10: 25.0, 11: 24.0, 12: 1000.0, 13: 24000 / 1001, 15: 96.0, 16: 72.0, 17: 60000 / 1001,
              18: 120000 / 1001}
CUSTOM_MODE = 14
# RotationOrder enum (FbxEuler::EOrder): the axis applied first comes first
ORDERS = {0: "XYZ", 1: "XZY", 2: "YZX", 3: "YXZ", 4: "ZXY", 5: "ZYX", 6: "XYZ"}
LIMBS = {"LimbNode", "Root", "Limb"}
MAX_GRID = 1_000_000  # frames: sparse keys are filled to the frame grid up to this length
AXIS = np.eye(3)


# -- writing ------------------------------------------------------------------


def _p(name: str, kind: str, label: str, flags: str, *values) -> Node:
    return Node("P", [name, kind, label, flags, *values])


def _object(kind: str, oid: int, name: str, cls: str, sub: str, children: list) -> Node:
    return Node(kind, [Int64(oid), f"{name}\x00\x01{cls}", sub], children)


def _euler_xyz(q: np.ndarray) -> np.ndarray:
    """FBX ``eEulerXYZ`` angles in degrees (X applied first: R = Rz Ry Rx) of quaternions (..., 4)."""
    return rot.to_euler(q, "ZYX", degrees=True)[..., ::-1]


def _time_mode(fps: float) -> tuple[int, float]:
    for mode, rate in TIME_MODES.items():
        if abs(rate - fps) < 1e-6 * rate and mode not in (7, 9):
            return mode, -1.0
    return CUSTOM_MODE, float(fps)


def _curve(oid: int, times: np.ndarray, values: np.ndarray) -> Node:
    n = len(times)
    return _object("AnimationCurve", oid, "", "AnimCurve", "", [
        Node("Default", [float(values[0])]), Node("KeyVer", [4008]),
        Node("KeyTime", [times]), Node("KeyValueFloat", [values.astype("<f4")]),
        Node("KeyAttrFlags", [np.array([LINEAR], dtype="<i4")]),
        Node("KeyAttrDataFloat", [np.zeros(4, dtype="<f4")]),
        Node("KeyAttrRefCount", [np.array([n], dtype="<i4")])])


def document(motion: Motion, metres_per_unit: float = 1.0) -> list[Node]:
    """The FBX node tree of ``motion`` (binary FBX 7.4 once encoded), lengths in units of
    ``metres_per_unit`` (``UnitScaleFactor`` is centimetres per unit)."""
    if metres_per_unit != 1.0:
        sk = motion.skeleton
        motion = motion.replace(skeleton=sk.replace(offsets=sk.offsets / metres_per_unit),
                                translations=motion.translations / metres_per_unit)
    sk = motion.skeleton
    J, F = len(sk), motion.frames
    if F == 0:
        raise ValueError("an FBX take needs at least one frame")
    ticks = np.round(motion.times * TICKS).astype("<i8")
    if np.any(np.diff(ticks) <= 0):
        raise ValueError("frames closer than one FBX tick (1/46186158000 s) cannot be keyed")
    face = set(motion.groups.get("face", np.zeros(0, int)).tolist())
    group_of = {}
    for g, idx in motion.groups.items():
        for j in idx.tolist():
            group_of.setdefault(j, []).append(g)
    ids = iter(range(1_000_000, 10 ** 12))
    model_id = [next(ids) for _ in range(J)]
    objects, links = [], []
    rest_euler = _euler_xyz(sk.rest)
    wr, wp = sk.rest_world()
    for j in range(J):
        kind = "Null" if j in face else "LimbNode"
        attr = next(ids)
        attr_props = [] if kind == "Null" else [Node("Properties70", [], [_p("Size", "double", "Number", "", 100.0)])]
        objects.append(_object("NodeAttribute", attr, sk.names[j], "NodeAttribute", kind,
                               attr_props + [Node("TypeFlags", [kind if kind == "Null" else "Skeleton"])]))
        props = [_p("RotationActive", "bool", "", "", 1), _p("InheritType", "enum", "", "", 1),
                 _p("DefaultAttributeIndex", "int", "Integer", "", 0),
                 _p("Lcl Translation", "Lcl Translation", "", "A", *map(float, sk.offsets[j])),
                 _p("Lcl Rotation", "Lcl Rotation", "", "A", *map(float, rest_euler[j])),
                 _p("Lcl Scaling", "Lcl Scaling", "", "A", 1.0, 1.0, 1.0)]
        if j in group_of:
            props.append(_p("mocapGroup", "KString", "", "U", ",".join(group_of[j])))
        objects.append(_object("Model", model_id[j], sk.names[j], "Model", kind, [
            Node("Version", [232]), Node("Properties70", [], props), Node("Shading", [True]),
            Node("Culling", ["CullingOff"])]))
        p = sk.parents[j]
        links.append(("OO", model_id[j], model_id[p] if p >= 0 else 0))
        links.append(("OO", attr, model_id[j]))
    pose = []
    world = np.zeros((J, 4, 4))
    world[:, :3, :3] = rot.to_matrix(wr)
    world[:, :3, 3] = wp
    world[:, 3, 3] = 1.0
    for j in range(J):  # FBX matrices are stored column after column (translation last)
        pose.append(Node("PoseNode", [], [Node("Node", [Int64(model_id[j])]),
                                         Node("Matrix", [np.ascontiguousarray(world[j].T).reshape(16)])]))
    objects.append(_object("Pose", next(ids), "BindPose", "Pose", "BindPose",
                           [Node("Type", ["BindPose"]), Node("Version", [100]), Node("NbPoseNodes", [J])] + pose))
    take = take_name(motion)
    start, stop = Int64(int(ticks[0])), Int64(int(ticks[-1]))
    stack, layer = next(ids), next(ids)
    objects.append(_object("AnimationStack", stack, take, "AnimStack", "", [Node("Properties70", [], [
        _p("LocalStart", "KTime", "Time", "", start), _p("LocalStop", "KTime", "Time", "", stop),
        _p("ReferenceStart", "KTime", "Time", "", start), _p("ReferenceStop", "KTime", "Time", "", stop)])]))
    objects.append(_object("AnimationLayer", layer, "BaseLayer", "AnimLayer", "", []))
    links.append(("OO", layer, stack))
    # each key the equivalent angle triple nearest the key before (q and -q give the same angles)
    euler = rot.continuous_euler(rot.to_euler(motion.rotations, "ZYX", degrees=True), degrees=True)[..., ::-1]
    turns = np.any(np.abs(rot.angle_between(motion.rotations, sk.rest[None])) > 1e-9, axis=0)
    moves = np.any(np.abs(motion.translations - sk.offsets) > 1e-9, axis=(0, 2))
    curves = 0
    for j in range(J):
        for prop, short, on, values in (("Lcl Rotation", "R", turns[j] or (j not in face and not moves[j]), euler),
                                        ("Lcl Translation", "T", moves[j], motion.translations)):
            if not on:
                continue
            node = next(ids)
            v = values[:, j]
            objects.append(_object("AnimationCurveNode", node, short, "AnimCurveNode", "", [Node("Properties70", [], [
                _p(f"d|{a}", "Number", "", "A", float(v[0, i])) for i, a in enumerate("XYZ")])]))
            links += [("OO", node, layer), ("OP", node, model_id[j], prop)]
            for i, a in enumerate("XYZ"):
                cid = next(ids)
                objects.append(_curve(cid, ticks, v[:, i]))
                links.append(("OP", cid, node, f"d|{a}"))
                curves += 1
    return _header(motion, take, ticks, J, curves, 100.0 * metres_per_unit) + [
        Node("Objects", [], objects),
        Node("Connections", [], [Node("C", [kind, Int64(a), Int64(b), *rest]) for kind, a, b, *rest in links]),
        Node("Takes", [], [Node("Current", [take]), Node("Take", [take], [
            Node("FileName", [re.sub(r"[^\w.-]", "_", take) + ".tak"]),
            Node("LocalTime", [Int64(int(ticks[0])), Int64(int(ticks[-1]))]),
            Node("ReferenceTime", [Int64(int(ticks[0])), Int64(int(ticks[-1]))])])])]


def _header(motion: Motion, take: str, ticks: np.ndarray, joints: int, curves: int, cm_per_unit: float) -> list[Node]:
    now = datetime.datetime.now()
    stamp = [Node(k, [v]) for k, v in (("Version", 1000), ("Year", now.year), ("Month", now.month), ("Day", now.day),
                                       ("Hour", now.hour), ("Minute", now.minute), ("Second", now.second),
                                       ("Millisecond", now.microsecond // 1000))]
    creator = "mocap (formats/fbx.py)"
    grid = motion.grid()
    mode, custom = _time_mode(float(grid[0] if grid is not None and grid[0] > 0 else motion.fps))
    settings = [_p("UpAxis", "int", "Integer", "", 1), _p("UpAxisSign", "int", "Integer", "", 1),
                _p("FrontAxis", "int", "Integer", "", 2), _p("FrontAxisSign", "int", "Integer", "", 1),
                _p("CoordAxis", "int", "Integer", "", 0), _p("CoordAxisSign", "int", "Integer", "", 1),
                _p("OriginalUpAxis", "int", "Integer", "", 1), _p("OriginalUpAxisSign", "int", "Integer", "", 1),
                _p("UnitScaleFactor", "double", "Number", "", cm_per_unit),
                _p("OriginalUnitScaleFactor", "double", "Number", "", cm_per_unit),
                _p("TimeMode", "enum", "", "", mode), _p("TimeProtocol", "enum", "", "", 2),
                _p("TimeSpanStart", "KTime", "Time", "", Int64(int(ticks[0]))),
                _p("TimeSpanStop", "KTime", "Time", "", Int64(int(ticks[-1]))),
                _p("CustomFrameRate", "double", "Number", "", custom)]
    counts = [("GlobalSettings", 1), ("NodeAttribute", joints), ("Model", joints), ("Pose", 1),
              ("AnimationStack", 1), ("AnimationLayer", 1), ("AnimationCurveNode", curves // 3),
              ("AnimationCurve", curves)]
    return [
        Node("FBXHeaderExtension", [], [
            Node("FBXHeaderVersion", [1003]), Node("FBXVersion", [VERSION]), Node("EncryptionType", [0]),
            Node("CreationTimeStamp", [], stamp), Node("Creator", [creator]),
            Node("SceneInfo", ["GlobalInfo\x00\x01SceneInfo", "UserData"], [
                Node("Type", ["UserData"]), Node("Version", [100]),
                Node("MetaData", [], [Node("Version", [100])] + [Node(k, [""]) for k in
                                                                 ("Title", "Subject", "Author", "Keywords",
                                                                  "Revision", "Comment")]),
                Node("Properties70", [], [])])]),
        Node("FileId", [FILE_ID]), Node("CreationTime", [CREATION_TIME]), Node("Creator", [creator]),
        Node("GlobalSettings", [], [Node("Version", [1000]), Node("Properties70", [], settings)]),
        Node("Documents", [], [Node("Count", [1]), Node("Document", [Int64(999_999), "Scene", "Scene"], [
            Node("Properties70", [], [_p("SourceObject", "object", "", ""),
                                      _p("ActiveAnimStackName", "KString", "", "", take)]),
            Node("RootNode", [Int64(0)])])]),
        Node("References", [], []),
        Node("Definitions", [], [Node("Version", [100]), Node("Count", [sum(c for _, c in counts)])] + [
            Node("ObjectType", [k], [Node("Count", [c])]) for k, c in counts])]


def write(path, motion: Motion, progress=None, replace: bool = True, units=None, **_options) -> None:
    """Write ``motion`` as binary FBX 7.4, lengths in ``units`` (a unit name or metres per
    unit); by default the unit a built-in target rig's FBX files use (``meta["fbx_units"]``:
    centimetres for Mixamo and the UE5 mannequin), else metres."""
    from formats.units import parse_units

    chosen = units if units is not None else motion.meta.get("fbx_units")
    try:
        data = encode_binary(document(motion, parse_units(chosen) if chosen is not None else 1.0), VERSION, FOOTER_CODE)
    except ValueError as e:
        raise FormatError(path, str(e)) from None
    with atomic_path(path, replace=replace) as tmp:
        tmp.write_bytes(data)
    if progress:
        progress(motion.frames)


# -- reading: the scene ---------------------------------------------------------


class _Scene:
    """Objects by id (node kind, name, subclass, properties with the templates' defaults,
    the node) and the connections of an FBX file."""

    def __init__(self, path, nodes: list[Node]):
        self.path = path
        top = {n.name: n for n in nodes}
        if "Objects" not in top:
            raise FormatError(path, "expected an Objects section (is this an FBX 7 file?)")
        templates = {}
        for t in (top.get("Definitions") or Node("")).all("ObjectType"):
            tpl = t.find("PropertyTemplate")
            if t.props and tpl is not None:
                templates[t.props[0]] = _props(tpl.find("Properties70"))
        self.objects = {}
        for n in top["Objects"].children:
            if len(n.props) < 2:
                continue
            oid, full = n.props[0], str(n.props[1])
            name = full.split("\x00\x01")[0] if "\x00\x01" in full else full.split("::", 1)[-1]
            sub = str(n.props[2]) if len(n.props) > 2 else ""
            self.objects[oid] = (n.name, name, sub, {**templates.get(n.name, {}), **_props(n.find("Properties70"))}, n)
        self.parents, self.children, self.targets, self.links = {}, {}, {}, []
        for c in (top.get("Connections") or Node("")).all("C"):
            if len(c.props) < 3:
                continue
            kind, child, parent = c.props[0], c.props[1], c.props[2]
            prop = c.props[3] if len(c.props) > 3 else None
            self.links.append((kind, child, parent, prop))
            if kind == "OO" and self.kind(child) == "Model" and (parent == 0 or self.kind(parent) == "Model"):
                self.parents[child] = parent
            self.children.setdefault(parent, []).append((child, prop))
            self.targets.setdefault(child, []).append((kind, parent, prop))
        header = top.get("FBXHeaderExtension") or Node("")
        flags = header.find("OtherFlags")
        definition = flags.value("TCDefinition") if flags is not None else None
        # time units: FBX 7's, unless a 1004+ header defines the newer ones (any value but 127)
        self.ticks = 141120000 if header.value("FBXHeaderVersion", 0) >= 1004 and definition not in (None, 127) \
            else TICKS
        settings = top.get("GlobalSettings")
        self.settings = _props(settings.find("Properties70")) if settings is not None else {}
        document = (top.get("Documents") or Node("")).find("Document")
        self.document = _props(document.find("Properties70")) if document is not None else {}

    def kind(self, oid) -> str | None:
        o = self.objects.get(oid)
        return o[0] if o else None

    def linked(self, parent, kind: str) -> list[tuple[int, str | None]]:
        """(id, property) of the objects of ``kind`` connected to ``parent``."""
        return [(c, p) for c, p in self.children.get(parent, []) if self.kind(c) == kind]


def _props(node: Node | None) -> dict:
    """Properties70 ``P: name, type, label, flags, values...`` as name -> values."""
    if node is None:
        return {}
    return {str(p.props[0]): p.props[4:] for p in node.all("P") if p.props}


def _vec(props: dict, name: str, default=(0.0, 0.0, 0.0)) -> np.ndarray:
    v = props.get(name)
    try:
        return np.array([float(x) for x in v[:3]]) if v is not None and len(v) >= 3 else np.array(default, float)
    except (TypeError, ValueError):
        return np.array(default, float)


def _num(props: dict, name: str, default):
    v = props.get(name)
    try:
        return type(default)(v[0]) if v else default
    except (TypeError, ValueError):
        return default


# -- reading: the skeleton --------------------------------------------------------


def _joints(scene: _Scene) -> list[int]:
    """Ids of the models that make the skeleton, parents first in the file's order: the
    limbs and the Null models below them; without limbs every Null model; without either
    every model (objects animated as rigid transforms)."""
    models = [oid for oid, o in scene.objects.items() if o[0] == "Model"]
    attr_sub = {}
    for kind, child, parent, _ in scene.links:
        if kind == "OO" and scene.kind(child) == "NodeAttribute" and scene.kind(parent) == "Model":
            attr_sub[parent] = scene.objects[child][2]
    limb = {m for m in models if scene.objects[m][2] in LIMBS or attr_sub.get(m) in LIMBS}
    null = {m for m in models if scene.objects[m][2] == "Null" or attr_sub.get(m) == "Null"}

    def under_limb(m):
        k = scene.parents.get(m)
        while k:
            if k in limb:
                return True
            k = scene.parents.get(k)
        return False

    chosen = limb | {m for m in null if under_limb(m)} if limb else null or set(models)
    if not chosen:
        raise FormatError(scene.path, "expected a skeleton: the file holds no models")
    kids = {}
    for m in models:
        kids.setdefault(scene.parents.get(m, 0), []).append(m)
    order = []
    stack = list(reversed(kids.get(0, [])))
    roots_seen = set(stack)
    orphans = [m for m in models if m not in roots_seen and scene.parents.get(m, 0) not in scene.objects]
    stack += list(reversed(orphans))
    while stack:  # depth first: every parent before its children
        m = stack.pop()
        if m in chosen:
            order.append(m)
        stack += list(reversed(kids.get(m, [])))
    lost = chosen - set(order)
    if lost:
        names = ", ".join(repr(scene.objects[m][1]) for m in sorted(lost)[:3])
        raise FormatError(scene.path, f"models {names} are their own ancestors (a cycle of parent connections)")
    return order


def _model_transform(props: dict) -> dict:
    """A model's static transform properties."""
    return {"T": _vec(props, "Lcl Translation"), "R": _vec(props, "Lcl Rotation"),
            "S": _vec(props, "Lcl Scaling", (1.0, 1.0, 1.0)),
            "pre": _vec(props, "PreRotation"), "post": _vec(props, "PostRotation"),
            "order": ORDERS.get(_num(props, "RotationOrder", 0), "XYZ"),
            "Roff": _vec(props, "RotationOffset"), "Rp": _vec(props, "RotationPivot"),
            "Soff": _vec(props, "ScalingOffset"), "Sp": _vec(props, "ScalingPivot"),
            "inherit": _num(props, "InheritType", 0)}


def _axes(scene: _Scene) -> np.ndarray:
    """The matrix taking the file's coordinates to right X, up Y, front Z."""
    def axis(name, default):
        i = _num(scene.settings, name, default)
        sign = _num(scene.settings, name + "Sign", 1)
        if i not in (0, 1, 2):
            raise FormatError(scene.path, f"GlobalSettings: {name} must be 0, 1 or 2, found {i}")
        return AXIS[i] * (1 if sign >= 0 else -1)

    a = np.stack([axis("CoordAxis", 0), axis("UpAxis", 1), axis("FrontAxis", 2)])
    if abs(np.linalg.det(a)) < 0.5:
        raise FormatError(scene.path, "GlobalSettings: CoordAxis, UpAxis and FrontAxis must be three different axes")
    return a


# -- reading: animation -------------------------------------------------------------


def _stack(scene: _Scene, take: str | None) -> tuple[int | None, list[str]]:
    stacks = [(oid, o[1]) for oid, o in scene.objects.items() if o[0] == "AnimationStack"]
    names = [n for _, n in stacks]
    if take is not None:
        hit = [oid for oid, n in stacks if n == take]
        if not hit:
            raise FormatError(scene.path, f"no take named {take!r}; the file's takes: "
                                          f"{', '.join(repr(n) for n in names) or 'none'}")
        return hit[0], names
    active = scene.document.get("ActiveAnimStackName")
    hit = [oid for oid, n in stacks if active and n == active[0]]
    return (hit or [oid for oid, _ in stacks] or [None])[0], names


def _curve_keys(scene: _Scene, oid: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Key times (ticks), values, interpolation flags and tangent data of an AnimationCurve."""
    node = scene.objects[oid][4]
    times = np.asarray(node.value("KeyTime", np.zeros(0)), dtype=np.int64)
    values = node.value("KeyValueFloat")
    if values is None:
        values = node.value("KeyValueDouble", np.zeros(0))
    values = np.asarray(values, dtype=np.float64)
    if len(times) != len(values) or np.any(np.diff(times) <= 0) or not np.all(np.isfinite(values)):
        raise FormatError(scene.path, f"AnimationCurve {oid}: expected increasing key times, one finite value each")
    flags = np.asarray(node.value("KeyAttrFlags", np.array([LINEAR])), dtype=np.int64)
    data = np.asarray(node.value("KeyAttrDataFloat", np.zeros(4, dtype=np.float32)))
    if data.dtype.kind in "iu":  # ASCII files write the floats' bit patterns as integers
        data = data.astype(np.int64).astype(np.uint32).view(np.float32)
    data = data.astype(np.float64)
    counts = np.asarray(node.value("KeyAttrRefCount", np.array([len(times)])), dtype=np.int64)
    n = len(times)
    if len(flags) == len(counts) and len(data) == 4 * len(counts) and counts.sum() == n and np.all(counts >= 0):
        flags, data = np.repeat(flags, counts), np.repeat(data.reshape(-1, 4), counts, axis=0)
    else:  # missing or inconsistent key attributes: linear keys
        flags, data = np.full(n, LINEAR), np.zeros((n, 4))
    return times, values, flags, data


def _channels(scene: _Scene, stack: int | None, joints: set) -> tuple[dict, list[str]]:
    """(model id, "T"/"R"/"S") -> [3 channels, each (keys...) or a default value], from the
    first layer of ``stack``; warnings."""
    warnings = []
    if stack is None:
        return {}, warnings
    layers = [c for c, _ in scene.linked(stack, "AnimationLayer")]
    if len(layers) > 1:
        warnings.append(f"the take has {len(layers)} animation layers: only the first is read")
    out = {}
    for node, _ in (scene.linked(layers[0], "AnimationCurveNode") if layers else []):
        props = scene.objects[node][3]
        for kind, parent, prop in scene.targets.get(node, []):
            if kind != "OP" or parent not in joints:
                continue
            what = {"Lcl Translation": "T", "Lcl Rotation": "R", "Lcl Scaling": "S"}.get(prop)
            if what is None:
                continue
            chans = [_num(props, f"d|{a}", 0.0) for a in "XYZ"]
            for curve, cprop in scene.linked(node, "AnimationCurve"):
                if cprop in ("d|X", "d|Y", "d|Z"):
                    chans["XYZ".index(cprop[-1])] = _curve_keys(scene, curve)
            out[(parent, what)] = chans
    return out, warnings


def _sample_times(channels: dict, fps: float | None, ticks: int) -> np.ndarray:
    """Ticks to sample: every key; the file's frame grid between the first and last key
    when every key lies on it (and the grid is not absurdly long: ``MAX_GRID`` frames)."""
    keys = [c[0] for chans in channels.values() for c in chans if isinstance(c, tuple)]
    if not keys:
        return np.zeros(1, dtype=np.int64)
    times = np.unique(np.concatenate(keys))
    if fps and len(times) > 1:
        step = ticks / fps
        frames = (times - times[0]) / step
        if np.all(np.abs(frames - np.round(frames)) < 1e-3):
            if frames[-1] >= MAX_GRID:
                return times
            grid = times[0] + np.round(np.arange(int(round(frames[-1])) + 1) * step).astype(np.int64)
            if len(times) < len(grid) <= MAX_GRID:
                return grid
    return times


def _check(path, scene_reader, *args):
    try:
        return scene_reader(*args)
    except FormatError:
        raise
    except NodeError as e:
        raise FormatError(path, f"not a readable FBX file ({e})", e.line) from None
    except (IndexError, KeyError, TypeError, ValueError, AttributeError) as e:
        raise FormatError(path, f"not a valid FBX scene: {e}") from None


def load(path) -> _Scene:
    """The scene of an FBX file."""
    return _check(path, _load, path)


def _load(path) -> _Scene:
    data = Path(path).read_bytes()
    ver, nodes = parse_nodes(data)
    if ver is not None and ver < 7000:
        raise FormatError(path, f"FBX version {ver / 1000:g} is older than 7.0: re-export as FBX 7 (2011 or later)")
    if ver is None and not any(n.name == "Objects" for n in nodes):
        raise FormatError(path, "expected an FBX file (no Objects section)")
    return _Scene(path, nodes)


def parse(path, units=None, take: str | None = None, **_options) -> Parsed:
    """Read an FBX file's skeleton and one take (``take``: its name) into arrays."""
    scene = load(path)
    return _check(path, _parse, scene, units, take)


def _parse(scene: _Scene, units, take) -> Parsed:
    path = scene.path
    joints = _joints(scene)
    index = {m: i for i, m in enumerate(joints)}
    # every model a joint's transform goes through: the joints and their model ancestors
    chain, seen = [], set()
    for m in joints:
        k, up = m, []
        while k and k not in seen and k in scene.objects:
            up.append(k)
            seen.add(k)
            k = scene.parents.get(k, 0)
        chain += reversed(up)
    mode = _num(scene.settings, "TimeMode", 0)
    fps = TIME_MODES.get(mode) or (_num(scene.settings, "CustomFrameRate", -1.0) if mode == CUSTOM_MODE else None)
    fps = fps if fps and fps > 0 else None
    stack, takes = _stack(scene, take)
    channels, warnings = _channels(scene, stack, set(chain))
    ticks = _sample_times(channels, fps, scene.ticks)
    F = len(ticks)
    keyed = sum(len(c[0]) for chans in channels.values() for c in chans if isinstance(c, tuple))
    bounds.check_samples(F, len(chain), keyed, path)
    statics = {m: _model_transform(scene.objects[m][3]) for m in chain}
    a = _axes(scene)
    worlds, rest_worlds = {}, {}
    scaled = []
    for m in chain:
        x = statics[m]
        tracks = {}
        for what in "TRS":
            chans = channels.get((m, what))
            if chans is None:
                tracks[what] = np.broadcast_to(x[what], (F, 3))
            else:
                tracks[what] = np.stack([fbx_curves.evaluate(*c, ticks, scene.ticks) if isinstance(c, tuple) else np.full(F, float(c))
                                         for c in chans], axis=-1)
        if np.any(np.abs(tracks["S"] - 1.0) > 1e-6) or np.any(np.abs(x["S"] - 1.0) > 1e-6):
            scaled.append(m)
        p = scene.parents.get(m, 0)
        worlds[m] = world_state(x, tracks["T"], tracks["R"], tracks["S"], worlds.get(p))
        rest_worlds[m] = world_state(x, x["T"][None], x["R"][None], x["S"][None], rest_worlds.get(p))
    parents = np.array([index.get(_nearest_joint(scene, m, index), -1) for m in joints], dtype=np.int64)
    world = np.stack([worlds[m][0] for m in joints], axis=1)  # (F, J, 4, 4)
    rest_world = np.stack([rest_worlds[m][0] for m in joints], axis=1)
    declared_up, a_applied = _up_of(a)
    if a_applied is not None:  # an unusual axis system: turned to ours here
        world = _in_axes(a_applied, world)
        rest_world = _in_axes(a_applied, rest_world)
        warnings.append("the file's axes (GlobalSettings) are turned to X right, Y up, Z front")
    rots, trans = locals_of_worlds(parents, world[..., :3, :3], world[..., :3, 3])
    rest_q, offsets = locals_of_worlds(parents, rest_world[..., :3, :3], rest_world[..., :3, 3])
    if any(m in index for m in scaled):
        which = ", ".join(repr(scene.objects[m][1]) for m in scaled[:5])
        warnings.append(f"models {which} scale: read as the rotations and positions the FBX transforms pose "
                        "(positions exact, the scale left out of the joint frames)")
    factor = _num(scene.settings, "UnitScaleFactor", 1.0)
    if units is not None:
        scale, why = float(units), "given"
    elif "UnitScaleFactor" in scene.settings and factor > 0:
        scale, why = factor / 100.0, "the file's UnitScaleFactor"
    else:
        scale, why = 0.01, "not stated: FBX's default, centimetres"
    names = numbered(scene.objects[m][1] for m in joints)
    groups = _groups(scene, joints)
    times = ticks / scene.ticks
    meta = {"format": "fbx", "source": str(path), "units": unit_name(scale), "unit_reason": why,
            "scale": scale, "fps": float(fps or (1.0 / np.median(np.diff(times)) if F > 1 else 30.0)),
            "takes": takes, "take": scene.objects[stack][1] if stack is not None else None, "warnings": warnings}
    return Parsed(tuple(names), parents, offsets, rest_q[0], times, rots, trans, groups=groups, meta=meta,
                  scale=scale, up=declared_up)


def _nearest_joint(scene: _Scene, m: int, index: dict):
    k = scene.parents.get(m, 0)
    while k and k not in index:
        k = scene.parents.get(k, 0)
    return k if k in index else None


def _up_of(a: np.ndarray) -> tuple[str, np.ndarray | None]:
    """("y" or "z", None) for the two usual axis systems, left to ``to_motion``; else
    ("y", the matrix to apply here)."""
    if np.allclose(a, np.eye(3)):
        return "y", None
    if np.allclose(a, [[1, 0, 0], [0, 0, 1], [0, -1, 0]]):
        return "z", None
    return "y", a


def _in_axes(a: np.ndarray, world: np.ndarray) -> np.ndarray:
    """World matrices in the axes ``a`` takes the file's to: a rotation turns the scene;
    a mirror (a left-handed file) is applied on both sides, so frames stay rotations."""
    m = np.eye(4)
    m[:3, :3] = a
    if np.linalg.det(a) > 0:
        return m @ world
    return m @ world @ m.T


def _groups(scene: _Scene, joints: list[int]) -> dict | None:
    groups: dict[str, list[int]] = {}
    for i, m in enumerate(joints):
        g = scene.objects[m][3].get("mocapGroup")
        for name in (str(g[0]).split(",") if g else []):
            groups.setdefault(name, []).append(i)
    return groups or None
