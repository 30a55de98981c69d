"""USD skeletal animation (UsdSkel) through usd-core's ``pxr``: .usda, .usdc, .usd.

Layout written: ``/Root`` SkelRoot (the default prim) holding ``Skeleton``
(joint paths, ``jointNames`` with the original names, world-space
``bindTransforms`` = concatenated local ``restTransforms``) and
``Animation`` (time-sampled joint-local translations and rotations, scales
authored once), bound through ``SkelBindingAPI`` on both the SkelRoot and the
Skeleton; per-joint confidence is the Skeleton's ``primvars:mocap:confidence``.
The face group is also written as an animated ``Face`` Points prim.

Sample times are time codes (``timeCodesPerSecond`` = the frame rate;
irregular times stay irregular). USD -> USD keeps everything within float32
precision; the optional double-precision copies (``mocap:*Double``, ignored
by other tools) make it bit-exact, and the reader uses them only while they
still agree with the standard float samples.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np

from formats.units import parse_units, unit_name
from formats.atomic import atomic_path, quiet_native_output
from formats.errors import FormatError
from formats import rotations as rot
from formats.motion import Motion, Skeleton, locals_of_worlds
from formats.parsed import Parsed
from formats.resolver import confine, resolve, root_of
from formats.skeletons import guess_groups

ROOT = "/Root"
META_KEY = "mocap:meta"
CONFIDENCE = "mocap:confidence"  # a constant primvar of the Skeleton: one value per joint
FRAMES_KEY = "mocap:frames"  # so a take of no frames reads back as none, not as one static pose
FACE_POINT_WIDTH = 0.004  # metres


def _pxr():
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt
    except ImportError as e:  # pragma: no cover - usd-core is a dependency
        raise FormatError(None, f"USD needs the usd-core package ({e}); pip install usd-core") from None
    return Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt


def prim_name(name: str) -> str:
    """A valid USD prim name for a joint name (``mixamorig:Hips`` -> ``mixamorig_Hips``)."""
    s = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return s if s and not s[0].isdigit() else f"_{s}"


def joint_paths(skeleton: Skeleton) -> list[str]:
    """Unique joint paths (``Hips/Spine/...``) from valid prim names."""
    paths: list[str] = []
    used: set[str] = set()
    for j, name in enumerate(skeleton.names):
        base = prim_name(name)
        p = skeleton.parents[j]
        prefix = paths[p] + "/" if p >= 0 else ""
        path, k = prefix + base, 0
        while path in used:
            k += 1
            path = f"{prefix}{base}_{k}"
        used.add(path)
        paths.append(path)
    return paths


def _matrices(q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """USD row-vector 4x4 matrices (rotation transposed, translation in the last row)."""
    m = np.zeros(q.shape[:-1] + (4, 4))
    m[..., :3, :3] = np.swapaxes(rot.to_matrix(q), -1, -2)
    m[..., 3, :3] = t
    m[..., 3, 3] = 1.0
    return m


def _from_matrices(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations (w, x, y, z) and translations from USD row-vector matrices (scale removed)."""
    r = np.swapaxes(m[..., :3, :3], -1, -2)
    r = np.where((np.linalg.det(r) < 0)[..., None, None], -r, r)  # a mirror: see motion.locals_of_worlds
    r = r / np.linalg.norm(r, axis=-2, keepdims=True)
    return rot.from_matrix(r), m[..., 3, :3].copy()


def _above(prim, codes) -> np.ndarray:
    """The Skeleton prim's local-to-world (row-vector 4x4) per time code."""
    _, _, Usd, UsdGeom, _, _ = _pxr()
    xf = UsdGeom.Xformable(prim)
    return np.array([np.array(xf.ComputeLocalToWorldTransform(Usd.TimeCode(c))) for c in (codes or [0.0])])


def _above_is_rigid(mats: np.ndarray) -> bool:
    """Whether the transforms above the Skeleton (``_above``) are rotations, moves and one
    constant uniform scale, which fold into the roots exactly."""
    linear = mats[:, :3, :3]
    sv = np.linalg.svd(linear, compute_uv=False)
    return bool(np.all(np.linalg.det(linear) > 0) and np.all(sv.max(axis=1) <= sv.min(axis=1) * (1 + 1e-4))
                and np.ptp(sv[:, 0]) <= 1e-4 * sv[0, 0])


def _above_skeleton(mats, parents, rest_q, offsets, rots, trans):
    """Fold the rigid transforms above the Skeleton (``_above``, ``_above_is_rigid``) into
    the roots as pxr's world transforms hold them: rotation and translation into the
    roots, the uniform scale into every bone."""
    if np.allclose(mats, np.eye(4), atol=1e-12):
        return rest_q, offsets, rots, trans
    linear = mats[:, :3, :3]
    scale = float(np.linalg.svd(linear[0], compute_uv=False)[0])
    r = rot.from_matrix(np.swapaxes(linear, -1, -2) / scale)  # row-vector matrices: transpose for column form
    move = mats[:, 3, :3]
    roots = np.asarray(parents) < 0
    rots, trans = rots.copy(), trans * scale
    rots[:, roots] = rot.mul(r[:, None], rots[:, roots])
    trans[:, roots] = rot.apply(r[:, None], trans[:, roots]) + move[:, None]
    rest_q, offsets = rest_q.copy(), offsets * scale
    rest_q[roots] = rot.mul(r[0], rest_q[roots])
    offsets[roots] = rot.apply(r[0], offsets[roots]) + move[0]
    return rest_q, offsets, rots, trans


def _unscaled(matrices: np.ndarray) -> np.ndarray:
    """Joints whose transforms (USD row-vector 4x4, any leading axes) scale, shear or
    mirror: a rotation holds none of these. Boolean per joint (last axis)."""
    lin = matrices[..., :3, :3]
    gram = np.einsum("...ij,...kj->...ik", lin, lin)
    bad = ~np.isclose(gram, np.eye(3), atol=1e-5).all(axis=(-1, -2)) | (np.linalg.det(lin) < 0)
    return bad.reshape(-1, matrices.shape[-3]).any(axis=0)


def _locals_of_rows(parents, worlds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``locals_of_worlds`` of row-vector 4x4 world matrices (pxr's convention)."""
    return locals_of_worlds(parents, np.swapaxes(worlds[..., :3, :3], -1, -2), worlds[..., 3, :3])


def _posed_by_pxr(query, codes, parents, rest_m, above):
    """Rest and per-code poses from pxr's own world transforms (the transforms ``above``
    the Skeleton included), for skeletons whose joints or ancestors scale, shear or mirror."""
    _, _, Usd, UsdGeom, _, _ = _pxr()
    rest_world = rest_m.copy()
    for j, p in enumerate(parents):  # parents come first; row vectors: world = local @ parentWorld
        rest_world[j] = rest_m[j] @ (rest_world[p] if p >= 0 else above[0])
    rest_q, offsets = _locals_of_rows(parents, rest_world)
    worlds = np.array([np.array(query.ComputeJointWorldTransforms(UsdGeom.XformCache(Usd.TimeCode(c))),
                                dtype=np.float64).reshape(-1, 4, 4) for c in codes]).reshape(len(codes), len(parents), 4, 4)
    rots, trans = _locals_of_rows(parents, worlds)
    return rest_q, offsets, rots, trans


def _time_codes(motion: Motion) -> tuple[float, np.ndarray]:
    """Time codes per second and the code of each frame."""
    grid = motion.grid()
    tcps = grid[0] if grid is not None and grid[0] > 0 else (motion.fps or 30.0)
    if motion.frames and grid is not None and abs(motion.times[0] * tcps - round(motion.times[0] * tcps)) < 0.01:
        return tcps, np.round(motion.times * tcps)  # on the grid: whole time codes
    return tcps, motion.times * tcps


def _json_safe(value):
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.integer, np.floating)):
        return value.item()
    return value if isinstance(value, (str, int, float, bool, type(None))) else str(value)


def write(path, motion: Motion, precise: bool = False, progress=None, replace: bool = True, **_options) -> None:
    """Write ``motion`` as UsdSkel; the extension picks text (.usda) or crate (.usdc/.usd).

    Per frame, only what a UsdSkel consumer reads: rotations (quatf), translations
    (float3) and the confidence primvar (float per joint, on the Skeleton); scales
    and an unchanging confidence are authored once. ``precise``: also store
    double-precision copies (``mocap:*Double``), for USD -> USD round trips that
    must be bit-exact (about three times the size; other tools ignore them).
    ``progress``: called with the number of frames written so far.
    """
    if Path(path).suffix.lower() == ".usdz":
        raise FormatError(path, "USDZ packages are read, not written: write .usdc (and package it with usdzip)")
    Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt = _pxr()
    sk = motion.skeleton
    paths = joint_paths(sk)
    tcps, codes = _time_codes(motion)
    with atomic_path(path, replace=replace) as tmp:
        stage = _pxr_call(lambda: Usd.Stage.CreateNew(str(tmp)), path, tmp)
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        stage.SetTimeCodesPerSecond(tcps)
        stage.SetFramesPerSecond(tcps)
        if motion.frames:
            stage.SetStartTimeCode(float(codes[0]))
            stage.SetEndTimeCode(float(codes[-1]))
        root = UsdSkel.Root.Define(stage, ROOT)
        stage.SetDefaultPrim(root.GetPrim())
        skel = UsdSkel.Skeleton.Define(stage, ROOT + "/Skeleton")
        anim = UsdSkel.Animation.Define(stage, ROOT + "/Animation")
        joints = Vt.TokenArray(paths)
        skel.CreateJointsAttr(joints)
        skel.CreateJointNamesAttr(Vt.TokenArray(list(sk.names)))
        rest_wr, rest_wp = sk.rest_world()
        skel.CreateBindTransformsAttr(Vt.Matrix4dArray.FromNumpy(_matrices(rest_wr, rest_wp)))
        skel.CreateRestTransformsAttr(Vt.Matrix4dArray.FromNumpy(_matrices(sk.rest, sk.offsets)))
        for api_prim in (root.GetPrim(), skel.GetPrim()):
            UsdSkel.BindingAPI.Apply(api_prim).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
        sprim = skel.GetPrim()
        for name, idx in motion.groups.items():
            sprim.CreateAttribute(f"mocap:groups:{prim_name(name)}", Sdf.ValueTypeNames.IntArray, custom=True) \
                .Set(Vt.IntArray([int(i) for i in idx]))
        sprim.CreateAttribute("mocap:groupNames", Sdf.ValueTypeNames.StringArray, custom=True) \
            .Set(Vt.StringArray(list(motion.groups)))

        anim.CreateJointsAttr(joints)
        t_attr = anim.CreateTranslationsAttr()
        r_attr = anim.CreateRotationsAttr()
        anim.CreateScalesAttr().Set(Vt.Vec3hArray.FromNumpy(np.ones((len(sk), 3), dtype=np.float16)))
        aprim = anim.GetPrim()
        conf = motion.confidence
        steady = not motion.frames or bool(np.all(conf == conf[:1]))
        c_attr = UsdGeom.PrimvarsAPI(sprim).CreatePrimvar(CONFIDENCE, Sdf.ValueTypeNames.FloatArray,
                                                         UsdGeom.Tokens.constant, len(sk))
        if steady and motion.frames:
            c_attr.Set(Vt.FloatArray.FromNumpy(conf[0]))
        if precise:
            pr_attr = aprim.CreateAttribute("mocap:rotationsDouble", Sdf.ValueTypeNames.QuatdArray, custom=True)
            pt_attr = aprim.CreateAttribute("mocap:translationsDouble", Sdf.ValueTypeNames.Double3Array, custom=True)
        # seconds exactly, where code / timeCodesPerSecond would round in the last bit
        aprim.CreateAttribute("mocap:times", Sdf.ValueTypeNames.DoubleArray, custom=True) \
            .Set(Vt.DoubleArray.FromNumpy(motion.times))
        xyzw = rot.continuous(motion.rotations, axis=0)[..., [1, 2, 3, 0]]  # no sign flips between samples
        xyzw32, trans32 = xyzw.astype(np.float32), motion.translations.astype(np.float32)
        face = _face_points(stage, motion, UsdGeom, Vt, Sdf)
        for f, code in enumerate(codes):
            tc = Usd.TimeCode(float(code))
            t_attr.Set(Vt.Vec3fArray.FromNumpy(trans32[f]), tc)
            r_attr.Set(Vt.QuatfArray.FromNumpy(xyzw32[f]), tc)
            if not steady:
                c_attr.Set(Vt.FloatArray.FromNumpy(conf[f]), tc)
            if precise:
                pr_attr.Set(Vt.QuatdArray.FromNumpy(np.ascontiguousarray(xyzw[f])), tc)
                pt_attr.Set(Vt.Vec3dArray.FromNumpy(np.ascontiguousarray(motion.translations[f])), tc)
            if face is not None:
                face(f, tc)
            if progress and f % 500 == 499:
                progress(f + 1)
        stage.GetRootLayer().customLayerData = {META_KEY: json.dumps(_json_safe(motion.meta)),
                                                FRAMES_KEY: motion.frames}
        _pxr_call(stage.GetRootLayer().Save, path, tmp)


def _pxr_call(call, path, tmp):
    """``call()`` with pxr's diagnostics off the terminal; a failure (an exception or a
    false result) is one ``FormatError`` naming the target, not the temporary file."""
    with quiet_native_output() as printed:
        try:
            result = call()
        except Exception:  # pxr raises Tf.ErrorException on some failures, returns False on others
            result = False
        said = printed()
    if result:
        return result
    free = shutil.disk_usage(Path(tmp).parent).free
    if free < 1 << 20 or "No space" in said:
        raise FormatError(path, "the disk is full; nothing was written")
    first = next((line.strip() for line in said.splitlines() if line.strip()), "USD could not write the layer")
    raise FormatError(path, f"could not write ({first.replace(str(tmp), str(path))[:200]}); nothing was written")


def _face_points(stage, motion: Motion, UsdGeom, Vt, Sdf):
    """Define the ``Face`` Points prim; returns a per-frame writer, or None without a face group."""
    idx = motion.groups.get("face")
    if idx is None or not len(idx):
        return None
    sk = motion.skeleton
    is_parent = np.zeros(len(sk), dtype=bool)
    is_parent[sk.parents[sk.parents >= 0]] = True
    points_idx = np.array([i for i in idx if not is_parent[i]], dtype=np.int64)
    if not len(points_idx):
        return None
    _, wp = motion.world()
    pts = UsdGeom.Points.Define(stage, ROOT + "/Face")
    pts.CreateIdsAttr(Vt.Int64Array([int(i) for i in range(len(points_idx))]))
    pts.CreateWidthsAttr(Vt.FloatArray([FACE_POINT_WIDTH] * len(points_idx)))
    pts.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
    conf = UsdGeom.PrimvarsAPI(pts).CreatePrimvar("confidence", Sdf.ValueTypeNames.FloatArray,
                                                  UsdGeom.Tokens.vertex)
    p_attr = pts.CreatePointsAttr()
    extent_attr = pts.CreateExtentAttr()

    def write_frame(f, tc):
        p = wp[f, points_idx].astype(np.float32)
        p_attr.Set(Vt.Vec3fArray.FromNumpy(p), tc)
        lo, hi = p.min(axis=0) - FACE_POINT_WIDTH / 2, p.max(axis=0) + FACE_POINT_WIDTH / 2
        extent_attr.Set(Vt.Vec3fArray.FromNumpy(np.stack([lo, hi])), tc)
        conf.Set(Vt.FloatArray.FromNumpy(motion.confidence[f, points_idx]), tc)

    return write_frame


# -- reading ------------------------------------------------------------------


_CLIP_ASSETS = ("assetPaths", "manifestAssetPath", "templateAssetPath")  # a clip set's entries that name layers


def _clip_assets(layer) -> list[str]:
    """Asset paths of the value clips the layer's prims name (layers pxr opens when values
    are read): each clip set's ``assetPaths``, ``manifestAssetPath`` and template (its
    ``#`` as a digit), and the older ``clipAssetPaths``-style metadata."""
    found = []

    def visit(at):
        spec = layer.GetPrimAtPath(at) if at.IsPrimPath() else None
        if spec is None:
            return
        sets = list(spec.GetInfo("clips").values()) if spec.HasInfo("clips") else []
        sets.append({key: spec.GetInfo("clip" + key[0].upper() + key[1:]) for key in _CLIP_ASSETS
                     if spec.HasInfo("clip" + key[0].upper() + key[1:])})
        for clip_set in sets:
            for key in _CLIP_ASSETS:
                value = clip_set.get(key)
                for a in (list(value) if key == "assetPaths" and value is not None else [value]):
                    p = getattr(a, "path", a)
                    if isinstance(p, str) and p:
                        found.append(p.replace("#", "0"))

    layer.Traverse("/", visit)
    return found


def _layers(path, allow_outside: bool) -> list:
    """The root layer and every layer it composes (sublayers, references, payloads, value
    clips), each opened once, refusing one that lies outside the root file's folder
    (``formats.resolver``) or is missing, before pxr composes any of them."""
    from pxr import Ar, Sdf

    root = root_of(path)
    layers, seen, todo = [], set(), [str(Path(path).resolve())]
    while todo:
        ident = todo.pop()
        if ident in seen:
            continue
        seen.add(ident)
        try:
            with quiet_native_output():
                layer = Sdf.Layer.FindOrOpen(ident)
        except Exception as e:  # Tf.ErrorException
            raise FormatError(path, _pxr_reason(e, ident)) from None
        if layer is None:
            raise FormatError(path, "not a readable USD layer" if not layers else
                              f"refers to the layer {ident!r}, which is missing or not USD")
        layers.append(layer)
        for asset in list(layer.GetCompositionAssetDependencies()) + _clip_assets(layer):
            if not asset:
                continue
            resolve(path, asset, root=root, base=Path(layer.realPath).parent, allow_outside=allow_outside)
            target = layer.ComputeAbsolutePath(asset)
            outer = Ar.SplitPackageRelativePathOuter(target)[0] if Ar.IsPackageRelativePath(target) else target
            confine(path, Path(outer), root, asset, allow_outside)
            if not Path(outer).is_file():
                raise FormatError(path, f"refers to {asset!r}, which is missing")
            todo.append(target)
    return layers


def _pxr_reason(e: Exception, ident: str = "") -> str:
    """pxr's message (``Error in '...' at line N in file ...: 'what'``) as a short reason."""
    quoted = re.findall(r"'([^']*)'", str(e))
    what = re.sub(r"\s*@[^@]*@", "", quoted[-1]).strip() if quoted else ""
    return f"not a readable USD layer{': ' + what if what else ''}"


def _open(path, allow_outside: bool = False):
    _, _, Usd, _, _, _ = _pxr()
    if not Path(path).is_file():
        raise FormatError(path, "no such file")
    layers = _layers(path, allow_outside)  # held open, so the stage composes these very layers
    try:
        stage = Usd.Stage.Open(layers[0])
    except Exception as e:  # pxr raises Tf.ErrorException: "Error in '...' at line N in file ...: 'what'"
        raise FormatError(path, _pxr_reason(e)) from None
    if stage is None:
        raise FormatError(path, "not a readable USD layer")
    return stage


def skeletons_of(stage, UsdSkel) -> list:
    """Every UsdSkel Skeleton of the stage: (prim path, joint count)."""
    return [(str(p.GetPath()), len(UsdSkel.Skeleton(p).GetJointsAttr().Get() or []))
            for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)]


def _find_skeleton(stage, path, UsdSkel, which: str | None = None):
    """The Skeleton at ``which``, else the first that has joints."""
    found = skeletons_of(stage, UsdSkel)
    if not found:
        raise FormatError(path, "expected a UsdSkel Skeleton prim, found none")
    listed = ", ".join(f"{p} ({n} joints)" for p, n in found)
    if which is not None:
        prim = stage.GetPrimAtPath(which) if which.startswith("/") else None
        if prim is None or not prim.IsValid() or not prim.IsA(UsdSkel.Skeleton):
            raise FormatError(path, f"--skeleton {which}: no Skeleton there; the stage has {listed}")
        return UsdSkel.Skeleton(prim), found
    with_joints = [p for p, n in found if n]
    if not with_joints:
        raise FormatError(path, f"expected joints on a Skeleton, found none on {listed}")
    return UsdSkel.Skeleton(stage.GetPrimAtPath(with_joints[0])), found


def unique_names(joints) -> list[str]:
    """A name per joint path: its last component, or as many trailing components as make
    it unique, joined by ``_`` (``LHand/Index/Mid`` -> ``LHand_Index_Mid`` when ``Mid``
    and ``Index_Mid`` repeat)."""
    parts = [str(j).split("/") for j in joints]
    depth = [1] * len(parts)
    while True:
        names = ["_".join(p[-d:]) for p, d in zip(parts, depth)]
        seen: dict[str, int] = {}
        for n in names:
            seen[n] = seen.get(n, 0) + 1
        repeated = [i for i, n in enumerate(names) if seen[n] > 1 and depth[i] < len(parts[i])]
        if not repeated:
            return names
        for i in repeated:
            depth[i] += 1


def _array(value, width: int) -> np.ndarray:
    return np.array(value, dtype=np.float64).reshape(-1, width) if value is not None else np.zeros((0, width))


def parse(path, units=None, skeleton: str | None = None, allow_outside: bool = False, **_options) -> Parsed:
    """Read a UsdSkel Skeleton of a stage (``skeleton``: its prim path; default the first
    with joints) and its animation into arrays (``formats.parsed``) as pxr poses it: the
    transforms of the prims above the Skeleton included, samples at their own times, in
    stage units (``metersPerUnit`` unless ``units`` says otherwise) with the stage's
    ``upAxis`` for ``to_motion``. ``meta["skeletons"]`` lists every Skeleton of the stage.
    Layers it composes must lie inside the file's folder unless ``allow_outside``."""
    Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt = _pxr()
    stage = _open(path, allow_outside)
    skel, found = _find_skeleton(stage, path, UsdSkel, skeleton)
    joints = list(skel.GetJointsAttr().Get() or [])
    if not joints:
        raise FormatError(path, f"expected joints on {skel.GetPath()}, found none")
    topo = UsdSkel.Topology(joints)
    ok, why = topo.Validate()
    if not ok:
        raise FormatError(path, f"invalid skeleton topology: {why}")
    parents = np.array(topo.GetParentIndices(), dtype=np.int64)
    names = list(skel.GetJointNamesAttr().Get() or [])
    if len(names) != len(joints) or len(set(names)) != len(names):
        names = unique_names(joints)
    rest_m = skel.GetRestTransformsAttr().Get()
    if rest_m is None or len(rest_m) != len(joints):
        bind = np.array(skel.GetBindTransformsAttr().Get() or [], dtype=np.float64).reshape(-1, 4, 4)
        if len(bind) != len(joints):
            raise FormatError(path, "expected restTransforms or bindTransforms for every joint")
        local = bind.copy()
        has = parents >= 0
        # row-vector convention: world = local @ parentWorld  =>  local = world @ inv(parentWorld)
        local[has] = bind[has] @ np.linalg.inv(bind[parents[has]])
        rest_m = local
    rest_m = np.array(rest_m, dtype=np.float64).reshape(-1, 4, 4)
    rest_q, offsets = _from_matrices(rest_m)

    stage_up = str(UsdGeom.GetStageUpAxis(stage)).lower()
    if units is not None:
        mpu, why = parse_units(units), "from --units"
    elif stage.HasAuthoredMetadata(UsdGeom.Tokens.metersPerUnit):
        mpu, why = UsdGeom.GetStageMetersPerUnit(stage), "the stage's metersPerUnit"
    else:
        mpu, why = UsdGeom.GetStageMetersPerUnit(stage), "metersPerUnit not authored: USD's fallback"
    tcps = stage.GetTimeCodesPerSecond() or 24.0

    query = UsdSkel.Cache().GetSkelQuery(skel)
    anim_query = query.GetAnimQuery() if query else None
    anim_prim = anim_query.GetPrim() if anim_query else None
    codes = list(anim_query.GetJointTransformTimeSamples()) if anim_query else []
    if not codes and stage.GetRootLayer().customLayerData.get(FRAMES_KEY) != 0:
        codes = [stage.GetStartTimeCode() if stage.HasAuthoredTimeCodeRange() else 0.0]
    frames, J = len(codes), len(joints)
    rots = np.broadcast_to(rest_q, (frames, J, 4)).copy()
    trans = np.broadcast_to(offsets, (frames, J, 3)).copy()
    conf = np.ones((frames, J), dtype=np.float32)
    scaled = _unscaled(rest_m)
    if anim_query:
        anim = UsdSkel.Animation(anim_prim)
        anim_joints = list(anim.GetJointsAttr().Get() or [])
        index = {str(j): i for i, j in enumerate(joints)}
        cols = np.array([index.get(str(j), -1) for j in anim_joints], dtype=np.int64)
        sel = cols >= 0
        precise_r = anim_prim.GetAttribute("mocap:rotationsDouble")
        precise_t = anim_prim.GetAttribute("mocap:translationsDouble")
        primvar = UsdGeom.PrimvarsAPI(skel.GetPrim()).GetPrimvar(CONFIDENCE)
        c_attr = primvar.GetAttr() if primvar else anim_prim.GetAttribute(CONFIDENCE)  # older files: on the Animation
        for f, code in enumerate(codes):
            tc = Usd.TimeCode(code)
            t, r, s = anim_query.ComputeJointLocalTransformComponents(tc)
            if s is not None and len(s) == len(cols):
                scaled[cols[sel & ~np.isclose(_array(s, 3), 1.0, atol=1e-3).all(axis=1)]] = True
            t = _array(t, 3)
            r = rot.normalize(_array(r, 4)[:, [3, 0, 1, 2]])
            if precise_r and precise_t:
                pr = _array(precise_r.Get(tc), 4)
                pt = _array(precise_t.Get(tc), 3)
                if pr.shape == r.shape and np.allclose(pr[:, [3, 0, 1, 2]], r, atol=1e-6) \
                        and pt.shape == t.shape and np.array_equal(pt.astype(np.float32), t.astype(np.float32)):
                    r, t = pr[:, [3, 0, 1, 2]], pt
            if len(r) == len(cols):
                rots[f, cols[sel]] = r[sel]
            if len(t) == len(cols):
                trans[f, cols[sel]] = t[sel]
            if c_attr:
                c = c_attr.Get(tc)
                if c is not None and len(c) == J:
                    conf[f] = np.array(c, dtype=np.float32)
    warnings = []
    above = _above(skel.GetPrim(), codes)
    if scaled.any() or not _above_is_rigid(above):
        rest_q, offsets, rots, trans = _posed_by_pxr(query, codes, parents, rest_m, above)
        which = ("joints " + ", ".join(repr(str(names[j])) for j in np.flatnonzero(scaled)[:5])
                 if scaled.any() else "the prims above the Skeleton")
        warnings.append(f"{which} scale, shear or mirror: read as the rotations and positions pxr poses "
                        "(positions exact, the scale left out of the joint frames)")
    else:
        rest_q, offsets, rots, trans = _above_skeleton(above, parents, rest_q, offsets, rots, trans)
    meta = _read_meta(stage)
    groups = _read_groups(skel.GetPrim(), names)
    step = float(np.median(np.diff(codes))) if len(codes) > 1 else 1.0
    meta.update({"format": "usd", "source": str(path), "fps": float(tcps / step), "units": unit_name(mpu),
                 "unit_reason": why,
                 "scale": float(mpu), "time_codes_per_second": float(tcps), "skeleton": str(skel.GetPath()),
                 "skeletons": {p: n for p, n in found}})
    meta["warnings"] = list(meta.get("warnings", [])) + warnings
    times = np.array(codes, dtype=np.float64) / tcps
    exact = anim_prim.GetAttribute("mocap:times").Get() if anim_prim and anim_prim.GetAttribute("mocap:times") else None
    if exact is not None and len(exact) == frames and np.allclose(np.array(exact), times, rtol=1e-12, atol=1e-12):
        times = np.array(exact, dtype=np.float64)
    return Parsed(tuple(str(n) for n in names), parents, offsets, rest_q, times, rots, trans, conf, groups, meta,
                  scale=float(mpu), up=stage_up)


def _read_meta(stage) -> dict:
    raw = stage.GetRootLayer().customLayerData.get(META_KEY)
    try:
        meta = json.loads(raw) if raw else {}
    except (TypeError, ValueError):
        meta = {}
    meta.pop("warnings", None)
    return {("source_format" if k == "format" else k): v for k, v in meta.items() if k not in ("source",)}


def _read_groups(prim, names) -> dict:
    order = prim.GetAttribute("mocap:groupNames")
    group_names = list(order.Get() or []) if order else []
    groups = {}
    for g in group_names:
        attr = prim.GetAttribute(f"mocap:groups:{prim_name(g)}")
        if attr and attr.Get() is not None:
            idx = [int(i) for i in attr.Get() if 0 <= int(i) < len(names)]
            groups[g] = idx
    return groups or guess_groups(names)


def validate(path) -> list[str]:
    """Errors that ``pxr.UsdValidation`` (all validators, UsdSkel's included) finds in ``path``."""
    from pxr import UsdValidation

    stage = _open(path)
    ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    errors = ctx.Validate(stage)
    return [f"{e.GetName()}: {e.GetMessage()}" for e in errors
            if e.GetType() == UsdValidation.ValidationErrorType.Error]
