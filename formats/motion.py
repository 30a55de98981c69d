"""The one data model: a ``Skeleton`` and a ``Motion`` over it.

Conventions (see the design document): quaternions ``(w, x, y, z)``, unit;
joint rotations are local to the parent's frame and *full* (rest included);
right-handed, Y up, metres, character facing +Z; times in seconds, strictly
increasing, possibly irregular. A joint's parent always comes before it.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from formats import rotations as rot

GRID_TOLERANCE = 0.01  # frames: times within this of a uniform timeline are regular (printed digits, clock jitter)
BLOCK = 4096  # frames per block of the passes that make temporaries


@dataclass(frozen=True, eq=False)
class Skeleton:
    """Joint names, parents, rest offsets (metres) and rest rotations (w, x, y, z)."""

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    rest: np.ndarray

    def __post_init__(self):
        names = tuple(str(n) for n in self.names)
        parents = np.asarray(self.parents, dtype=np.int64).reshape(-1)
        offsets = np.asarray(self.offsets, dtype=np.float64).reshape(-1, 3)
        rest = rot.normalize(np.asarray(self.rest, dtype=np.float64).reshape(-1, 4))
        n = len(names)
        if not (len(parents) == len(offsets) == len(rest) == n):
            raise ValueError(
                f"skeleton arrays disagree: {n} names, {len(parents)} parents, "
                f"{len(offsets)} offsets, {len(rest)} rest rotations"
            )
        if len(set(names)) != n:
            dupes = sorted({x for x in names if names.count(x) > 1})
            raise ValueError(f"joint names must be unique; repeated: {', '.join(dupes)}")
        bad = [names[j] for j in range(n) if not (-1 <= parents[j] < j)]
        if bad:
            raise ValueError(f"every parent must come before its joint; not so for {', '.join(bad)}")
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "rest", rest)

    def __len__(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of the joint called ``name`` (KeyError when absent)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no joint named {name!r}") from None

    def indices(self, joints: Iterable[str | int]) -> np.ndarray:
        """Indices for joint names or indices, in the order given."""
        return np.array([j if isinstance(j, (int, np.integer)) else self.index(j) for j in joints], dtype=np.int64)

    def depths(self) -> np.ndarray:
        """Number of ancestors of each joint (0 for roots)."""
        return depths(self.parents)

    def rest_world(self) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (J, 4) and positions (J, 3) of the rest pose (copies: computed once
        per content of the arrays, which callers may change in place)."""
        wr, wp = _rest_world(self.parents.tobytes(), self.rest.tobytes(), self.offsets.tobytes())
        return wr.copy(), wp.copy()

    def height(self) -> float:
        """Largest extent of the rest pose along any axis, in metres."""
        _, wp = self.rest_world()
        return float(np.max(np.ptp(wp, axis=0))) if len(self) else 0.0

    def replace(self, **changes) -> "Skeleton":
        return dataclasses.replace(self, **changes)


def depths(parents: np.ndarray) -> np.ndarray:
    """Number of ancestors of each joint (0 for roots); parents come first."""
    depth = np.zeros(len(parents), dtype=np.int64)
    for j, p in enumerate(parents):
        if p >= 0:
            depth[j] = depth[p] + 1
    return depth


def take_name(motion: "Motion") -> str:
    """The name a format that names takes gives this one (an FBX animation stack, a glTF
    animation): ``meta["name"]`` (``convert --name``), else the take it was read as,
    else its source file's name without the extension, else ``take``."""
    import os

    meta = motion.meta
    source = meta.get("source")
    stem = os.path.splitext(os.path.basename(str(source).rstrip("/\\")))[0] if source else ""
    return str(meta.get("name") or meta.get("take") or stem or "take")


def levels(depth: np.ndarray) -> list[np.ndarray]:
    """The joints of each depth, shallowest first (one sort, not a scan per level)."""
    if not len(depth):
        return []
    order = np.argsort(depth, kind="stable")
    cuts = np.searchsorted(depth[order], np.arange(1, int(depth.max()) + 1))
    return np.split(order, cuts)


@functools.lru_cache(maxsize=64)
def _levels_of(parents: bytes) -> list[np.ndarray]:
    """``levels`` of a hierarchy (int64 parents as bytes), computed once per hierarchy."""
    return levels(depths(np.frombuffer(parents, dtype=np.int64)))


@functools.lru_cache(maxsize=64)
def _rest_world(parents: bytes, rest: bytes, offsets: bytes) -> tuple[np.ndarray, np.ndarray]:
    wr, wp = forward_kinematics(np.frombuffer(parents, dtype=np.int64), np.frombuffer(rest).reshape(1, -1, 4),
                                np.frombuffer(offsets).reshape(1, -1, 3))
    return wr[0], wp[0]


def forward_kinematics(parents: np.ndarray, local_rot: np.ndarray, local_pos: np.ndarray | None):
    """World rotations and positions from local ones, shapes (F, J, 4) and (F, J, 3); the
    rotations alone (positions None) when ``local_pos`` is None.

    Joints of one depth are composed together, so the Python loop runs once
    per hierarchy level, not once per joint.
    """
    parents = np.asarray(parents, dtype=np.int64)
    wr = np.empty(local_rot.shape)
    wp = None if local_pos is None else np.empty(local_pos.shape)
    for d, js in enumerate(_levels_of(parents.tobytes())):
        if d == 0:
            wr[:, js] = local_rot[:, js]
            if wp is not None:
                wp[:, js] = local_pos[:, js]
            continue
        ps = parents[js]
        parent_rot = wr[:, ps]
        wr[:, js] = rot.mul(parent_rot, local_rot[:, js])
        if wp is not None:
            wp[:, js] = wp[:, ps] + rot.apply(parent_rot, local_pos[:, js])
    return wr, wp


def locals_of_worlds(parents, linear: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations and translations that put every joint where world transforms put
    it: ``linear`` (..., J, 3, 3) the world linear parts (column vectors), ``positions``
    (..., J, 3). Each joint's world rotation is the nearest rotation to its linear part
    (a mirror is turned into the rotation of its negation), so positions are exact while
    scale, shear and mirror leave the frames."""
    lin = np.array(linear, dtype=np.float64)
    gram = np.swapaxes(lin, -1, -2) @ lin
    off = np.abs(gram - np.eye(3)).max(axis=(-1, -2)) > 1e-9
    det = np.einsum("...i,...i->...", lin[..., 0, :], np.cross(lin[..., 1, :], lin[..., 2, :]))
    bad = off | (det < 0)
    if np.any(bad):  # scaled, sheared or mirrored: the nearest rotation (rigid ones are rotations already)
        m = np.where((det[bad] < 0)[..., None, None], -lin[bad], lin[bad])
        u, _, vt = np.linalg.svd(m)
        lin[bad] = u @ vt
    world_q = rot.from_matrix(lin)
    parents = np.asarray(parents)
    q, t = world_q.copy(), np.array(positions, dtype=np.float64)
    has = parents >= 0
    inv_parent = rot.conjugate(world_q[..., parents[has], :])
    q[..., has, :] = rot.mul(inv_parent, world_q[..., has, :])
    t[..., has, :] = rot.apply(inv_parent, positions[..., has, :] - positions[..., parents[has], :])
    return rot.normalize(q), t


def _as_index_groups(groups) -> dict[str, np.ndarray]:
    return {str(k): np.asarray(v, dtype=np.int64).reshape(-1) for k, v in (groups or {}).items()}


@dataclass(eq=False)
class Motion:
    """Animation of a skeleton: per-frame local rotations, translations and confidence.

    ``rotations`` (F, J, 4) local and full (rest included), ``translations``
    (F, J, 3) local in metres (the offsets where a joint is not translated),
    ``confidence`` (F, J) float32 (1 tracked, 0.5 inferred, 0 missing),
    ``groups`` name -> joint indices, ``meta`` free-form facts (source format,
    units, fps hint, warnings).
    """

    skeleton: Skeleton
    times: np.ndarray
    rotations: np.ndarray
    translations: np.ndarray | None = None
    confidence: np.ndarray | None = None
    groups: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        sk = self.skeleton
        j = len(sk)
        self.times = np.asarray(self.times, dtype=np.float64).reshape(-1)
        f = len(self.times)
        self.rotations = np.asarray(self.rotations, dtype=np.float64).reshape(f, j, 4)
        if self.translations is None:
            self.translations = np.broadcast_to(sk.offsets, (f, j, 3)).copy()
        self.translations = np.asarray(self.translations, dtype=np.float64).reshape(f, j, 3)
        if self.confidence is None:
            self.confidence = np.ones((f, j), dtype=np.float32)
        self.confidence = np.asarray(self.confidence, dtype=np.float32).reshape(f, j)
        if f > 1 and not np.all(np.diff(self.times) > 0):
            k = int(np.flatnonzero(np.diff(self.times) <= 0)[0]) + 1
            raise ValueError(f"times must increase strictly; frame {k} is at {self.times[k]} after {self.times[k - 1]}")
        self.groups = _as_index_groups(self.groups)
        for name, idx in self.groups.items():
            if idx.size and (idx.min() < 0 or idx.max() >= j):
                raise ValueError(f"group {name!r} names joints outside the skeleton")
        self.meta = dict(self.meta)

    # -- facts ---------------------------------------------------------------
    @property
    def frames(self) -> int:
        return len(self.times)

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return float(self.times[-1] - self.times[0]) if self.frames else 0.0

    @property
    def fps(self) -> float:
        """Frame rate: the ``fps`` hint when set, else from the median interval."""
        if self.meta.get("fps"):
            return float(self.meta["fps"])
        if self.frames < 2:
            return 0.0
        return float(1.0 / np.median(np.diff(self.times)))

    def intervals(self) -> np.ndarray:
        """Seconds between consecutive frames."""
        return np.diff(self.times)

    def grid(self, tolerance: float = GRID_TOLERANCE) -> tuple[float, float] | None:
        """(rate, largest deviation in seconds) of the uniform timeline every frame lies
        within ``tolerance`` frames of, or None: the take is irregular. Times printed
        to a few decimals, or stamped by a clock with a little jitter, are regular; a
        dropped frame is not. The rate is the ``fps`` hint, a whole rate or an NTSC
        rate (24, 30 or 60 x 1000/1001) when one fits, else the best fit."""
        return uniform_grid(self.times, tolerance, self.meta.get("fps"))

    def is_regular(self, tolerance: float = GRID_TOLERANCE) -> bool:
        """True when every frame lies on a uniform timeline (``grid``)."""
        return self.grid(tolerance) is not None

    def first_non_finite(self) -> tuple[str, int, str] | None:
        """(joint name, frame, "rotation"/"translation"/"confidence") of the first value
        that is NaN or infinite, or None when every value is finite."""
        for what, values in (("rotation", self.rotations), ("translation", self.translations),
                             ("confidence", self.confidence)):
            finite = np.isfinite(values)
            bad = ~(finite.all(axis=tuple(range(2, finite.ndim))) if finite.ndim > 2 else finite)
            if bad.any():
                frame, joint = np.argwhere(bad)[0]
                return self.skeleton.names[joint], int(frame), what
        return None

    def replace(self, **changes) -> "Motion":
        return dataclasses.replace(self, **changes)

    # -- kinematics ------------------------------------------------------------
    def world_rotations(self) -> np.ndarray:
        """World rotations (F, J, 4) by forward kinematics, without the positions."""
        return forward_kinematics(self.skeleton.parents, self.rotations, None)[0]

    def world(self, joints: Sequence[str | int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (F, J, 4) and positions (F, J, 3) by forward kinematics; of
        ``joints`` only (F, len(joints), ...), in that order, when given (only their
        ancestors are composed)."""
        if joints is None:
            return forward_kinematics(self.skeleton.parents, self.rotations, self.translations)
        wanted = self.skeleton.indices(joints)
        chain = set()
        for j in wanted.tolist():
            while j >= 0 and j not in chain:
                chain.add(j)
                j = int(self.skeleton.parents[j])
        chain = np.array(sorted(chain))
        index = np.full(len(self.skeleton), -1)
        index[chain] = np.arange(len(chain))
        parents = self.skeleton.parents[chain]
        wr, wp = forward_kinematics(np.where(parents >= 0, index[parents], -1), self.rotations[:, chain],
                                    self.translations[:, chain])
        return wr[:, index[wanted]], wp[:, index[wanted]]

    # -- selections --------------------------------------------------------------
    def subset(self, joints: Sequence[str | int]) -> "Motion":
        """Keep only ``joints`` (names or indices); each is re-parented to its
        nearest kept ancestor with the dropped joints' transforms composed in,
        so world poses of the kept joints do not change."""
        sk = self.skeleton
        keep = np.unique(sk.indices(joints))
        kept = set(keep.tolist())
        new_index = {old: new for new, old in enumerate(keep)}
        parents = []
        for j in keep:
            p = sk.parents[j]
            while p >= 0 and p not in kept:
                p = sk.parents[p]
            parents.append(p)
        parents = np.array(parents, dtype=np.int64)
        rest_wr, rest_wp = sk.rest_world()
        wr, wp = self.world()
        rest_r, rest_t = _relative(rest_wr[None], rest_wp[None], keep, parents)
        rots, trans = _relative(wr, wp, keep, parents)
        new_parents = np.array([new_index[p] if p >= 0 else -1 for p in parents], dtype=np.int64)
        skeleton = Skeleton(tuple(sk.names[j] for j in keep), new_parents, rest_t[0], rest_r[0])
        groups = {}
        for name, idx in self.groups.items():
            sel = [new_index[i] for i in idx.tolist() if i in kept]
            if sel:
                groups[name] = sel
        return Motion(skeleton, self.times.copy(), rots, trans, self.confidence[:, keep], groups, dict(self.meta))

    def slice(self, t0: float | None = None, t1: float | None = None) -> "Motion":
        """Frames with ``t0 <= time <= t1`` (seconds; None for open ends), times kept."""
        lo = -np.inf if t0 is None else t0
        hi = np.inf if t1 is None else t1
        sel = (self.times >= lo) & (self.times <= hi)
        return self.replace(
            times=self.times[sel], rotations=self.rotations[sel], translations=self.translations[sel],
            confidence=self.confidence[sel], meta=dict(self.meta),
        )

    def resample(self, fps: float) -> "Motion":
        """Uniform timeline at ``fps`` from the first frame: slerp for rotations,
        linear interpolation for translations and confidence (a block of frames at a
        time: memory of the output and a block, not of copies of the take)."""
        if fps <= 0:
            raise ValueError("fps must be positive")
        if self.frames == 0:
            return self.replace(meta={**self.meta, "fps": float(fps)})
        n = int(np.floor(self.duration * fps + GRID_TOLERANCE)) + 1  # a last frame a hair early still counts
        times = self.times[0] + np.arange(n) / fps
        times[-1] = min(times[-1], self.times[-1])
        rots, trans, conf = interpolate(self.times, times, self.rotations, self.translations, self.confidence)
        return self.replace(times=times, rotations=rots, translations=trans, confidence=conf,
                            meta={**self.meta, "fps": float(fps)})


def interpolate(times: np.ndarray, at: np.ndarray, rotations=None, translations=None, confidence=None,
                block: int = BLOCK):
    """Samples at times ``at`` (seconds, clamped to the recorded span) of per-frame arrays
    with the time axis first: slerp for rotations (..., 4), made sign-continuous along
    time, linear for translations and confidence; ``block`` output samples at a time.
    Arrays given as None come back as None."""
    times = np.asarray(times, dtype=np.float64)
    at = np.asarray(at, dtype=np.float64)
    out = [None if v is None else np.empty((len(at),) + v.shape[1:], dtype=np.result_type(v, np.float64))
           for v in (rotations, translations, confidence)]
    for s in range(0, len(at), block):
        part = at[s:s + block]
        if len(times) == 1:
            idx = nxt = np.zeros(len(part), dtype=np.int64)
            w = np.zeros(len(part))
        else:
            idx = np.clip(np.searchsorted(times, part, side="right") - 1, 0, len(times) - 2)
            nxt = idx + 1
            w = np.clip((part - times[idx]) / (times[nxt] - times[idx]), 0.0, 1.0)
        if rotations is not None:
            q = rot.slerp(rotations[idx], rotations[nxt], w.reshape((-1,) + (1,) * (rotations.ndim - 2))
                          * np.ones(rotations.shape[1:-1]))
            out[0][s:s + block] = rot.continuous(q, axis=0, after=out[0][s - 1] if s else None)
        for k, v in ((1, translations), (2, confidence)):
            if v is not None:
                ww = w.reshape((-1,) + (1,) * (v.ndim - 1))
                out[k][s:s + block] = (1 - ww) * v[idx] + ww * v[nxt]
    return tuple(out)


NTSC = (24000 / 1001, 30000 / 1001, 60000 / 1001)


def uniform_grid(times: np.ndarray, tolerance: float = None, hint: float | None = None):
    """(rate, largest deviation s) of a uniform timeline within ``tolerance`` frames of
    every time (``Motion.grid``), or None."""
    tolerance = GRID_TOLERANCE if tolerance is None else tolerance
    times = np.asarray(times, dtype=np.float64)
    n = len(times)
    if n < 3:
        return (float(1.0 / (times[1] - times[0])) if n == 2 else float(hint or 0.0)), 0.0
    k = np.arange(n, dtype=np.float64)
    slope = float(np.polyfit(k, times, 1)[0])  # least squares: rounding and jitter average out
    if not slope > 0:
        return None
    fit = 1.0 / slope
    for rate in [r for r in (hint, round(fit), *NTSC) if r and abs(r - fit) <= 0.01 * fit] + [fit]:
        residual = times - k / rate
        offset = 0.5 * (residual.max() + residual.min())  # the grid's start that centres the deviations
        worst = float(np.max(np.abs(residual - offset)))
        if worst <= tolerance / rate:
            return float(rate), worst
    return None


def _relative(wr, wp, joints, parents):
    """Local rotations/translations of ``joints`` relative to ``parents`` (-1: world)."""
    r = wr[:, joints].copy()
    t = wp[:, joints].copy()
    has = parents >= 0
    if np.any(has):
        pj = parents[has]
        inv = rot.conjugate(wr[:, pj])
        r[:, has] = rot.mul(inv, wr[:, joints[has]])
        t[:, has] = rot.apply(inv, wp[:, joints[has]] - wp[:, pj])
    return r, t
