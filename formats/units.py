"""Length units of skeletons: the names users give them and the detection of a file's
unit from the size of the human it holds.

A rig's rest pose may stand, lie along an axis (Bandai-Namco) or hang under a
carrier root far from the body, so the size is not its extent: it is the
stature estimated from bone lengths alone. The longest chain of bones between
two end joints (a hand to the opposite foot) is about ``CHAIN_PER_STATURE``
statures long in human rigs (measured on CMU, Mixamo, MotionBuilder and
Bandai-Namco skeletons: 1.30-1.40).
"""

from __future__ import annotations

import re

import numpy as np

UNITS = {"m": 1.0, "dm": 0.1, "cm": 0.01, "mm": 0.001, "in": 0.0254, "cmu": 0.0254 / 0.45}  # metres per unit
UNIT_NAMES = {"m": "metres", "dm": "decimetres (MakeHuman)", "cm": "centimetres", "mm": "millimetres", "in": "inches",
              "cmu": "CMU units (0.45 inch)"}
HUMAN_STATURE = (1.0, 2.3)  # metres: what counts as a human
TYPICAL_STATURE = 1.7
CHAIN_PER_STATURE = 1.35
HUMAN_MIN_JOINTS = 10
HEAD = re.compile(r"head|neck|skull", re.I)  # joint names that say what a joint is
HAND = re.compile(r"hand|wrist|palm", re.I)
FOOT = re.compile(r"foot|ankle|toe|heel", re.I)


def parse_units(text) -> float:
    """Metres per unit from a unit name (m, dm, cm, mm, in, cmu) or a number; ValueError otherwise."""
    if isinstance(text, (int, float)):
        value = float(text)
    else:
        key = str(text).strip().lower()
        if key in UNITS:
            return UNITS[key]
        try:
            value = float(key)
        except ValueError:
            raise ValueError(f"expected one of {', '.join(UNITS)} or metres per unit, found {text!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"expected a positive number of metres per unit, found {text!r}")
    return value


def unit_name(metres_per_unit: float) -> str:
    """``cm`` for 0.01, else the number of metres per unit."""
    return next((k for k, v in UNITS.items() if abs(v - metres_per_unit) <= 1e-12 * v), f"{metres_per_unit:g} m")


def longest_chain(parents, offsets) -> float:
    """Length (file units) of the longest path of bones between two end joints; a root
    with one child is not an end (a carrier root far from the body does not count)."""
    parents = np.asarray(parents)
    lengths = np.linalg.norm(np.asarray(offsets, dtype=np.float64), axis=1)
    down = np.zeros(len(parents))
    best = 0.0
    children: list[list[int]] = [[] for _ in parents]
    for j, p in enumerate(parents):
        if p >= 0:
            children[p].append(j)
    for j in reversed(range(len(parents))):  # parents come before their children
        reach = sorted((down[k] + lengths[k] for k in children[j]), reverse=True)
        down[j] = reach[0] if reach else 0.0
        if len(reach) >= 2:
            best = max(best, reach[0] + reach[1])
    return float(best)


def stature(parents, offsets) -> float:
    """Estimated standing height of a human rig, in its file units."""
    return longest_chain(parents, offsets) / CHAIN_PER_STATURE


STRAIGHT_LEG_DEG = 12.0  # a leg this close to vertical in the rest pose stands straight


def standing_height(names, parents, rest_positions) -> float | None:
    """The height of a rest pose that stands straight (Y up, in its own units): from its
    lowest point to its highest, when a head is at its top, a foot at its bottom and every
    leg (from the joint below the pelvis to the highest foot joint) within
    ``STRAIGHT_LEG_DEG`` of vertical (a T-pose or an A-pose on straight legs); None for a rest
    that lies down, hangs, splays its legs or has no head and feet."""
    p = np.asarray(rest_positions, dtype=np.float64)
    y = p[:, 1]
    head = [j for j, n in enumerate(names) if HEAD.search(n)]
    feet = [j for j, n in enumerate(names) if FOOT.search(n)]
    if not head or not feet or len(y) < 2:
        return None
    top, bottom = float(y.max()), float(y.min())
    extent = top - bottom
    if extent <= 0 or y[head].max() < top - 0.25 * extent or y[feet].min() > bottom + 0.1 * extent:
        return None
    ankles = [f for f in feet if parents[f] < 0 or not FOOT.search(names[parents[f]])]  # a leg's highest foot joint

    def up_from(j):
        out = [j]
        while parents[out[-1]] >= 0:
            out.append(int(parents[out[-1]]))
        return out

    legs = 0
    for f in ankles:
        others = {a for g in ankles if g != f for a in up_from(g)}
        path = up_from(f)  # up to the joint the legs branch from (twist joints beside a leg do not stop it)
        hip = next((path[i - 1] for i, a in enumerate(path) if a in others and i > 0), path[-1])
        leg = p[hip] - p[f]
        if np.linalg.norm(leg) < 0.2 * extent:
            continue  # no leg above it: an IK helper at the foot (the UE5 mannequin's ik_foot_l)
        if np.degrees(np.arccos(np.clip(leg[1] / np.linalg.norm(leg), -1, 1))) > STRAIGHT_LEG_DEG:
            return None
        legs += 1
    return extent if legs else None


def looks_human(names) -> bool:
    """Joint names with a head, hands and feet."""
    return len(names) >= HUMAN_MIN_JOINTS and all(any(p.search(n) for n in names) for p in (HEAD, HAND, FOOT))


def detect(names, parents, offsets) -> tuple[str, float, str, bool]:
    """(unit name, metres per unit, why, a guess?) for a skeleton of file units.

    For a rig whose names say human (``looks_human``), the unit that makes the
    estimated stature human (``HUMAN_STATURE``) wins, the one nearest
    ``TYPICAL_STATURE`` among several (then it is a guess), and when none does,
    the nearest unit, also a guess. A rig of ``HUMAN_MIN_JOINTS`` or more joints
    whose names do not say human is taken as metres, a guess; a smaller one as
    metres.
    """
    size = stature(parents, offsets)
    human = looks_human(names)
    if size <= 0 or len(names) < HUMAN_MIN_JOINTS:
        return "m", 1.0, "not a human rig: taken as metres", False
    if not human:  # a hand, a prop, a quadruped: its size says nothing of its unit
        return "m", 1.0, (f"not a human rig by its joint names (no head, hands and feet): taken as metres "
                          f"({size:.3g} m tall); give --units if it is not"), True
    fits = sorted((abs(np.log(size * s / TYPICAL_STATURE)), name, s) for name, s in UNITS.items()
                  if HUMAN_STATURE[0] <= size * s <= HUMAN_STATURE[1])
    if fits:
        _, name, s = fits[0]
        why = f"a human {size * s:.2f} m tall in {UNIT_NAMES[name]}"
        if len(fits) > 1:
            other = fits[1][1]
            return name, s, why + f" (or {size * UNITS[other]:.2f} m in {UNIT_NAMES[other]}: a guess)", True
        return name, s, why, False
    if human:
        name, s = min(UNITS.items(), key=lambda kv: abs(np.log(size * kv[1] / TYPICAL_STATURE)))
        return name, s, (f"no unit makes this human rig 1.0-2.3 m tall; nearest: {size * s:.2f} m in "
                         f"{UNIT_NAMES[name]} (a guess)"), True
    return "m", 1.0, f"no unit makes this rig human-sized: taken as metres ({size:.3g} m tall)", False
