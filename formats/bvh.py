"""BVH (Biovision hierarchy): reading every dialect real files use, and writing.

Rotation channels are intrinsic Euler angles in degrees, applied in the
order the channels are listed (``Zrotation Xrotation Yrotation`` is
``Rz @ Rx @ Ry``), per joint. Position channels replace the matching OFFSET
component. End Sites become joints named ``<parent>_End`` (listed in
``meta["bvh"]["end_sites"]`` so they are written back as End Sites).
BVH has no units: the reader detects the likely unit from the skeleton's
size (or takes ``scale``, metres per file unit) and returns metres.
"""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np

from formats import bounds
from formats.atomic import atomic_open
from formats.errors import FormatError, warning
from formats.text import as_utf8, check_lines, decode_text
from formats.units import detect as detect_units
from formats.units import HUMAN_STATURE, UNITS, looks_human, parse_units, stature, unit_name
from formats import rotations as rot
from formats.motion import Motion
from formats.parsed import Parsed

CHANNELS = {c.lower(): c for c in ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")}

# Candidate file units (metres per unit) and the range of performer sizes they make plausible.


class _Joint:
    __slots__ = ("name", "parent", "offset", "channels", "line", "end_site")

    def __init__(self, name, parent, line, end_site=False):
        self.name, self.parent, self.line, self.end_site = name, parent, line, end_site
        self.offset = None
        self.channels: list[str] = []


def _tokens(lines, path):
    """Hierarchy tokens ``(lineno, token)`` up to MOTION; returns (tokens, motion line index)."""
    out = []
    depth = 0  # of braces so far, so a hierarchy nested past bounds.MAX_DEPTH stops here, not after
    for i, line in enumerate(lines):
        toks = line.split()
        if not toks:
            continue
        if toks[0] == "MOTION":
            return out, i
        depth += line.count("{") - line.count("}")
        if depth > bounds.MAX_DEPTH + 1:
            bounds.check_depth(depth - 1, path, i + 1)
        for k, tok in enumerate(toks):
            if tok in ("ROOT", "JOINT"):
                # the name is the rest of the line (names may hold spaces), less a trailing '{'
                rest = line.split(tok, 1)[1].strip() if k == 0 else " ".join(toks[k + 1:])
                brace = rest.endswith("{")
                name = rest[:-1].rstrip() if brace else rest
                if not name:
                    raise FormatError(path, f"expected a joint name after {tok}", i + 1)
                out.extend([(i + 1, tok), (i + 1, ("NAME", name))] + ([(i + 1, "{")] if brace else []))
                break
            out.append((i + 1, tok))
    raise FormatError(path, "expected 'MOTION' after the hierarchy, found the end of the file", len(lines) or None)


def _number(path, tok, lineno, what="a number"):
    if tok is None:
        raise FormatError(path, f"expected {what}, found the end of the line", lineno)
    try:
        value = float(tok)
    except (TypeError, ValueError):
        raise FormatError(path, f"expected {what}, found {tok!r}", lineno) from None
    if not np.isfinite(value):
        raise FormatError(path, f"expected a finite number, found {tok!r}", lineno)
    return value


def _parse_hierarchy(tokens, path, motion_line):
    if not tokens or tokens[0][1] != "HIERARCHY":
        lineno, tok = tokens[0] if tokens else (motion_line + 1, "MOTION")
        raise FormatError(path, f"expected 'HIERARCHY', found {tok!r}", lineno)
    joints: list[_Joint] = []
    stack: list[int] = []
    i, n = 1, len(tokens)

    def take():
        nonlocal i
        if i >= n:
            raise FormatError(path, "the hierarchy ends before its joints are closed", motion_line + 1)
        t = tokens[i]
        i += 1
        return t

    def expect(word):
        lineno, tok = take()
        if tok != word:
            raise FormatError(path, f"expected {word!r}, found {_show(tok)}", lineno)

    while i < n:
        lineno, tok = take()
        if tok in ("ROOT", "JOINT"):
            if tok == "ROOT" and stack:
                raise FormatError(path, "expected '}' to close the previous joint before 'ROOT'", lineno)
            if tok == "JOINT" and not stack:
                raise FormatError(path, "expected 'ROOT', found 'JOINT' outside any joint", lineno)
            if stack and joints[stack[-1]].end_site:
                raise FormatError(path, "expected '}' closing End Site, found a joint inside it", lineno)
            _, named = take()
            if not isinstance(named, tuple):
                raise FormatError(path, f"expected a joint name after {tok}, found {named!r}", lineno)
            joints.append(_Joint(named[1], stack[-1] if stack else -1, lineno))
            expect("{")
            stack.append(len(joints) - 1)
            if len(stack) > bounds.MAX_DEPTH + 1:
                bounds.check_depth(len(stack) - 1, path, lineno)
        elif tok in ("End", "end"):
            if not stack or joints[stack[-1]].end_site:
                raise FormatError(path, "expected 'End Site' only inside a joint", lineno)
            lineno2, site = take()
            if not isinstance(site, str) or site.lower() != "site":
                raise FormatError(path, f"expected 'Site' after 'End', found {_show(site)}", lineno2)
            joints.append(_Joint(None, stack[-1], lineno, end_site=True))
            expect("{")
            stack.append(len(joints) - 1)
        elif tok == "OFFSET":
            if not stack:
                raise FormatError(path, "expected 'ROOT', found 'OFFSET' outside any joint", lineno)
            j = joints[stack[-1]]
            if j.offset is not None:
                raise FormatError(path, "expected one OFFSET per joint, found a second", lineno)
            vals = []
            for _ in range(3):
                ln, t = tokens[i] if i < n else (lineno, None)
                if ln != lineno:
                    t = None
                vals.append(_number(path, t, lineno, "three OFFSET numbers"))
                i += 1
            j.offset = vals
        elif tok == "CHANNELS":
            if not stack:
                raise FormatError(path, "expected 'ROOT', found 'CHANNELS' outside any joint", lineno)
            j = joints[stack[-1]]
            if j.end_site:
                raise FormatError(path, "expected no CHANNELS in an End Site", lineno)
            if j.channels:
                raise FormatError(path, "expected one CHANNELS line per joint, found a second", lineno)
            ln, t = take()
            count = _number(path, t if ln == lineno else None, lineno, "a channel count")
            if count != int(count) or not 0 <= count <= 6:
                raise FormatError(path, f"expected a channel count from 0 to 6, found {t!r}", lineno)
            names = []
            for _ in range(int(count)):
                ln, t = take()
                if ln != lineno:
                    raise FormatError(path, f"expected {int(count)} channel names, found {len(names)}", lineno)
                c = CHANNELS.get(t.lower()) if isinstance(t, str) else None
                if c is None:
                    known = ", ".join(CHANNELS.values())
                    raise FormatError(path, f"expected a channel name ({known}), found {_show(t)}", ln)
                if c in names:
                    raise FormatError(path, f"expected each channel once, found {c} twice", ln)
                names.append(c)
            j.channels = names
        elif tok == "}":
            if not stack:
                raise FormatError(path, "unbalanced '}': no joint is open here", lineno)
            j = joints[stack.pop()]
            if j.offset is None:
                what = "End Site" if j.end_site else f"joint {j.name!r}"
                raise FormatError(path, f"expected 'OFFSET' in {what}, found '}}'", lineno)
        else:
            raise FormatError(
                path, f"expected 'OFFSET', 'CHANNELS', 'JOINT', 'End Site' or '}}', found {_show(tok)}", lineno
            )
    if stack:
        raise FormatError(path, f"unbalanced braces: {len(stack)} joint(s) not closed before 'MOTION'", motion_line + 1)
    if not joints:
        raise FormatError(path, "expected 'ROOT' in the hierarchy, found none", motion_line + 1)
    return joints


def _show(tok) -> str:
    return repr(tok[1]) if isinstance(tok, tuple) else repr(tok)


def _name_joints(joints, path, warnings):
    """Unique names: End Sites become ``<parent>_End``; duplicates get ``.001`` suffixes."""
    used: set[str] = set()
    for j in joints:
        base = f"{joints[j.parent].name}_End" if j.end_site else j.name
        name, k = base, 0
        while name in used:
            k += 1
            name = f"{base}.{k:03d}"
        if name != base and not j.end_site:
            warnings.append(warning(path, f"joint name {base!r} repeats; renamed {name!r}", j.line))
        j.name = name
        used.add(name)


def _frame_rate(text: str) -> float:
    """The rate a 'Frame Time' text means: exactly 1 / Frame Time, unless that is not a
    whole number and the text is the rounding (to its own decimals) of 1/N for one
    integer N only (``0.0083333`` -> 120; ``0.04`` -> 25, ``0.008`` -> 125 exactly)."""
    ft = float(text)
    exact = 1.0 / ft
    if abs(exact - round(exact)) <= 1e-9 * exact:
        return float(round(exact))
    mantissa = text.lower().split("e")[0]
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    if "e" in text.lower():
        return exact
    tol = 0.5 * 10.0 ** -decimals
    low, high = int(np.floor(1.0 / (ft + tol))), int(np.ceil(1.0 / max(ft - tol, 1e-12)))
    if high - low > 1000:
        return exact
    rounded = [n for n in range(max(low, 1), high + 1) if abs(ft - 1.0 / n) <= tol * (1 + 1e-9)]
    return float(rounded[0]) if len(rounded) == 1 else exact


def _motion_header(lines, start, path):
    """Parse 'Frames:' and 'Frame Time:' after MOTION; returns (frames, frame_time_text, data start)."""
    found = {}
    i = start + 1
    for key in ("Frames", "Frame Time"):
        while i < len(lines) and not lines[i].strip():
            i += 1
        if i >= len(lines):
            raise FormatError(path, f"expected '{key}:' after MOTION, found the end of the file", len(lines))
        m = re.match(rf"\s*{key}\s*:\s*(\S*)\s*$", lines[i], re.I)
        if not m:
            raise FormatError(path, f"expected '{key}: <number>', found {lines[i].strip()[:40]!r}", i + 1)
        found[key] = (m.group(1), i + 1)
        i += 1
    frames_text, ln = found["Frames"]
    if not re.fullmatch(r"\d+", frames_text):
        raise FormatError(path, f"expected a whole number of frames, found {frames_text!r}", ln)
    ft_text, ln = found["Frame Time"]
    ft = _number(path, ft_text, ln, "a frame time in seconds")
    if ft <= 0:
        raise FormatError(path, f"expected a positive frame time, found {ft_text!r}", ln)
    return int(frames_text), ft_text, i


def _diagnose(lines, start, channels, path):
    """Find the first bad data line for an error message (the slow path)."""
    for k in range(start, len(lines)):
        toks = lines[k].split()
        if not toks:
            continue
        if len(toks) != channels:
            many = "too many" if len(toks) > channels else "too few"
            raise FormatError(path, f"expected {channels} values per frame, found {len(toks)} ({many})", k + 1)
        for t in toks:
            _number(path, t, k + 1)
    raise FormatError(path, "could not read the frame data", start + 1)


def _parse_values(body: bytes, start: int, channels: int, path, warnings):
    """The frame values (F, channels) of the bytes after the Frame Time line (line index
    ``start``), parsed whole into one array. A last line with too few values is a file
    cut off mid-frame (a crashed exporter): it is dropped with a warning; anywhere else
    it is an error naming its line."""
    end = len(body)
    while end and body[end - 1] in b" \t\n\v\f":
        end -= 1
    cut = body.rfind(b"\n", 0, end) + 1
    last = body[cut:end].split()
    if last and channels and len(last) < channels:
        line = start + body.count(b"\n", 0, cut) + 1
        warnings.append(warning(path, f"the last frame is cut off ({len(last)} of {channels} values); "
                                      f"read up to the frame before", line))
        end = cut
    if end == 0:  # nothing but whitespace (trimmed above) after the Frame Time line
        return np.zeros((0, channels))
    data = memoryview(body)[:end]

    def fault():  # the slow path: find the first bad line for the message
        _diagnose([""] * start + bytes(data).decode("latin-1").split("\n"), start, channels, path)

    if channels == 0:
        fault()
    try:
        values = np.loadtxt(io.BytesIO(data), dtype=np.float64, comments=None, ndmin=2)
    except ValueError:
        fault()
        raise
    if values.shape[1] != channels or not np.all(np.isfinite(values)):
        fault()
    return values


BLOCK = 4096  # frames per block of the array passes that make temporaries
_MOTION = re.compile(rb"^[ \t]*MOTION(?=\s|$)", re.M)
_FRAME_TIME = re.compile(rb"^[ \t]*Frame\s+Time\s*:[^\n]*(?:\n|$)", re.M | re.I)


def _split(data: bytes, path) -> tuple[list[str], bytes]:
    """The header's lines (to the Frame Time line) and the frame data's bytes, so the
    data is never decoded nor split into a list of lines; a file without them is all
    header. Line ends become LF (CRLF and CR files)."""
    if b"\r" in data:
        data = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    motion = _MOTION.search(data)
    ft = _FRAME_TIME.search(data, motion.end()) if motion else None
    if ft is None:
        return decode_text(data, path).splitlines(), b""
    return decode_text(data[:ft.end()], path).splitlines(), data[ft.end():]


def parse(path, scale: float | None = None, units=None, **_options) -> Parsed:
    """Read a BVH file into arrays (``formats.parsed``).

    ``units`` (a name of ``formats.units.UNITS`` or metres per unit) or ``scale``
    (metres per unit): the file's unit; detected from the rig's stature when None
    (``formats.units.detect``; the choice and why in ``meta``, a warning when it
    is a guess). BVH declares no up axis: ``to_motion`` detects it from the pose (a
    Z-up file, as Blender and Vicon write, is turned Y up).
    """
    data = as_utf8(Path(path).read_bytes(), path)
    check_lines(data, path, "BVH line (a frame line of a few hundred channels is a few kB)")
    lines, body = _split(data, path)
    tokens, motion_line = _tokens(lines, path)
    joints = _parse_hierarchy(tokens, path, motion_line)
    warnings: list[str] = []
    _name_joints(joints, path, warnings)
    declared, ft_text, data_start = _motion_header(lines, motion_line, path)

    channel_count = sum(len(j.channels) for j in joints)
    values = _parse_values(body, data_start, channel_count, path, warnings)
    frames = len(values)
    if frames == 0 and declared > 0:
        raise FormatError(path, f"expected {declared} frames of data after 'Frame Time', found none", data_start)
    if frames != declared:
        warnings.append(warning(path, f"'Frames: {declared}' but the file holds {frames} frame lines; all are kept",
                                motion_line + 2))

    names = tuple(j.name for j in joints)
    parents = np.array([j.parent for j in joints])
    offsets = np.array([j.offset for j in joints], dtype=np.float64)
    rate = _frame_rate(ft_text)

    trans = np.broadcast_to(offsets, (frames, len(joints), 3)).copy()
    rots = rot.identity((frames, len(joints)))
    by_order: dict[str, list[tuple[int, list[int]]]] = {}
    col = 0
    orders = {}
    for j, joint in enumerate(joints):
        rcols, order = [], ""
        for c in joint.channels:
            if c.endswith("position"):
                trans[:, j, "XYZ".index(c[0])] = values[:, col]
            else:
                rcols.append(col)
                order += c[0]
            col += 1
        if order:
            by_order.setdefault(order, []).append((j, rcols))
            orders[joint.name] = order
    for order, items in by_order.items():
        idx = [j for j, _ in items]
        cols = np.array([c for _, c in items])
        for start in range(0, frames, BLOCK):  # in blocks of frames, so the temporaries stay small
            rots[start:start + BLOCK, idx] = rot.from_euler(values[start:start + BLOCK, cols], order, degrees=True)

    if units is not None or scale is not None:
        scale = parse_units(units) if units is not None else float(scale)
        unit, unit_source, why = unit_name(scale), "given", "given"
    else:
        unit, scale, why, guess = detect_units([j.name for j in joints if not j.end_site],
                                               parents, offsets)
        unit_source = "detected"
        if guess:
            warnings.append(warning(path, f"units: {why}; give --units to be sure"))
    meta = {
        "format": "bvh",
        "source": str(path),
        "fps": rate,
        "units": unit,
        "scale": float(scale),
        "unit_source": unit_source,
        "unit_reason": why,
        "declared_frames": declared,
        "rotation_orders": orders,
        "bvh": {
            "channels": {j.name: list(j.channels) for j in joints if not j.end_site},
            "end_sites": [j.name for j in joints if j.end_site],
            "frame_time": ft_text,
        },
        "warnings": warnings,
    }
    return Parsed(names, parents, offsets, rot.identity(len(names)), np.arange(frames) / rate, rots, trans,
                  meta=meta, scale=scale)


# -- writing ------------------------------------------------------------------


def _layout(motion: Motion, rotation_order: str | None):
    """Channels of each joint and which joints are End Sites."""
    sk = motion.skeleton
    src = motion.meta.get("bvh", {})
    src_channels = src.get("channels", {})
    end_sites = set(src.get("end_sites", []))
    orders = motion.meta.get("rotation_orders", {}) if src else {}
    has_children = np.zeros(len(sk), dtype=bool)
    has_children[sk.parents[sk.parents >= 0]] = True
    moved = np.any(np.abs(motion.translations - sk.offsets) > 1e-9 * max(sk.height(), 1.0), axis=(0, 2)) \
        if motion.frames else np.zeros(len(sk), dtype=bool)
    turned = np.any(rot.angle(motion.rotations) > 1e-9, axis=0) if motion.frames else np.zeros(len(sk), dtype=bool)
    layout = []
    for j, name in enumerate(sk.names):
        if name in end_sites and not has_children[j] and not moved[j] and not turned[j]:
            layout.append(None)
            continue
        old = src_channels.get(name)
        pos = [c for c in old if c.endswith("position")] if old is not None else []
        if (sk.parents[j] < 0 or moved[j]) and len(pos) < 3:
            pos = ["Xposition", "Yposition", "Zposition"]
        old_rot = "".join(c[0] for c in old if c.endswith("rotation")) if old is not None else None
        if rotation_order:
            order = rotation_order
        elif old_rot is not None:
            order = old_rot
        else:
            order = orders.get(name, "ZXY")
        if old_rot == "" and not turned[j] and not rotation_order:
            order = ""
        layout.append((pos, order))
    return layout


def _angles(rotations: np.ndarray, layout: list) -> dict[int, tuple[np.ndarray, str]]:
    """Each rotating joint's continuous Euler angles in degrees (each frame's the equivalent
    triple nearest the frame before's) and the order they are in, by joint; joints of one
    order are converted together.

    An order of one or two axes (a source joint with fewer rotation
    channels) is kept when the rotation needs no other axis; otherwise the
    missing axes are appended.
    """
    by_order: dict[str, list[int]] = {}
    for j, entry in enumerate(layout):
        if entry is not None and entry[1]:
            by_order.setdefault(entry[1] + "".join(a for a in "XYZ" if a not in entry[1]), []).append(j)
    out = {}
    for full, js in by_order.items():
        ang = rot.continuous_euler(rot.to_euler(rotations[:, js], full, degrees=True), degrees=True)
        for k, j in enumerate(js):
            n = len(layout[j][1])
            out[j] = (ang[:, k, :n], layout[j][1]) if n < 3 and np.all(np.abs(ang[:, k, n:]) <= 1e-6) else \
                (ang[:, k], full)
    return out


def _unit_that_reads_back(sk, joints: list[int], preferred: float) -> float:
    """BVH declares no unit, so the reader detects one from the rig (``formats.units.detect``):
    ``preferred`` (metres per unit) when the reader would detect it back from the written
    offsets, else the first common unit that it would, so a round trip keeps the size
    (a human-named rig of 103 m is written in millimetres: in centimetres it would read
    back 10x smaller). ``joints``: those written as joints, not End Sites."""
    names = [sk.names[j] for j in joints]
    for s in dict.fromkeys([preferred, *(UNITS[u] for u in ("cm", "m", "mm", "in", "dm"))]):
        if abs(detect_units(names, sk.parents, sk.offsets / s)[1] - s) <= 1e-9 * s:
            return s
    return preferred


def write(path, motion: Motion, rotation_order: str | None = None, fps: float | None = None,
          scale: float | None = None, precision: int = 6, progress=None, replace: bool = True, units=None,
          **_options) -> None:
    """Write ``motion`` as BVH.

    ``rotation_order``: one intrinsic order (``"ZXY"``) for every joint;
    default keeps a BVH source's per-joint orders, ZXY otherwise.
    ``fps``: resample to this rate (irregular motions are resampled at
    their median rate anyway). ``units`` (a unit name or metres per unit) or
    ``scale`` (metres per unit): the file's unit; by default centimetres for a
    human rig (what Blender's importer at scale 0.01, Brekel, Rokoko and
    MotionBuilder users expect), the target file's unit for a take retargeted
    onto a BVH rig, the source's unit for any other rig read from BVH, metres
    otherwise. ``progress``: called with the frames written so far.
    """
    if rotation_order is not None:
        rotation_order = rotation_order.upper()
        if sorted(rotation_order) != ["X", "Y", "Z"]:
            raise FormatError(path, f"expected a rotation order of X, Y and Z (like ZXY), found {rotation_order!r}")
    grid = None if fps is not None else motion.grid()
    if fps is not None:
        motion = motion.resample(fps)
    elif grid is None:  # irregular: BVH holds one frame time
        motion = motion.resample(round(motion.fps, 6))
    rate = grid[0] if grid is not None else (motion.fps or 30.0)  # frames within the grid's tolerance: as they are
    sk = motion.skeleton
    layout = _layout(motion, rotation_order)
    if units is not None:
        scale = parse_units(units)
    elif scale is None:
        if "retarget" in motion.meta and "bvh" in motion.meta:
            preferred = float(motion.meta.get("scale", 1.0))  # retargeted onto a BVH rig: that file's unit
        elif HUMAN_STATURE[0] <= stature(sk.parents, sk.offsets) <= HUMAN_STATURE[1] or looks_human(sk.names):
            preferred = UNITS["cm"]
        else:
            preferred = float(motion.meta.get("scale", 1.0)) if "bvh" in motion.meta else 1.0
        scale = _unit_that_reads_back(sk, [j for j in range(len(sk)) if layout[j] is not None], preferred)
    columns, header = [], ["HIERARCHY"]
    children = [[] for _ in sk.names]
    for j, p in enumerate(sk.parents):
        if p >= 0:
            children[p].append(j)

    angles_of = _angles(motion.rotations, layout)

    def emit(j, depth):
        pad = "\t" * depth
        off = sk.offsets[j] / scale
        offset = f"OFFSET {off[0]:.{precision}f} {off[1]:.{precision}f} {off[2]:.{precision}f}"
        if layout[j] is None:
            header.extend([f"{pad}End Site", f"{pad}{{", f"{pad}\t{offset}", f"{pad}}}"])
            return
        pos, order = layout[j]
        kw = "ROOT" if sk.parents[j] < 0 else "JOINT"
        header.extend([f"{pad}{kw} {sk.names[j]}", f"{pad}{{", f"{pad}\t{offset}"])
        chans = list(pos)
        if pos:
            columns.append(motion.translations[:, j, ["XYZ".index(c[0]) for c in pos]] / scale)
        if order:
            angles, order = angles_of[j]
            columns.append(angles)
            chans += [f"{a}rotation" for a in order]
        header.append(f"{pad}\tCHANNELS {len(chans)}" + "".join(f" {c}" for c in chans))
        for c in children[j]:
            emit(c, depth + 1)
        header.append(f"{pad}}}")

    for root in np.flatnonzero(sk.parents < 0):
        emit(int(root), 0)
    values = np.concatenate(columns, axis=1) if columns else np.zeros((motion.frames, 0))
    values = np.where(np.abs(values) < 0.5 * 10.0 ** -precision, 0.0, values)  # no "-0.000000"
    source_ft = motion.meta.get("bvh", {}).get("frame_time")  # kept as written while the rate is the same
    same = source_ft and abs(_frame_rate(source_ft) - rate) <= 1e-9 * rate
    header += ["MOTION", f"Frames: {motion.frames}", f"Frame Time: {source_ft if same else f'{1.0 / rate:.10g}'}"]
    row = " ".join([f"%.{precision}f"] * values.shape[1])
    with atomic_open(path, "w", replace=replace, newline="\n") as fh:
        fh.write("\n".join(header) + "\n")
        for start in range(0, motion.frames, 4096):
            block = values[start:start + 4096]
            fh.write("\n".join(row % tuple(r) for r in block) + "\n")
            if progress:
                progress(start + len(block))
