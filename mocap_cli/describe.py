"""What ``mocap info`` says about a motion: a plain dict, and its text form."""

from __future__ import annotations

import numpy as np

from formats.motion import GRID_TOLERANCE, Motion
from formats import skeletons
from formats.units import stature

TRACKED = 0.999  # confidence at or above this counts as tracked (1 = tracked, 0.5 = inferred)


def joint_counts(motion: Motion) -> tuple[int, int]:
    """(joints, End Sites): a BVH source's End Sites (``meta["bvh"]["end_sites"]``) are where
    a chain ends, not joints; every command counts them apart, whatever format holds them."""
    names = set(motion.skeleton.names)
    ends = sum(n in names for n in motion.meta.get("bvh", {}).get("end_sites", []))
    return len(names) - ends, ends


def counted(motion: Motion) -> str:
    """``31 joints (+5 End Sites), 2752 frames``: the same words from every command."""
    joints, ends = joint_counts(motion)
    return f"{joints} joints" + (f" (+{ends} End Sites)" if ends else "") + f", {motion.frames} frames"


def describe(motion: Motion) -> dict:
    """Facts of a motion: format, joints, frames, duration (s), fps, timing regularity,
    units, groups with the fraction of tracked samples, warnings."""
    sk = motion.skeleton
    dt = motion.intervals()
    grid = motion.grid()
    timing = {"regular": grid is not None, "tolerance_frames": GRID_TOLERANCE}
    if grid is not None and motion.frames > 2:
        timing.update(grid_fps=grid[0], grid_deviation_ms=1e3 * grid[1])
    if len(dt):
        mean = float(np.mean(dt))
        timing.update(min_interval=float(dt.min()), max_interval=float(dt.max()),
                      interval_sd_percent=float(100.0 * np.std(dt) / mean) if mean > 0 else 0.0)
    groups = {}
    ends = set(motion.meta.get("bvh", {}).get("end_sites", []))
    for name, idx in motion.groups.items():
        c = motion.confidence[:, idx]
        groups[name] = {"joints": int(sum(sk.names[j] not in ends for j in idx)),  # End Sites apart, as above
                        "tracked": float(np.mean(c >= TRACKED)) if c.size else 0.0}
    meta = motion.meta
    joints, end_sites = joint_counts(motion)
    return {
        "format": meta.get("format", "unknown"),
        "path": meta.get("source"),
        "frames": int(motion.frames),
        "joints": joints,  # BVH End Sites are where a chain ends, not joints
        "end_sites": end_sites,
        "skeletons": [{"path": p, "joints": n} for p, n in meta.get("skeletons", {}).items()],  # USD's Skeletons
        "roots": [sk.names[j] for j in np.flatnonzero(sk.parents < 0)],
        "duration": motion.duration,
        "fps": motion.fps,
        "timing": timing,
        "start_time": float(motion.times[0]) if motion.frames else 0.0,
        "units": meta.get("units", "m"),
        "scale": meta.get("scale", 1.0),
        "unit_reason": meta.get("unit_reason"),
        "size_m": sk.height(),
        "stature_m": skeletons.stature(sk) or stature(sk.parents, sk.offsets),
        "groups": groups,
        "takes": list(meta.get("takes", [])),
        "take": meta.get("take"),
        "warnings": list(meta.get("warnings", [])),
    }


def render(info: dict) -> str:
    """The text form of ``describe()``'s dict, one fact per line."""
    t = info["timing"]
    if info["frames"] < 2:
        rate = "n/a (single frame)"
    elif t["regular"]:
        rate = f"{t.get('grid_fps', info['fps']):.6g} fps (regular"
        if t.get("grid_deviation_ms", 0.0) > 1e-6:
            rate += (f": every frame within {t['grid_deviation_ms']:.4f} ms of a uniform timeline; up to "
                     f"{100 * t['tolerance_frames']:g} % of a frame counts as regular")
        rate += ")"
    else:
        rate = (f"{info['fps']:.6g} fps median, irregular: intervals {t['min_interval'] * 1e3:.2f}"
                f"-{t['max_interval'] * 1e3:.2f} ms, sd {t['interval_sd_percent']:.1f} %")
    units = info["units"]
    if info.get("scale", 1.0) != 1.0:
        units += f" ({info['scale']:.6g} m per unit, converted to metres)"
    if info.get("unit_reason"):
        units += f"; {info['unit_reason']}"
    sites = f"; +{info['end_sites']} End Sites" if info.get("end_sites") else ""
    lines = [
        ("file", info["path"] or "-"),
        ("format", info["format"]),
        ("joints", f"{info['joints']} (root{'s' if len(info['roots']) > 1 else ''}: {', '.join(info['roots'])}{sites})"),
        ("frames", str(info["frames"])),
        ("duration", f"{info['duration']:.4f} s from t={info['start_time']:.4f} s"),
        ("frame rate", rate),
        ("units", units),
        ("size", f"{info['stature_m']:.3f} m tall ({info['size_m']:.3f} m: largest extent of the rest pose)"
         if info["stature_m"] > 0
         else f"{info['size_m']:.3f} m: largest extent of the rest pose (no two limbs to measure a stature by)"),
    ]
    if len(info.get("takes", [])) > 1 or info.get("take"):
        others = [t for t in info["takes"] if t != info["take"]]
        lines.append(("take", f"{info['take']}" + (f" (also: {', '.join(others)}; choose with --take)" if others else "")))
    for name, g in info["groups"].items():
        lines.append(("group", f"{name}: {g['joints']} joints, {100.0 * g['tracked']:.1f} % tracked"))
    for w in info["warnings"]:
        lines.append(("warning", w))
    width = max(len(k) for k, _ in lines)
    return "\n".join(f"{k + ':':<{width + 1}} {v}" for k, v in lines)
