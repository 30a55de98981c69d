"""Feet on the floor: the floor a take stands on, each foot's contacts, and the feet locked
where they landed by two-joint leg IK.

Units are metres and seconds, Y up. A leg is found the way ``retarget`` finds joints
(``joint_roles``: by the rig's shape, its names a prior): hip (the thigh joint), knee,
ankle (the heel's contact point) and toe (the ankle's child: a toe joint or an End Site).

* Floor: the plane under the standing toes (samples slower than ``STAND_SPEED``), its tilt
  (at most ``MAX_TILT_DEG``) turned level and its height put at y = 0, the toes' low
  percentile ``FLOOR_PERCENTILE`` on it.
* Contacts, for the heel and the toe of each foot apart: on when the joint is within
  ``ON_HEIGHT`` of its standing height and slower than ``ON_SPEED``, off when higher than
  ``OFF_HEIGHT`` or faster than ``OFF_SPEED`` (hysteresis), two joined when the joint
  left the floor for less than ``MIN_LIFT_S``, kept when they last ``MIN_CONTACT_S`` or
  more.
* Lock: while a contact lasts the joint stays where it landed (not higher than
  ``GROUND_TOLERANCE`` above its standing height), eased out over ``EASE_S`` after it (no
  jump in speed); the ankle reaches its target by analytic IK in the knee's own plane
  (``_knee_pole``), the reach softened within ``SOFT_REACH`` of a straight leg so a knee
  never pops, the hips lowered only where a leg cannot reach its target without
  straightening past that; the foot turned so its toe reaches the toe's target; no toe
  or heel under the floor. Joints above the hips and the arms keep their local
  rotations, so the upper body's pose relative to the hips does not change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formats import rotations as rot
from formats.motion import Motion
from mocap_cli.errors import InputError
from mocap_cli.solve.engine import runs_of

STAND_SPEED = 0.3  # m/s: a toe slower than this may be standing (the floor's samples)
MAX_TILT_DEG = 5.0  # a floor tilted more than this is taken as level (slopes are not floors)
FLOOR_PERCENTILE = 5.0  # the standing toes' low percentile that is put on the floor
ON_HEIGHT, OFF_HEIGHT = 0.02, 0.04  # m above the joint's standing height
ON_SPEED, OFF_SPEED = 0.3, 0.6  # m/s, horizontal and vertical
SPEED_SMOOTH_S = 0.03  # speeds from positions smoothed over this (a Gaussian's sigma)
MIN_CONTACT_S = 0.08
MIN_LIFT_S = 0.1  # a joint off the floor for less than this between two contacts never left it
EASE_S = 0.2
MAX_DROP = 0.03  # m: the hips go down no further for a foot out of reach (it slides instead)
SOFT_REACH = 0.02  # share of the leg's length over which the reach is softened
TOE_HEIGHT = 0.01  # m: a standing toe joint's height above the floor, at most
GROUND_TOLERANCE = 0.01  # m: a contact landing higher above the joint's standing height is brought down
REACH_SMOOTH_S = 0.1  # s: a straight leg's own reach smoothed over a Gaussian of this sigma
REACH_JITTER_S = 0.12  # s: what a lock adds to a leg's reach, smoothed over a Gaussian of this sigma
# (the hips' jitter, and a long stance's stretch, would otherwise reach the knee's angle at once)
POLE_SMOOTH_S = 0.1  # s: the knee's plane averaged over a Gaussian of this sigma
POLE_BENT_DEG = 5.0  # a knee bent less than this shows no plane of its own...
POLE_SURE_DEG = 20.0  # ...and one bent this much or more shows its own
SIDES = ("Left", "Right")


@dataclass(frozen=True)
class Leg:
    """Joint indices of one leg: ``hips`` the pelvis joint above it (carries the hips' motion)."""

    side: str
    hips: int
    hip: int
    knee: int
    ankle: int
    toe: int


def legs(motion: Motion) -> list[Leg]:
    """Both legs of a humanoid ``motion``, found as retarget finds them (by the rig's shape,
    its names a prior)."""
    from mocap_cli.retarget import first_pose, joint_roles

    sk = motion.skeleton
    mapping = joint_roles(sk, first_pose(motion)).mapping
    index = {name: j for j, name in mapping.items()}
    out = []
    for side in SIDES:
        need = [f"Hip{side}", f"Knee{side}", f"Ankle{side}"]
        missing = [n for n in need if n not in index]
        if missing or "SpineBase" not in index:
            raise InputError(f"feet: no {side.lower()} leg found in this skeleton ({len(sk)} joints, root "
                             f"{sk.names[0]!r}): missing {', '.join(missing or ['the hips'])}; the feet step "
                             "needs a humanoid rig with hips, knees and ankles")
        hip, knee, ankle = (index[n] for n in need)
        toes = [index[f"Foot{side}"]] if f"Foot{side}" in index else \
            [j for j in range(len(sk)) if sk.parents[j] == ankle]
        if not toes:
            raise InputError(f"feet: the {side.lower()} ankle {sk.names[ankle]!r} has no toe joint or End Site")
        toe = max(toes, key=lambda j: float(np.linalg.norm(sk.offsets[j])))
        out.append(Leg(side, index["SpineBase"], hip, knee, ankle, toe))
    return out


def _smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    from scipy.ndimage import gaussian_filter1d

    return gaussian_filter1d(x, sigma_frames, axis=0, mode="nearest") if sigma_frames > 0.3 and len(x) > 1 else x


def _speeds(pos: np.ndarray, times: np.ndarray) -> np.ndarray:
    """|velocity| (F, n) of positions (F, n, 3), m/s, from smoothed positions."""
    if len(pos) < 2:
        return np.zeros(pos.shape[:2])
    rate = 1.0 / float(np.median(np.diff(times)))
    smooth = _smooth(pos, SPEED_SMOOTH_S * rate)
    return np.linalg.norm(np.gradient(smooth, times, axis=0), axis=-1)


def feet_positions(motion: Motion, feet: list[Leg]) -> np.ndarray:
    """World positions (F, 4, 3) of each leg's ankle and toe: left ankle, left toe, right..."""
    return motion.world([j for leg in feet for j in (leg.ankle, leg.toe)])[1]


def find_floor(feet_pos: np.ndarray, times: np.ndarray,
               height: float | None = None) -> tuple[np.ndarray, float, dict]:
    """(rotation (4,) that levels the floor, the height to subtract after it, what was found)
    from ``feet_pos`` (F, 4, 3: ``feet_positions``). ``height``: the floor's height given (no
    fit, no tilt)."""
    if height is not None:
        return rot.IDENTITY.copy(), float(height), {"floor": "given", "height_m": float(height), "tilt_deg": 0.0}
    toes = feet_pos[:, 1::2]
    speed = _speeds(toes, times)
    low = toes[..., 1] <= np.percentile(toes[..., 1], 50) + ON_HEIGHT
    points = toes[(speed < STAND_SPEED) & low]
    if len(points) < 3:
        points = toes.reshape(-1, 3)
    level, tilt = rot.IDENTITY.copy(), 0.0
    spread = np.ptp(points[:, [0, 2]], axis=0) if len(points) else np.zeros(2)
    if len(points) >= 10 and spread.min() > 0.3:  # a plane y = a x + b z + c, refitted without outliers
        keep = np.ones(len(points), dtype=bool)
        for _ in range(3):
            a = np.column_stack([points[keep, 0], points[keep, 2], np.ones(keep.sum())])
            coef, *_ = np.linalg.lstsq(a, points[keep, 1], rcond=None)
            resid = points[:, 1] - (coef[0] * points[:, 0] + coef[1] * points[:, 2] + coef[2])
            keep = np.abs(resid) < max(0.01, 2.5 * np.median(np.abs(resid[keep])))
        normal = np.array([-coef[0], 1.0, -coef[1]])
        normal /= np.linalg.norm(normal)
        tilt = float(np.degrees(np.arccos(normal[1])))
        if tilt <= MAX_TILT_DEG:
            level = rot.between(normal, np.array([0.0, 1.0, 0.0]))
        else:
            tilt = 0.0
    heights = rot.apply(level, points)[:, 1]
    floor = float(np.percentile(heights, FLOOR_PERCENTILE))
    return level, floor, {"floor": "from the standing toes", "height_m": floor, "tilt_deg": tilt,
                          "samples": int(len(points))}


def put_on_floor(motion: Motion, level: np.ndarray, floor: float) -> Motion:
    """``motion`` turned by ``level`` about the origin and lowered by ``floor``."""
    sk = motion.skeleton
    rots, trans = motion.rotations.copy(), motion.translations.copy()
    for r in np.flatnonzero(sk.parents < 0):
        rots[:, r] = rot.mul(level, rots[:, r])
        trans[:, r] = rot.apply(level, trans[:, r]) - np.array([0.0, floor, 0.0])
    return motion.replace(rotations=rots, translations=trans)


def contacts(pos: np.ndarray, times: np.ndarray) -> tuple[list[tuple[int, int]], float]:
    """Contacts [start, end) of one joint from its world positions (F, 3) on a level floor at
    y = 0, with the joint's standing height (m)."""
    speed = _speeds(pos[:, None], times)[:, 0]
    h = pos[:, 1]
    slow = speed < ON_SPEED
    stand = float(np.percentile(h[slow], 10)) if slow.any() else float(h.min())
    on = (h < stand + ON_HEIGHT) & slow
    off = (h > stand + OFF_HEIGHT) | (speed > OFF_SPEED)
    stay = ~off  # hysteresis: on below the low marks, off above the high ones
    stay[:1] = on[:1]
    state = rot.two_state(on, stay)
    rate = 1.0 / float(np.median(np.diff(times))) if len(times) > 1 else 30.0
    runs: list[tuple[int, int]] = []
    for s, e in runs_of(state):  # a lift shorter than MIN_LIFT_S is the sensor's noise: one contact
        if runs and (s - runs[-1][1]) / rate < MIN_LIFT_S:
            s = runs.pop()[0]
        runs.append((s, e))
    return [(s, e) for s, e in runs if (e - s) / rate >= MIN_CONTACT_S], stand


def _lock_offsets(pos: np.ndarray, runs, ground: float, rate: float,
                  stand: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """What to add (F, 3) to one joint's positions ``pos`` (F, 3) to lock it where each
    contact [start, end) of ``runs`` landed, no higher than ``GROUND_TOLERANCE`` above
    ``ground`` (m), and how locked it is (F,: 1 in a contact). Across the floor the lock is
    whole; upwards the joint still rises as it rose above the contact's band
    (``ON_HEIGHT`` over its own standing height ``stand``, default ``ground``): a heel
    lifting before the toe leaves is no slide, and holding it down would straighten the
    knee only to let it snap back. A lowering is eased in over ``EASE_S`` before the
    contact; after it the offset eases out along a cubic Hermite curve that starts at rest
    (the joint leaves the spot with no jump in speed) and ends on the original path with
    the original's speed."""
    stand = ground if stand is None else stand
    disp, weight = np.zeros_like(pos), np.zeros(len(pos))
    ease = max(2, int(round(EASE_S * rate)))
    path = _smooth(pos, SPEED_SMOOTH_S * rate)
    for s, e in runs:
        landed = pos[s] + disp[s]  # where it is, an earlier ease included...
        lo = max(0, s - ease)
        t = (np.arange(lo, s) - (s - ease)) / ease
        height = min(landed[1], ground + GROUND_TOLERANCE)  # ...brought down to the ground, eased in
        disp[lo:s, 1] += (t * t * (3 - 2 * t)) * (height - landed[1])
        landed[1] = height
        disp[s:e] = landed - pos[s:e]
        disp[s:e, 1] += np.maximum(0.0, pos[s:e, 1] - stand - ON_HEIGHT)
        weight[s:e] = 1.0
        hi = min(len(pos), e + ease)
        if hi <= e:
            continue
        speed = (path[e] - path[e - 1]) * rate  # the original's, as it leaves (its noise smoothed)
        t = (np.arange(e, hi) - (e - 1)) / ease
        h00, h10 = 2 * t ** 3 - 3 * t ** 2 + 1, t ** 3 - 2 * t ** 2 + t
        disp[e:hi] = h00[:, None] * disp[e - 1] - (h10 * ease / rate)[:, None] * speed
        weight[e:hi] = h00
    return disp, weight


def _knee_pole(hip, knee, ankle, thigh_rot, facing, rate: float):
    """Unit world directions (F, 3) the knee bends towards, off the hip-ankle line, carried
    in the thigh's frame ``thigh_rot`` (F, 4): a knee is a hinge, so its direction in the
    thigh's frame hardly moves. A frame's own direction counts in full where the knee is
    bent ``POLE_SURE_DEG`` or more, not at all under ``POLE_BENT_DEG`` (a nearly straight
    leg's plane is the sensor's noise), the take's median direction (weighted by the bend)
    in between; smoothed over ``POLE_SMOOTH_S``. ``facing`` (F, 3) where the leg is never
    bent."""
    line = ankle - hip
    line = line / np.maximum(np.linalg.norm(line, axis=-1, keepdims=True), 1e-12)
    thigh = knee - hip
    off = thigh - np.sum(thigh * line, -1, keepdims=True) * line
    sine = np.linalg.norm(off, axis=-1) / np.maximum(np.linalg.norm(thigh, axis=-1), 1e-12)
    low, high = np.sin(np.radians(POLE_BENT_DEG)), np.sin(np.radians(POLE_SURE_DEG))
    if not (sine > low).any():
        return facing / np.maximum(np.linalg.norm(facing, axis=-1, keepdims=True), 1e-12)
    local = rot.apply(rot.conjugate(thigh_rot), off / np.maximum(np.linalg.norm(off, axis=-1), 1e-12)[:, None])
    weight = np.clip((sine - low) / (high - low), 0.0, 1.0)
    usual = np.sum(local * weight[:, None], axis=0)
    usual /= max(float(np.linalg.norm(usual)), 1e-12)
    mixed = _smooth(weight[:, None] * local + (1 - weight[:, None]) * usual, POLE_SMOOTH_S * rate)
    mixed /= np.maximum(np.linalg.norm(mixed, axis=-1, keepdims=True), 1e-12)
    return rot.apply(thigh_rot, mixed)


def _soft_start(full, natural, rate: float):
    """Per frame, the hip-ankle distance (F,) past which the reach is softened: ``SOFT_REACH``
    of the leg's length ``full`` below a straight leg, or the original's own reach
    ``natural`` where that is longer (smoothed over ``REACH_SMOOTH_S``: the sensor's noise
    in a straight leg must not move the knee)."""
    natural = _smooth(natural, REACH_SMOOTH_S * rate)
    return np.maximum(full * (1 - SOFT_REACH), np.minimum(natural, full * (1 - 1e-6)))


def _two_bone(hip, knee, ankle, target, start, pole):
    """New knee and ankle world positions (F, 3) reaching ``target`` from ``hip`` with the
    knee towards ``pole`` (the knee's own plane); the reach softened past ``start`` (F,)."""
    a = np.linalg.norm(knee - hip, axis=-1)
    b = np.linalg.norm(ankle - knee, axis=-1)
    full = a + b
    to = target - hip
    d = np.linalg.norm(to, axis=-1)
    u = to / np.maximum(d, 1e-9)[:, None]
    room = np.maximum(full - start, 1e-9)
    d = np.where(d > start, start + room * (1 - np.exp(-np.maximum(d - start, 0.0) / room)), d)
    d = np.maximum(d, np.abs(a - b) + 1e-6)
    v = pole - np.sum(pole * u, -1, keepdims=True) * u
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    cos = np.clip((a * a + d * d - b * b) / (2 * a * d), -1.0, 1.0)
    new_knee = hip + a[:, None] * (cos[:, None] * u + np.sqrt(1 - cos * cos)[:, None] * v)
    return new_knee, hip + u * d[:, None]


def _steady_reach(hip, ankle, goal, rate: float):
    """``goal`` (F, 3) moved along its line from ``hip`` so that what the lock adds to the leg's
    reach (the hip-to-goal distance less the take's own hip-to-ankle one) is smoothed over
    ``REACH_JITTER_S``: with the foot held, the hips' own jitter would reach the knee's angle
    undamped (a near-straight knee turns by degrees for a millimetre of reach), where the
    take's ankle moved with the hips, and the stretch a long stance built up would be let go
    at once when the foot leaves."""
    to = goal - hip
    d, own = np.linalg.norm(to, axis=-1), np.linalg.norm(ankle - hip, axis=-1)
    added = _smooth((d - own)[:, None], REACH_JITTER_S * rate)[:, 0]
    return hip + to * ((own + added) / np.maximum(d, 1e-9))[:, None]


def _foot_direction(ankle, toe_goal, length):
    """Unit directions (F, 3) from the ankle towards its toe's goal, pitched up where a foot of
    ``length`` that way would put the toe under the floor (the goal nearer than the foot)."""
    u = toe_goal - ankle
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12)
    under = ankle[:, 1] + length * u[:, 1] < 0
    if under.any():
        y = np.clip(-ankle[under, 1] / np.maximum(length[under], 1e-9), -1.0, 1.0)
        flat = u[under][:, [0, 2]]
        flat = flat / np.maximum(np.linalg.norm(flat, axis=-1, keepdims=True), 1e-12) * np.sqrt(1 - y * y)[:, None]
        u[under] = np.column_stack([flat[:, 0], y, flat[:, 1]])
    return u


def _lower_hips(hips_y_drop_needed: np.ndarray, rate: float) -> np.ndarray:
    """A smooth drop of the hips (F,) at least as large as needed in every frame."""
    from scipy.ndimage import maximum_filter1d

    if not hips_y_drop_needed.any():
        return hips_y_drop_needed
    width = max(1, int(round(2 * EASE_S * rate)))
    held = maximum_filter1d(hips_y_drop_needed, 2 * width + 1, mode="nearest")
    smooth = _smooth(held, width / 2)
    return np.maximum(smooth, hips_y_drop_needed)


def _needed_drop(hip, target, full):
    """How far (F,) the hips must go down for ``target`` to be within ``full`` of ``hip``."""
    dvec = target - hip
    dy = dvec[:, 1]
    excess = np.sum(dvec * dvec, -1) - full * full
    disc = np.maximum(dy * dy - excess, 0.0)
    drop = -dy - np.sqrt(disc)
    return np.where(excess > 0, np.maximum(drop, 0.0), 0.0)


def lock(motion: Motion, feet: list[Leg], found: dict) -> Motion:
    """``motion`` (on a level floor at y = 0) with each contact locked where it landed."""
    sk = motion.skeleton
    rate = 1.0 / float(np.median(np.diff(motion.times))) if motion.frames > 1 else 30.0
    needed = {feet[0].hips, sk.parents[feet[0].hips]} | {j for leg in feet for j in
                                                         (*_chain(sk, leg), sk.parents[leg.hip], leg.ankle, leg.toe)}
    joints = sorted(j for j in needed if j >= 0)
    col = {j: i for i, j in enumerate(joints)}  # the world poses of the legs and what is above them only
    wr, wp = motion.world(joints)
    plan = []
    drop_needed = np.zeros(motion.frames)
    for leg in feet:
        d_heel, wh = _lock_offsets(wp[:, col[leg.ankle]], *found[leg.side]["heel"], rate=rate)
        toe_runs, toe_ground = found[leg.side]["toe"]  # a toe stands on the floor, whatever the sensor's bias
        d_toe, wt = _lock_offsets(wp[:, col[leg.toe]], toe_runs, min(toe_ground, TOE_HEIGHT), rate=rate,
                                  stand=toe_ground)
        ankle_goal = wp[:, col[leg.ankle]] + d_heel + (1 - wh)[:, None] * d_toe
        toe_goal = wp[:, col[leg.toe]] + d_toe + (1 - wt)[:, None] * d_heel
        foot = np.linalg.norm(wp[:, col[leg.toe]] - wp[:, col[leg.ankle]], axis=-1, keepdims=True)
        away = ankle_goal - toe_goal  # a locked toe: the heel on the foot's own length from it
        pivot = toe_goal + foot * away / np.maximum(np.linalg.norm(away, axis=-1, keepdims=True), 1e-12)
        ankle_goal = ankle_goal + wt[:, None] * (pivot - ankle_goal)
        lift = np.maximum(0.0, -np.minimum(toe_goal[:, 1], ankle_goal[:, 1]))
        ankle_goal[:, 1] += lift  # nothing under the floor: the foot raised as a whole
        toe_goal[:, 1] += lift
        full = np.linalg.norm(wp[:, col[leg.knee]] - wp[:, col[leg.hip]], axis=-1) + \
            np.linalg.norm(wp[:, col[leg.ankle]] - wp[:, col[leg.knee]], axis=-1)
        start = _soft_start(full, np.linalg.norm(wp[:, col[leg.ankle]] - wp[:, col[leg.hip]], axis=-1), rate)
        drop_needed = np.maximum(drop_needed, _needed_drop(wp[:, col[leg.hip]], ankle_goal, full * (1 - 1e-3)))
        plan.append((leg, ankle_goal, toe_goal, start))
    drop = _lower_hips(np.minimum(drop_needed, MAX_DROP), rate)  # beyond it the foot slides rather
    rots, trans = motion.rotations.copy(), motion.translations.copy()
    hips = feet[0].hips
    down = np.stack([np.zeros_like(drop), -drop, np.zeros_like(drop)], axis=-1)
    parent_of_hips = sk.parents[hips]
    if parent_of_hips >= 0:
        trans[:, hips] += rot.apply(rot.conjugate(wr[:, col[parent_of_hips]]), down)
    else:
        trans[:, hips] += down
    across = wp[:, col[feet[0].hip]] - wp[:, col[feet[1].hip]]  # left hip minus right: facing is across x up
    facing = np.cross(across, np.array([0.0, 1.0, 0.0]))
    for leg, ankle_goal, toe_goal, start in plan:
        hip, knee, ankle, toe = (wp[:, col[j]] + down for j in (leg.hip, leg.knee, leg.ankle, leg.toe))
        ankle_goal = _steady_reach(hip, ankle, ankle_goal, rate)
        pole = _knee_pole(hip, knee, ankle, wr[:, col[leg.hip]], facing, rate)
        new_knee, new_ankle = _two_bone(hip, knee, ankle, ankle_goal, start, pole)
        r1 = rot.between(knee - hip, new_knee - hip)  # the thigh turned, then the shin
        r2 = rot.between(rot.apply(r1, ankle - knee), new_ankle - new_knee)
        r21 = rot.mul(r2, r1)
        foot_now = rot.apply(r21, toe - ankle)
        r3 = rot.between(foot_now, _foot_direction(new_ankle, toe_goal, np.linalg.norm(toe - ankle, axis=-1)))
        chain = _chain(sk, leg)
        new_world = {leg.hip: rot.mul(r1, wr[:, col[leg.hip]]),
                     leg.ankle: rot.mul(r3, rot.mul(r21, wr[:, col[leg.ankle]]))}
        for j in chain:  # joints from the thigh to the ankle: each turned with what is above it
            if j not in new_world:
                new_world[j] = rot.mul(r21 if _below(sk, j, leg.knee) else r1, wr[:, col[j]])
        for j in [*chain, leg.ankle]:
            p = sk.parents[j]
            parent_world = new_world.get(p, wr[:, col[p]])
            rots[:, j] = rot.continuous(rot.normalize(rot.mul(rot.conjugate(parent_world), new_world[j])))
    return motion.replace(rotations=rots, translations=trans)


def _below(sk, j: int, k: int) -> bool:
    """Whether joint ``j`` is ``k`` or below it."""
    while j >= 0:
        if j == k:
            return True
        j = int(sk.parents[j])
    return False


def _chain(sk, leg: Leg) -> list[int]:
    """Joints from the thigh down to the ankle's parent, top first."""
    out, j = [], int(sk.parents[leg.ankle])
    while j >= 0 and j != sk.parents[leg.hip]:
        out.append(j)
        j = int(sk.parents[j])
    return out[::-1]


def find_contacts(feet_pos: np.ndarray, times: np.ndarray, feet: list[Leg]) -> dict:
    """Per side: {"heel": (runs, standing height), "toe": (runs, standing height)}, from
    ``feet_positions`` on a level floor at y = 0."""
    return {leg.side: {"heel": contacts(feet_pos[:, 2 * i], times), "toe": contacts(feet_pos[:, 2 * i + 1], times)}
            for i, leg in enumerate(feet)}


def measure(wp: np.ndarray, times: np.ndarray, feet: list[Leg], found: dict) -> dict:
    """How the contacts' joints behave (``feet_positions`` ``wp``): mean horizontal speed while
    standing (cm/s), share of contact frames more than 2.5 cm from where the contact landed,
    the lowest toe (cm) and the standing toes' median height (cm)."""
    rate = 1.0 / float(np.median(np.diff(times))) if len(times) > 1 else 30.0
    speeds, far, frames = [], 0, 0
    standing_toes = []
    for i, leg in enumerate(feet):
        for part, k in (("heel", 2 * i), ("toe", 2 * i + 1)):
            for s, e in found[leg.side][part][0]:
                path = wp[s:e, k][:, [0, 2]]
                if e - s > 1:
                    speeds.append(np.linalg.norm(np.diff(path, axis=0), axis=-1) * rate)
                far += int(np.sum(np.linalg.norm(path - path[0], axis=-1) > 0.025))
                frames += e - s
                if part == "toe":
                    standing_toes.append(wp[s:e, k, 1])
    toes = wp[:, 1::2, 1]
    speed = np.concatenate(speeds) if speeds else np.zeros(0)
    standing = np.concatenate(standing_toes) if standing_toes else np.zeros(0)
    return {"slide_cm_s": float(100 * speed.mean()) if speed.size else 0.0,
            "sliding_share": far / frames if frames else 0.0,
            "lowest_toe_cm": float(100 * toes.min()) if toes.size else 0.0,
            "standing_toe_cm": float(100 * np.median(standing)) if standing.size else 0.0}


def feet(motion: Motion, floor: float | None = None, lock_feet: bool = True) -> Motion:
    """``motion`` on its floor with the feet locked; ``floor``: the floor's height (m; None:
    found from the standing toes). ``meta["feet"]`` holds the floor, the contacts and the
    slide measured before and after."""
    if motion.frames < 2:
        return motion
    found_legs = legs(motion)
    t = motion.times
    feet_pos = feet_positions(motion, found_legs)
    level, height, floor_info = find_floor(feet_pos, t, floor)
    placed = put_on_floor(motion, level, height)
    feet_pos = rot.apply(level, feet_pos) - np.array([0.0, height, 0.0])  # as put_on_floor puts them
    found = find_contacts(feet_pos, t, found_legs)
    before = measure(feet_pos, t, found_legs, found)
    out = lock(placed, found_legs, found) if lock_feet else placed
    after = measure(feet_positions(out, found_legs), t, found_legs, found)
    report = {**floor_info, "contacts": {side: {part: [(float(motion.times[s]), float(motion.times[e - 1]))
                                                      for s, e in runs]
                                               for part, (runs, _) in parts.items()}
                                         for side, parts in found.items()},
              "before": before, "after": after}
    return out.replace(meta={**out.meta, "feet": report})


def render(report: dict) -> str:
    """``mocap feet --report``'s text."""
    rows = [f"floor: {report['floor']}, {100 * report['height_m']:.1f} cm moved to y = 0, "
            f"tilt {report['tilt_deg']:.2f} deg levelled"]
    for side, parts in report["contacts"].items():
        for part, runs in parts.items():
            spans = ", ".join(f"{a:.2f}-{b:.2f}" for a, b in runs[:8]) + (" ..." if len(runs) > 8 else "")
            rows.append(f"contacts {side.lower()} {part}: {len(runs)}" + (f" (s: {spans})" if runs else ""))
    b, a = report["before"], report["after"]
    rows.append(f"standing feet slide: {b['slide_cm_s']:.2f} cm/s before, {a['slide_cm_s']:.2f} cm/s after; "
                f"contact frames sliding > 2.5 cm: {100 * b['sliding_share']:.1f} % before, "
                f"{100 * a['sliding_share']:.1f} % after")
    rows.append(f"lowest toe: {b['lowest_toe_cm']:.1f} cm before, {a['lowest_toe_cm']:.1f} cm after; "
                f"standing toes at {b['standing_toe_cm']:.1f} cm before, {a['standing_toe_cm']:.1f} cm after")
    return "\n".join(rows)
