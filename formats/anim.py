"""The thesis text format (``.anim``): world rotations of the performer per frame.

A frame is ``time:T``, ``root:(x, y, z)`` and the sections ``hl{}``,
``hr{}`` (15 hand quaternions), ``f{}`` (66 face vectors) and ``b{}`` (28
body quaternions), each optional; ``*`` marks a missing entry. Values are in
Unity's frame (left-handed, Y up, Z forward): quaternions ``(x, y, z, w)``.
Converting to ours negates x of positions and y, z of quaternions.

Rotations are world rotations of a skeleton whose rest is a world-aligned
T-pose, so they are the joints' rotations away from rest. Files of the
original prototype depend on its model's joint frames: ``rest_frame`` names a
frame showing the T-pose, and every joint's rotation is taken relative to it.
Missing data becomes confidence 0 and holds the previous local pose.
"""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np

from formats.atomic import atomic_open
from formats.errors import FormatError
from formats.text import as_utf8, check_lines, check_text
from formats import rotations as rot
from formats import skeletons
from formats.motion import Motion, forward_kinematics
from formats.parsed import Parsed

SECTIONS = ("hl", "hr", "f", "b")  # file order within a frame
WIDTH = {"hl": 4, "hr": 4, "f": 3, "b": 4}
ROOT_JOINT = "SpineBase"
BLOCK = 2048  # frames per block of the array passes that make temporaries
CHUNK = 1 << 24  # bytes per chunk of the whole-file passes
# Tokens outside sections. The leading character class lets the regex engine
# skip other bytes fast; inside a section the reader jumps to its '}'.
_TOKEN = re.compile(rb"[trhfb}](?:(?<=t)ime:|(?<=r)oot:|(?<=h)[lr]\s*\{|(?<=[fb])\s*\{|(?<=\}))")
_ENTRY = re.compile(rb"\(([^()]*)\)|\*")
_FAST = bytes.maketrans(b"(),;", b"    ")


def _entries() -> dict[str, tuple[str, ...]]:
    """Joint names of each section's entries, in file order."""
    return {
        "hl": skeletons.anim_hand_order("Left"),
        "hr": skeletons.anim_hand_order("Right"),
        "f": skeletons.face_names(),
        "b": skeletons.anim_body_order(),
    }


class _Reader:
    """Splits a file into frames and sections, keeping byte offsets for messages."""

    def __init__(self, data: bytes, path):
        self.data, self.path = data, path

    def line(self, offset: int) -> int:
        return self.data.count(b"\n", 0, offset) + 1

    def error(self, offset: int, message: str) -> FormatError:
        return FormatError(self.path, message, self.line(offset))

    def scan(self):
        """Frames as dicts: time, root (offsets of its text), and section content spans."""
        data = self.data
        frames: list[dict] = []
        pos = 0
        value_of = None  # "time" or "root": the text up to the next token is its value
        open_section = None  # set only when a section is never closed
        search = _TOKEN.search
        while (m := search(data, pos)) is not None:
            tok = m.group(0)
            gap = data[pos:m.start()]
            if value_of is not None:
                frames[-1][value_of] = (pos, m.start())
                value_of = None
            elif gap.strip():
                raise self.error(pos + len(gap) - len(gap.lstrip()),
                                 f"expected 'time:', 'root:' or a section, found {gap.strip()[:30].decode('latin-1')!r}")
            pos = m.end()
            if tok == b"time:":
                frames.append({"at": m.start()})
                value_of = "time"
            elif not frames:
                raise self.error(m.start(), f"expected 'time:' to start a frame, found {tok.decode()!r}")
            elif tok == b"root:":
                if "root" in frames[-1]:
                    raise self.error(m.start(), "expected one 'root:' per frame, found a second")
                value_of = "root"
            elif tok == b"}":
                raise self.error(m.start(), "unbalanced '}': no section is open here")
            else:
                name = tok[:-1].strip().decode()
                if name in frames[-1]:
                    raise self.error(m.start(), f"expected one '{name}{{' section per frame, found a second")
                end = data.find(b"}", pos)
                stray = min((i for i in (data.find(b"{", pos, end), data.find(b"time:", pos, end)) if i >= 0),
                            default=-1) if end >= 0 else -1
                if end < 0 or stray >= 0:
                    open_section = (name, pos, m.start())
                    break
                frames[-1][name] = (pos, end)
                pos = end + 1
        if open_section is not None:
            raise self.error(open_section[2], f"unbalanced '{{': section '{open_section[0]}{{' is not closed")
        tail = data[pos:]
        if value_of is not None:
            frames[-1][value_of] = (pos, len(data))
        elif tail.strip():
            raise self.error(pos + len(tail) - len(tail.lstrip()),
                             f"expected 'time:', 'root:' or a section, found {tail.strip()[:30].decode('latin-1')!r}")
        if not frames:
            raise FormatError(self.path, "expected 'time:' to start a frame, found no frames", 1)
        return frames

    def number(self, span, what: str) -> float:
        text = self.data[span[0]:span[1]].strip()
        try:
            v = float(text)
        except ValueError:
            raise self.error(span[0], f"expected {what}, found {text[:30].decode('latin-1')!r}") from None
        if not np.isfinite(v):
            raise self.error(span[0], f"expected a finite number, found {text[:30].decode('latin-1')!r}")
        return v

    def vector(self, span, width: int, what: str):
        """Numbers of one ``(a, b, c)`` entry, or None for ``*``."""
        text = self.data[span[0]:span[1]].strip()
        if text == b"*":
            return None
        if not (text.startswith(b"(") and text.endswith(b")")):
            raise self.error(span[0], f"expected {what} '(x, y, z)' or '*', found {text[:30].decode('latin-1')!r}")
        return self.entry(text[1:-1], width, span[0], what)

    def entry(self, inner: bytes, width: int, offset: int, what: str) -> np.ndarray:
        parts = inner.replace(b",", b" ").split()
        if len(parts) != width:
            raise self.error(offset, f"expected {width} numbers in {what}, found {len(parts)}")
        try:
            v = np.array([float(p) for p in parts])
        except ValueError:
            bad = next(p for p in parts if not _is_float(p))
            raise self.error(offset, f"expected a number in {what}, found {bad[:30].decode('latin-1')!r}") from None
        if not np.all(np.isfinite(v)):
            raise self.error(offset, f"expected finite numbers in {what}, found {inner.strip()[:60].decode('latin-1')!r}")
        return v

    def section(self, name: str, span, count: int):
        """Values (count, width) and a present mask of one section, slowly and exactly."""
        content = self.data[span[0]:span[1]]
        width = WIDTH[name]
        values = np.zeros((count, width))
        present = np.zeros(count, dtype=bool)
        if content.strip() == b"*":  # the whole source failed in this frame
            return values, present
        k = 0
        pos = 0
        for m in _ENTRY.finditer(content):
            between = content[pos:m.start()].strip()
            if between.strip(b";.,:| \t\r\n"):
                raise self.error(span[0] + pos, f"expected '(' or '*' in '{name}{{', found {between[:30].decode('latin-1')!r}")
            if k < count:
                if m.group(0) != b"*":
                    values[k] = self.entry(m.group(1), width, span[0] + m.start(), f"'{name}' entry {k}")
                    present[k] = True
            k += 1
            pos = m.end()
        if content[pos:].strip(b";.,:| \t\r\n"):
            raise self.error(span[0] + pos, f"expected '(' or '}}' in '{name}{{', found {content[pos:].strip()[:30].decode('latin-1')!r}")
        if k != count:
            raise self.error(span[0], f"expected {count} entries in '{name}{{', found {k}")
        return values, present


def _is_float(b: bytes) -> bool:
    try:
        float(b)
        return True
    except ValueError:
        return False


def _section_values(reader: _Reader, name: str, spans: list, count: int):
    """All frames' values of one section kind: (n, count, width) and a present mask."""
    width = WIDTH[name]
    n = len(spans)
    values = np.zeros((n, count, width))
    present = np.zeros((n, count), dtype=bool)
    data = reader.data
    simple = [i for i, (a, b) in enumerate(spans) if data.count(b"*", a, b) == 0 and data.count(b"(", a, b) == count]
    if simple:
        blob = b" ".join(data[spans[i][0]:spans[i][1]] for i in simple).translate(_FAST)
        try:
            flat = np.fromstring(blob, sep=" ")
        except ValueError:
            flat = None
        if flat is not None and flat.size == len(simple) * count * width and np.all(np.isfinite(flat)):
            values[simple] = flat.reshape(len(simple), count, width)
            present[simple] = True
            simple = set(simple)
        else:
            simple = set()
    for i, span in enumerate(spans):
        if i not in simple:
            values[i], present[i] = reader.section(name, span, count)
    return values, present


def parse(path, rest_frame: int | None = None, **_options) -> Parsed:
    """Read a ``.anim`` take onto the thesis performer skeleton, as arrays
    (``formats.parsed``; metres, Y up: the format's own frame).

    ``rest_frame``: index of a frame showing the T-pose (files of the
    original prototype); rotations are then taken relative to it. A file cut
    off in its last frame (a crashed recorder) is read up to the frame before,
    with a warning; damage anywhere else is an error.
    """
    data = as_utf8(Path(path).read_bytes(), path)
    check_text(data, path)
    check_lines(data, path, "frame of .anim (the prototype and mocap write a line per section, a few kB)")
    last = data.rfind(b"time:")
    mid_line = last > 0 and not data.rstrip(b" \t").endswith((b"\n", b"\r"))  # whole files end each frame a line
    try:
        parsed = _read(data, path, rest_frame)
    except FormatError as e:
        if not mid_line or e.line is None or e.line < data.count(b"\n", 0, last) + 1:
            raise
        why = e.message
    else:
        before = data.rfind(b"time:", 0, last)
        if not mid_line or data.count(b"{", last) >= data.count(b"{", before, last):
            return parsed
        why = "it holds fewer sections than the frame before"
    parsed = _read(data[:last], path, rest_frame)
    line = data.count(b"\n", 0, last) + 1
    parsed.meta["warnings"].append(f"{path}:{line}: the last frame is cut off ({why}); read up to the frame before")
    return parsed


_KINDS = {b"time:": 0, b"root:": 1, b"hl{": 2, b"hr{": 3, b"f{": 4, b"b{": 5}
_MARKS = b":{}(),"
_MARK_BYTES = bytes(1 if c in _MARKS else 0 for c in range(256))
_STARTS_NUMBER = np.zeros(256, dtype=bool)
_STARTS_NUMBER[np.frombuffer(b"0123456789+-.", np.uint8)] = True
_TO_NUMBERS = bytes(c if c in b"0123456789+-.eE" else 32 for c in range(256))  # all else: a space


def _token_kinds(a: np.ndarray, marks: np.ndarray) -> np.ndarray:
    """The token (``_KINDS``) that ends at each ':' or '{' of ``marks``; -1 for none."""
    back = [a[np.maximum(marks - k, 0)] for k in (4, 3, 2, 1)]
    word = np.stack(back, axis=1)
    kinds = np.full(len(marks), -1)
    for token, k in _KINDS.items():
        name = np.frombuffer(token[:-1], np.uint8)
        is_it = (a[marks] == token[-1]) & (word[:, 4 - len(name):] == name).all(axis=1)
        if len(name) < 4:  # 'f{' and 'b{' must not be the end of a longer word
            is_it &= (marks - len(name) - 1 < 0) | ~np.isin(word[:, 3 - len(name)], np.frombuffer(b"abcdefghijklmnopqrstuvwxyz", np.uint8))
        kinds[is_it] = k
    return kinds


def _regular(data: bytes):
    """The whole file at once when it has the writer's layout: every frame ``time:``,
    ``root:`` and the same sections in file order, each full of ``(a, b, ...)`` entries,
    no ``*``, no empty field. Returns what ``_scanned`` returns, or None for any other
    file (the exact reader then reads it and names any fault)."""
    if not data or b"*" in data:
        return None
    letters = data.translate(None, delete=b"0123456789+-.eE:{}(),; \t\r\n")  # only the tokens' own
    a = np.frombuffer(data, np.uint8)
    what, marks = [], []  # every mark's byte, and the positions of the tokens' ':' and '{'
    for lo in range(0, len(data), CHUNK):
        at = np.flatnonzero(np.frombuffer(data[lo:lo + CHUNK].translate(_MARK_BYTES), np.uint8)) + lo
        w = a[at]
        what.append(w)
        marks.append(at[(w == ord(":")) | (w == ord("{"))])
        # every field (after '(' or ',') starts with a number within two bytes: else (an empty
        # field, or wide spacing) the exact reader decides
        opens = at[(w == ord("(")) | (w == ord(","))]
        opens = opens[opens + 2 < len(a)]
        if not np.all(_STARTS_NUMBER[a[opens + 1]] | _STARTS_NUMBER[a[opens + 2]]):
            return None
    what, marks = np.concatenate(what), np.concatenate(marks)
    kind = _token_kinds(a, marks)
    F = int(np.count_nonzero(kind == 0))
    if F == 0 or len(kind) % F or kind.min() < 0:
        return None
    rows = kind.reshape(F, -1)
    row = rows[0]  # every frame: time, root, then its sections in file order, as the first one
    if not (len(row) >= 2 and row[0] == 0 and row[1] == 1 and np.all(np.diff(row) > 0) and (rows == row).all()):
        return None
    sections = [token.decode().rstrip("{") for token, k in _KINDS.items() if k >= 2 and k in row]
    if len(letters) != F * (len("tim" "root") + sum(len(n) for n in sections)):
        return None
    names = _entries()
    # the marks of one frame, in order: ':' ':' '(' root ')' then per section '{' entries '}'
    entry = [3] + [w for n in sections for w in [WIDTH[n]] * len(names[n])]
    pattern = [b":", b":"] + [b"(", *[b","] * 2, b")"]
    for n in sections:
        pattern += [b"{"] + [b"(", *[b","] * (WIDTH[n] - 1), b")"] * len(names[n]) + [b"}"]
    pattern = np.frombuffer(b"".join(pattern), np.uint8)
    if len(what) != F * len(pattern) or not (what.reshape(F, -1) == pattern).all():
        return None
    at = marks[kind == 0] - 4  # where each frame starts
    flat = np.empty((F, 1 + sum(entry)))
    for start in range(0, F, BLOCK):  # a block of frames at a time, into the one array
        end = min(start + BLOCK, F)
        lo, hi = at[start], at[end] if end < F else len(data)
        text = bytearray(data[lo:hi].translate(_TO_NUMBERS))
        view = np.frombuffer(text, np.uint8)
        view[at[start:end] - lo] = ord("\n")  # each frame one line of numbers: 'time:' becomes its line break
        view[at[start:end] - lo + 3] = ord(" ")  # the 'e' of 'time'
        try:
            block = np.loadtxt(io.BytesIO(text), dtype=np.float64, comments=None, ndmin=2)
        except ValueError:
            return None
        if block.shape != (end - start, flat.shape[1]) or not np.all(np.isfinite(block)):
            return None
        flat[start:end] = block
    every, out, col = np.arange(F), {}, 4
    for n in sections:
        count, w = len(names[n]), WIDTH[n]
        out[n] = (every, flat[:, col:col + count * w].reshape(F, count, w), np.ones((F, count), dtype=bool))
        col += count * w
    return flat[:, 0], at, flat[:, 1:4], np.ones(F, dtype=bool), out


def _scanned(reader: _Reader):
    """The exact reader's version of ``_regular``'s result, for any file: frame by frame,
    naming the line of any fault."""
    frames = reader.scan()
    F = len(frames)
    times = np.array([reader.number(fr["time"], "a time in seconds after 'time:'") for fr in frames])
    names = _entries()
    found = {}
    for name in SECTIONS:
        rows = np.array([i for i, fr in enumerate(frames) if name in fr], dtype=np.int64)
        if len(rows):
            found[name] = (rows, *_section_values(reader, name, [frames[i][name] for i in rows], len(names[name])))
    root = np.zeros((F, 3))
    root_ok = np.zeros(F, dtype=bool)
    for i, fr in enumerate(frames):
        if "root" in fr:
            v = reader.vector(fr["root"], 3, "the root position")
            if v is not None:
                root[i] = v
                root_ok[i] = True
    return times, np.array([fr["at"] for fr in frames]), root, root_ok, found


def _read(data: bytes, path, rest_frame: int | None) -> Parsed:
    reader = _Reader(data, path)
    times, at, root_pos, root_ok, found = _regular(data) or _scanned(reader)
    times, root_pos = times.copy(), root_pos.copy()  # not views: the parsed numbers are freed below
    F = len(times)
    bad = np.flatnonzero(np.diff(times) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise reader.error(int(at[k]), f"expected a time after {times[k - 1]:g}, found {times[k]:g}")
    root_pos = root_pos * [-1.0, 1.0, 1.0]

    sk = skeletons.performer()
    J = len(sk)
    world = np.zeros((F, J, 4))
    valid = np.zeros((F, J), dtype=bool)
    face_pos = np.zeros((F, skeletons.FACE_LANDMARKS, 3))
    face_ok = np.zeros((F, skeletons.FACE_LANDMARKS), dtype=bool)
    names = _entries()
    warned: list[str] = []
    # body last, so its HandLeft/HandRight win over the hand sections' wrists
    for name in SECTIONS:
        if name not in found:
            continue
        rows, vals, ok = found[name]
        if name == "f":
            face_pos[rows] = vals * [-1.0, 1.0, 1.0]
            face_ok[rows] = ok
            continue
        q = vals[..., [3, 0, 1, 2]] * [1.0, 1.0, -1.0, -1.0]
        ok &= np.any(q != 0, axis=-1)  # (0, 0, 0, 0): no orientation
        norm = np.linalg.norm(q, axis=-1)
        off = ok & (np.abs(norm - 1.0) > 1e-3)
        if off.any():  # a rotation is a unit quaternion: normalise what is merely unnormalised, say so
            r, e = np.argwhere(off)[0]
            warned.append(f"{path}: {int(off.sum())} '{name}' rotation(s) are not unit quaternions (first: frame "
                          f"{rows[r]}, entry {e}, length {norm[r, e]:.6g}); normalised")
        fix = ok & (np.abs(norm - 1.0) > 1e-6)  # the printed digits of a unit quaternion stay as they are
        q = q / np.where(fix, norm, 1.0)[..., None]
        idx = sk.indices(names[name])
        every = len(rows) == F  # then views, not copies
        sub_w, sub_v = (world, valid) if every else (world[rows], valid[rows])
        sub_w[:, idx] = q if ok.all() else np.where(ok[..., None], q, sub_w[:, idx])
        sub_v[:, idx] |= ok
        if not every:
            world[rows], valid[rows] = sub_w, sub_v
    sections = sorted(found)
    found = vals = ok = q = sub_w = sub_v = None  # the parsed numbers are no longer needed

    if rest_frame is not None:
        world = _relative_to_rest(reader, world, valid, rest_frame)

    rots, trans = _local_pose(sk, world, valid, root_pos, root_ok, face_pos, face_ok)
    conf = valid.astype(np.float32)
    face_idx = sk.indices(skeletons.face_names())
    conf[:, face_idx] = face_ok
    conf[:, sk.index("FaceRoot")] = face_ok.any(axis=1)
    groups = skeletons.performer_groups(sk)
    meta = {"format": "anim", "source": str(path), "units": "m", "sections": sections,
            "warnings": warned}
    if F > 1:
        meta["fps"] = float(1.0 / np.median(np.diff(times)))
    if rest_frame is not None:
        meta["rest_frame"] = rest_frame
    return Parsed(sk.names, sk.parents, sk.offsets, sk.rest, times, rots, trans, conf, groups, meta, up="y")


def _relative_to_rest(reader, world, valid, rest_frame):
    """World rotations relative to the T-pose frame ``rest_frame``: W(t) * W(rest)^-1."""
    if not 0 <= rest_frame < len(world):
        raise FormatError(reader.path, f"expected a rest frame from 0 to {len(world) - 1}, found {rest_frame}")
    have = valid[rest_frame]
    rest = np.where(have[:, None], world[rest_frame], rot.IDENTITY)
    out = rot.mul(world, rot.inverse(rest))
    return np.where(valid[..., None], out, world)


def _hold(values: np.ndarray, ok: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Forward-fill along axis 0 where ``ok`` is False; before any data, ``fallback``.

    ``ok`` has the leading shape of ``values`` (one flag per vector).
    """
    if ok.all():
        return values
    if not ok.any():
        return np.broadcast_to(fallback, values.shape)
    F = len(values)
    frame = np.arange(F).reshape((F,) + (1,) * (ok.ndim - 1))
    last = np.maximum.accumulate(np.where(ok, frame, -1), axis=0)
    last = last.reshape(last.shape + (1,) * (values.ndim - ok.ndim))
    held = np.take_along_axis(values, np.broadcast_to(np.maximum(last, 0), values.shape), axis=0)
    return np.where(last < 0, fallback, held)


def _local_pose(sk, world, valid, root_pos, root_ok, face_pos, face_ok):
    """Local rotations/translations from world rotations (rest = identity, world-aligned)."""
    F, J = valid.shape
    parents = sk.parents
    known, never = valid.all(axis=0), ~valid.any(axis=0)
    simple = np.zeros(J, dtype=bool)  # known in every frame, and so is every ancestor
    for j in range(J):
        simple[j] = known[j] and (parents[j] < 0 or simple[parents[j]])
    mixed = ~simple & ~never  # known in some frames only, or below such a joint
    needed = mixed.copy()  # whose world rotation a mixed joint below depends on
    root_parent = parents[sk.index(ROOT_JOINT)]
    if root_parent >= 0:
        needed[root_parent] |= not simple[root_parent]  # the root's position is solved in it
    for j in reversed(range(J)):
        if needed[j] and parents[j] >= 0:
            needed[parents[j]] = True
    trans = np.broadcast_to(sk.offsets, (F, J, 3)).copy()
    face_idx = sk.indices(skeletons.face_names())
    trans[:, face_idx] = _hold(face_pos, face_ok, sk.offsets[face_idx])
    depth = sk.depths()
    if not needed.any():  # every joint known throughout or never: the locals replace the worlds in place,
        _root_translation(sk, world, root_pos, root_ok, trans)  # deepest level first, after the root is placed
        for d in range(int(depth.max()), 0, -1):
            js = np.flatnonzero(simple & (depth == d))
            for start in range(0, F, BLOCK):  # in blocks of frames, so temporaries stay small
                w = world[start:start + BLOCK]
                w[:, js] = rot.mul(rot.inverse(w[:, parents[js]]), w[:, js])
        world[:, never] = sk.rest[never]  # no data at all: the rest pose throughout
        return world, trans
    rots = np.empty((F, J, 4))
    rots[:, never] = sk.rest[never]
    rots[:, simple] = world[:, simple]  # roots: local is world
    inner = np.flatnonzero(simple & (parents >= 0))  # each local at once: the parent's inverse times it
    for start in range(0, F, BLOCK):
        w = world[start:start + BLOCK]
        rots[start:start + BLOCK, inner] = rot.mul(rot.inverse(w[:, parents[inner]]), w[:, inner])
    full = np.empty((F, J, 4))
    full[:, simple] = world[:, simple]
    for d in range(int(depth.max()) + 1):  # the rest level by level: an unknown rotation holds its local pose
        js = np.flatnonzero((depth == d) & needed & ~simple)
        if not len(js):
            continue
        ps = parents[js]
        parent = full[:, ps] if d > 0 else np.broadcast_to(rot.IDENTITY, (F, len(js), 4))
        local = rot.mul(rot.inverse(parent), world[:, js])
        rots[:, js] = _hold(local, valid[:, js], sk.rest[js])
        full[:, js] = np.where(valid[:, js, None], world[:, js], rot.mul(parent, rots[:, js]))
    _root_translation(sk, full, root_pos, root_ok, trans)
    return rots, trans


def _root_translation(sk, full, root_pos, root_ok, trans) -> None:
    """The root's local translation into ``trans``, from its world position and its
    parent's world rotation ``full``; held where the position is missing."""
    r = sk.index(ROOT_JOINT)
    p = sk.parents[r]
    parent_pos = sk.offsets[p] if p >= 0 else np.zeros(3)
    # solve with the very matrix forward kinematics applies, so the written
    # root position comes back exactly even for the nearly-unit quaternions of text
    local_root = np.linalg.solve(rot.to_matrix(full[:, p]), (root_pos - parent_pos)[..., None])[..., 0] \
        if p >= 0 else root_pos
    trans[:, r] = _hold(local_root, root_ok, sk.offsets[r])


# -- writing ------------------------------------------------------------------


def _format_time(t: float, precision: int) -> str:
    s = f"{t:.{precision}f}".rstrip("0")
    return s + "0" if s.endswith(".") else s


def write(path, motion: Motion, precision: int = 8, progress=None, replace: bool = True, **_options) -> None:
    """Write a thesis-performer ``motion`` as ``.anim`` (world rotations, Unity frame).

    ``precision``: decimals of every number (8, as the prototype wrote).
    ``progress``: called with the number of frames written so far.
    A section is written when any of its own joints is tracked somewhere in the
    take, and then in full in every frame: every joint has a rotation, so none
    is written as ``*`` (``.anim`` holds no confidence: untracked samples read
    back as tracked, but every pose reads back where it was).
    """
    if motion.frames == 0:
        raise FormatError(path, "the take has no frames, and an .anim file holds at least one")
    sk = motion.skeleton
    if not skeletons.is_performer(sk):
        raise FormatError(path, f"'.anim' holds the thesis performer only; this skeleton ({len(sk)} joints, "
                                f"root {sk.names[0]!r}) needs retargeting onto it first ('mocap retarget')")
    names = _entries()
    conf = motion.confidence
    present = set(sk.names)
    wrists = {names["hl"][0], names["hr"][0]}
    written = {}  # section -> joint index of each entry (-1: not in the skeleton)
    for name in SECTIONS:
        idx = np.array([sk.index(n) if n in present else -1 for n in names[name]])
        ok = np.where(idx >= 0, conf[:, np.maximum(idx, 0)] > 0, True)
        # what makes the section present: its own joints tracked somewhere, not the wrists
        # it shares with the hand sections (a glove alone must not invent a body)
        own = np.array([j >= 0 and not (name == "b" and sk.names[j] in wrists) for j in idx])
        if np.any(ok[:, own]):
            written[name] = idx
    num = f"%.{precision}f"
    entry = {4: f"({num}, {num}, {num}, {num});", 3: f"({num}, {num}, {num});"}
    fmts = {name: f"{name}{{" + entry[WIDTH[name]] * len(names[name]) + "}" for name in written}
    root_fmt = f"root:({num}, {num}, {num})"
    tiny = 0.5 * 10.0 ** -precision  # what prints as -0.000...: written as 0
    root = sk.index(ROOT_JOINT)
    with atomic_open(path, "w", replace=replace, newline="\n") as fh:
        for start in range(0, motion.frames, BLOCK):  # a block of frames at a time: bounded memory
            part = slice(start, start + BLOCK)
            wr, wp = forward_kinematics(sk.parents, motion.rotations[part], motion.translations[part])
            blocks = {name: _entry_values(name, idx, wr, motion.translations[part], tiny)
                      for name, idx in written.items()}
            root_pos = wp[:, root] * [-1.0, 1.0, 1.0]
            root_pos = np.where(np.abs(root_pos) < tiny, 0.0, root_pos)
            lines = []
            for f, t in enumerate(motion.times[part]):
                out = [f"time:{_format_time(t, precision)}"]
                if "b" in blocks:
                    out.append(root_fmt % tuple(root_pos[f]))
                out.extend(fmts[name] % tuple(blocks[name][f].ravel()) for name in SECTIONS if name in blocks)
                lines.append("\n".join(out) + "\n")
            fh.write("".join(lines))
            if progress:
                progress(min(start + BLOCK, motion.frames))


def _entry_values(name: str, idx: np.ndarray, wr: np.ndarray, translations: np.ndarray, tiny: float):
    """One section's numbers for a block of frames, (F, count, width), in Unity's frame:
    face vectors (x negated), else world quaternions (x, y, z, w with y, z negated);
    identity or zero for joints the skeleton lacks."""
    have = (idx >= 0)[None, :, None]
    if name == "f":
        vals = np.where(have, translations[:, np.maximum(idx, 0)], 0.0) * [-1.0, 1.0, 1.0]
    else:
        q = np.where(have, wr[:, np.maximum(idx, 0)], rot.IDENTITY)
        vals = q[..., [1, 2, 3, 0]] * [1.0, -1.0, -1.0, 1.0]
    return np.where(np.abs(vals) < tiny, 0.0, vals)
