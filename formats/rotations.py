"""Quaternion maths, vectorised over any leading shape.

Conventions: quaternions are ``(w, x, y, z)`` arrays with the scalar first,
unit length, composing like column-vector rotation matrices
(``mul(a, b)`` rotates by ``b`` first, then ``a``). Angles are radians unless
a function says degrees. Euler orders are intrinsic and written as the axes
in application order of the matrix product, e.g. ``"ZXY"`` means
``R = Rz @ Rx @ Ry`` (BVH's channel order); scipy's ``Rotation`` does the
Euler conversions.
"""

from __future__ import annotations

import numpy as np

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def identity(shape: int | tuple[int, ...] = ()) -> np.ndarray:
    """Identity quaternions of the given leading shape."""
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    return np.broadcast_to(IDENTITY, shape + (4,)).copy()


def normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions; an all-zero quaternion becomes the identity."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(n > 0, q / np.where(n > 0, n, 1.0), IDENTITY)


def conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate, which is the inverse of a unit quaternion."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def inverse(q: np.ndarray) -> np.ndarray:
    """Inverse ``conj(q) / |q|^2``; equal to the conjugate for unit quaternions,
    and exact for the nearly-unit quaternions read from rounded text."""
    q = np.asarray(q, dtype=np.float64)
    return conjugate(q) / np.sum(q * q, axis=-1, keepdims=True)


def _product_tensors() -> tuple[np.ndarray, np.ndarray]:
    """The Hamilton product and the cross product as constant tensors: ``(a*b)_k = a_i b_j
    H_ijk`` and ``(a x b)_k = a_i b_j e_ijk`` (the Levi-Civita symbol)."""
    h = np.zeros((4, 4, 4))
    for k, terms in enumerate(("+00 -11 -22 -33", "+01 +10 +23 -32", "+02 -13 +20 +31", "+03 +12 -21 +30")):
        for t in terms.split():
            h[int(t[1]), int(t[2]), k] = 1.0 if t[0] == "+" else -1.0
    e = np.zeros((3, 3, 3))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        e[i, j, k], e[j, i, k] = 1.0, -1.0
    return h, e


_HAMILTON, _LEVI_CIVITA = _product_tensors()
FEW = 192  # values up to which one einsum over the constant tensor beats the products' ~30
# array operations (a live frame's joints); beyond, einsum's generic loop is the slower


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``), broadcasting."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.size + b.size <= FEW:
        return np.einsum("...i,...j,ijk->...k", a, b, _HAMILTON)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def apply(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate 3-vectors ``v`` by unit quaternions ``q`` (broadcasting)."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * _cross(u, v)
    return v + w * t + _cross(u, t)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of 3-vectors on the last axis, broadcasting, without its axis handling
    (which costs more than the product on the small arrays of a joint loop)."""
    if a.size + b.size <= FEW:
        return np.einsum("...i,...j,ijk->...k", a, b, _LEVI_CIVITA)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def to_matrix(q: np.ndarray) -> np.ndarray:
    """3x3 rotation matrices (acting on column vectors) from unit quaternions."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = np.moveaxis(q, -1, 0)
    m = np.stack(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    )
    return m.reshape(q.shape[:-1] + (3, 3))


def _rotation():
    """scipy's ``Rotation``, imported on first use: importing it costs ~0.4 s of CPU at
    start-up, which commands that never convert matrices or Euler angles (``live``) skip."""
    from scipy.spatial.transform import Rotation

    return Rotation


def _scipy(q: np.ndarray):
    return _rotation().from_quat(np.asarray(q, dtype=np.float64).reshape(-1, 4), scalar_first=True)


def from_matrix(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (w >= 0) from 3x3 rotation matrices."""
    m = np.asarray(m, dtype=np.float64)
    q = _rotation().from_matrix(m.reshape(-1, 3, 3)).as_quat(scalar_first=True)
    return q.reshape(m.shape[:-2] + (4,))


def from_euler(angles: np.ndarray, order: str, degrees: bool = False) -> np.ndarray:
    """Quaternions from intrinsic Euler angles; ``order`` like ``"ZXY"``.

    ``angles[..., i]`` is the angle about ``order[i]``; one to three axes.
    Composed as the product of the axis rotations (``Rz @ Rx @ Ry`` for
    "ZXY"), one component array at a time: several times faster than
    scipy's ``from_euler`` on the large arrays a BVH file holds (scipy is
    the oracle in the tests).
    """
    angles = np.asarray(angles, dtype=np.float64)
    order = order.upper()
    if len(order) != angles.shape[-1] or not set(order) <= set("XYZ"):
        raise ValueError(f"order {order!r} needs {len(order)} angles about X, Y or Z, got {angles.shape[-1]}")
    half = (np.radians(angles) if degrees else angles) * 0.5
    c, s = np.cos(half), np.sin(half)
    first = "XYZ".index(order[0])
    w = c[..., 0]
    v = [np.zeros_like(w) for _ in range(3)]
    v[first] = s[..., 0]
    for i, axis in enumerate(order[1:], 1):
        # (w, v) * (ci, si e_k) = (w ci - si v_k, ci v + si (w e_k + v x e_k))
        k = "XYZ".index(axis)
        ci, si = c[..., i], s[..., i]
        k1, k2 = (k + 1) % 3, (k + 2) % 3  # v x e_k has v[k2] at k1 and -v[k1] at k2
        nw = w * ci - si * v[k]
        nv = [None, None, None]
        nv[k] = v[k] * ci + si * w
        nv[k1] = v[k1] * ci + si * v[k2]
        nv[k2] = v[k2] * ci - si * v[k1]
        w, v = nw, nv
    return np.stack([w, *v], axis=-1)


def to_euler(q: np.ndarray, order: str, degrees: bool = False) -> np.ndarray:
    """Intrinsic Euler angles (three axes, ``order`` like ``"ZXY"``) from quaternions."""
    q = np.asarray(q, dtype=np.float64)
    e = _scipy(q).as_euler(order.upper(), degrees=degrees, suppress_warnings=True)
    return e.reshape(q.shape[:-1] + (3,))


def continuous_euler(angles: np.ndarray, degrees: bool = False, after: np.ndarray | None = None) -> np.ndarray:
    """Intrinsic Euler angles (F, ..., 3) of three distinct axes, each frame's triple changed to
    the equivalent one nearest the frame before: ``(a, b, c)`` or ``(a + pi, pi - b, c + pi)``,
    each angle moved by whole turns. A curve of them then turns as the rotation does (a
    10-degree turn is never a 350-degree jump, nor a flip of all three through gimbal
    alternatives). ``after``: the triple before the first frame (a previous block).

    Which of the two triples a frame takes depends only on which the frame before took
    (distances are taken modulo whole turns), so the choices are a two-state chain
    (``two_state``), solved for every frame at once; the whole turns are then ``np.unwrap``'s."""
    a = np.asarray(angles, dtype=np.float64)
    if not len(a):
        return a.copy()
    turn, half = (360.0, 180.0) if degrees else (2 * np.pi, np.pi)
    alt = np.stack([a[..., 0] + half, half - a[..., 1], a[..., 2] + half], axis=-1)

    def far(x, y):  # squared distance modulo whole turns, per triple
        d = x - y
        return np.sum((d - turn * np.round(d / turn)) ** 2, axis=-1)

    own_before, alt_before = np.concatenate([a[:1], a[:-1]]), np.concatenate([alt[:1], alt[:-1]])
    when_own = far(alt, own_before) < far(a, own_before)  # the frame before took its own triple
    when_alt = far(alt, alt_before) < far(a, alt_before)  # ... or the other
    before = None if after is None else np.asarray(after, dtype=np.float64)
    first = np.zeros(a.shape[1:-1], dtype=bool) if before is None else far(alt[0], before) < far(a[0], before)
    when_own[0] = when_alt[0] = first
    state = two_state(when_own, when_alt)
    out = np.where(state[..., None], alt, a)
    if before is None:
        return np.unwrap(out, period=turn, axis=0)
    return np.unwrap(np.concatenate([before[None], out], axis=0), period=turn, axis=0)[1:]


def two_state(when_first: np.ndarray, when_second: np.ndarray) -> np.ndarray:
    """The states (bool, along axis 0) of a chain whose state at ``f`` is ``when_second[f]``
    when the state at ``f - 1`` is True and ``when_first[f]`` when it is False, starting from
    ``when_first[0]`` (give both the same at 0). Solved without a loop over ``f``: each step
    is ``s = c XOR (k AND s_before)`` with ``c = when_first``, ``k = c XOR when_second``, so
    a state is the XOR of ``c`` since the last step whose ``k`` is False."""
    c = np.asarray(when_first, dtype=bool)
    k = c ^ np.asarray(when_second, dtype=bool)
    k[:1] = False
    index = np.arange(len(c)).reshape((-1,) + (1,) * (c.ndim - 1))
    reset = np.maximum.accumulate(np.where(~k, index, 0), axis=0)
    ones = np.cumsum(c, axis=0)
    before = np.take_along_axis(np.concatenate([np.zeros_like(ones[:1]), ones], axis=0), reset, axis=0)
    return ((ones - before) % 2).astype(bool)


def log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (axis * angle, radians) of unit quaternions, angle in [0, pi]."""
    q = np.asarray(q, dtype=np.float64)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    # angle / s -> 2 as s -> 0 (first-order series of 2*atan2(s, w)/s with w ~ 1)
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return v * scale


def exp(r: np.ndarray) -> np.ndarray:
    """Unit quaternions from rotation vectors (axis * angle, radians)."""
    r = np.asarray(r, dtype=np.float64)
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    half = 0.5 * angle
    scale = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([np.cos(half), r * scale], axis=-1)


def about(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) of turns by ``angles`` (..., radians) about one unit ``axis`` (3,)."""
    half = 0.5 * np.asarray(angles, dtype=np.float64)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def angle(q: np.ndarray) -> np.ndarray:
    """Rotation angle in radians, in [0, pi], of unit quaternions."""
    q = np.asarray(q, dtype=np.float64)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., 1:], axis=-1), np.abs(q[..., 0]))


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in radians of the rotation taking ``a`` to ``b``."""
    return angle(mul(conjugate(a), b))


def slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation from ``a`` (t=0) to ``b`` (t=1), shortest arc.

    ``t`` broadcasts against the leading shape of ``a`` and ``b``.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    d = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(d < 0, -b, b)
    d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    sin = np.sin(theta)
    close = sin < 1e-9
    safe = np.where(close, 1.0, sin)
    wa = np.where(close, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(close, t, np.sin(t * theta) / safe)
    return normalize(wa * a + wb * b)


def continuous(q: np.ndarray, axis: int = 0, after: np.ndarray | None = None) -> np.ndarray:
    """Flip signs along ``axis`` so that neighbouring quaternions have dot >= 0.

    ``q`` and ``-q`` are the same rotation; filters and interpolation need
    the sequence on one hemisphere relative to its predecessor. ``after``: the
    quaternions that come before ``q[0]`` (a previous block), which it then follows.
    """
    q = np.moveaxis(np.asarray(q, dtype=np.float64), axis, 0)
    if after is not None:
        q = np.concatenate([np.asarray(after, dtype=np.float64)[None], q], axis=0)
    if len(q) < 2:
        return np.moveaxis(q.copy(), 0, axis)
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.cumsum(dots < 0, axis=0) % 2
    sign = np.concatenate([np.ones((1,) + flips.shape[1:]), 1.0 - 2.0 * flips], axis=0)
    out = q * sign[..., None]
    return np.moveaxis(out[1:] if after is not None else out, 0, axis)


def swing_twist(q: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split ``q = swing * twist`` with ``twist`` about the unit ``axis``.

    ``axis`` is in the rotated frame's local coordinates (the bone axis).
    """
    q = np.asarray(q, dtype=np.float64)
    axis = np.asarray(axis, dtype=np.float64)
    proj = np.sum(q[..., 1:] * axis, axis=-1, keepdims=True) * axis
    twist = np.concatenate([q[..., :1], np.broadcast_to(proj, q[..., 1:].shape)], axis=-1)
    twist = normalize(twist)
    swing = mul(q, conjugate(twist))
    return swing, twist


def between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Shortest-arc rotation taking direction ``u`` onto direction ``v``."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    d = np.sum(u * v, axis=-1, keepdims=True)
    c = _cross(u, v)
    q = np.concatenate([1.0 + d, c], axis=-1)
    # opposite directions: any axis perpendicular to u
    opposite = (1.0 + d)[..., 0] < 1e-12
    if np.any(opposite):
        helper = np.where(np.abs(u[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        perp = _cross(u, helper)
        perp /= np.linalg.norm(perp, axis=-1, keepdims=True)
        q = np.where(opposite[..., None], np.concatenate([np.zeros_like(d), perp], axis=-1), q)
    return normalize(q)
