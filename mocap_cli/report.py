"""Before/after reports of processing: jitter and the largest change, per group."""

from __future__ import annotations

import numpy as np

from formats import rotations as rot
from mocap_cli.filters import jitter


def change_report(before, after) -> dict:
    """Per group: world-position jitter (RMS second difference, mm/frame^2)
    before and after, and the largest change made (mm of world position,
    degrees of local rotation)."""
    _, p0 = before.world()
    _, p1 = after.world()
    turned = np.degrees(rot.angle_between(before.rotations, after.rotations))
    moved = np.linalg.norm(p1 - p0, axis=-1) * 1000.0
    out = {}
    for name, idx in before.groups.items():
        if not len(idx):
            continue
        out[name] = {
            "joints": int(len(idx)),
            "jitter_before_mm": jitter(p0[:, idx] * 1000.0),
            "jitter_after_mm": jitter(p1[:, idx] * 1000.0),
            "max_move_mm": float(moved[:, idx].max()) if moved.size else 0.0,
            "max_turn_deg": float(turned[:, idx].max()) if turned.size else 0.0,
        }
    return out


def render_change(report: dict) -> str:
    """A table of ``change_report``."""
    rows = [f"{'group':12s} {'joints':>6s} {'jitter before':>14s} {'after':>10s} {'max move':>10s} {'max turn':>9s}"]
    for name, r in report.items():
        rows.append(f"{name:12s} {r['joints']:6d} {r['jitter_before_mm']:11.3f} mm {r['jitter_after_mm']:7.3f} mm "
                    f"{r['max_move_mm']:7.1f} mm {r['max_turn_deg']:7.2f}°")
    rows.append("jitter: RMS of the second difference of world positions, per frame^2")
    return "\n".join(rows)


LIMBS = (("spine", "SpineBase", "SpineShoulder"), ("neck and head", "SpineShoulder", "Head"),
         *((f"{limb} {side.lower()}", f"{a}{side}", f"{b}{side}") for side in ("Left", "Right")
           for limb, a, b in (("clavicle", "Clavicle", "Shoulder"), ("upper arm", "Shoulder", "Elbow"),
                              ("forearm", "Elbow", "Wrist"), ("thigh", "Hip", "Knee"), ("shin", "Knee", "Ankle"),
                              ("foot", "Ankle", "Foot"))))
END_EFFECTORS = ("WristLeft", "WristRight", "AnkleLeft", "AnkleRight", "Head")


def retarget_report(source, out) -> dict:
    """How ``out`` (``retarget``'s result, its ``meta["retarget"]`` naming each mapped target
    joint's source and role) follows ``source``: per limb both rigs have, the angle between
    its world directions (median and largest over frames, degrees); each end effector's
    distance from where the source puts it after both are measured from the pelvis in leg
    lengths (``retarget.leg_length``: hip to knee to ankle; median, p95, as a share of the leg); how far standing feet slide in each
    (``feet.measure`` on the source's contacts, cm/s)."""
    info = out.meta["retarget"]
    roles = info["roles"]
    src = {role: source.skeleton.index(info["pairs"][name]) for name, role in roles.items()}
    tgt = {role: out.skeleton.index(name) for name, role in roles.items()}
    _, p0 = source.world()
    _, p1 = out.world()
    limbs = {}
    for label, a, b in LIMBS:
        if a in src and b in src:
            d0, d1 = p0[:, src[b]] - p0[:, src[a]], p1[:, tgt[b]] - p1[:, tgt[a]]
            cos = np.sum(d0 * d1, -1) / np.maximum(np.linalg.norm(d0, axis=-1) * np.linalg.norm(d1, axis=-1), 1e-12)
            angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
            limbs[label] = {"median_deg": float(np.median(angle)), "max_deg": float(angle.max())}
    from mocap_cli.retarget import leg_length

    effectors = {}
    legs = tuple(leg_length(m.skeleton, {j: r for r, j in at.items()}) or 0.0 for m, at in ((source, src), (out, tgt)))
    if "SpineBase" in src and min(legs) > 0:
        for role in END_EFFECTORS:
            if role in src:
                e0 = (p0[:, src[role]] - p0[:, src["SpineBase"]]) / legs[0]
                e1 = (p1[:, tgt[role]] - p1[:, tgt["SpineBase"]]) / legs[1]
                err = np.linalg.norm(e1 - e0, axis=-1)
                effectors[role] = {"median": float(np.median(err)), "p95": float(np.percentile(err, 95))}
    out_report = {"limbs": limbs, "end_effectors": effectors, "leg_lengths_m": [float(x) for x in legs]}
    slide = _slides(source, out)
    if slide:
        out_report["feet"] = slide
    return out_report


def _slides(source, out) -> dict | None:
    """Standing feet's slide in the source and in ``out`` on the source's contacts; None
    when either has no legs ``feet`` finds or the take is too short."""
    from mocap_cli import feet
    from mocap_cli.errors import InputError

    if source.frames < 3:
        return None
    try:
        legs0, legs1 = feet.legs(source), feet.legs(out)
    except InputError:
        return None
    pos0, pos1 = feet.feet_positions(source, legs0), feet.feet_positions(out, legs1)
    found = feet.find_contacts(pos0, source.times, legs0)
    return {"before": feet.measure(pos0, source.times, legs0, found),
            "after": feet.measure(pos1, out.times, legs1, found)}


def render_retarget(report: dict) -> str:
    """Lines of ``retarget_report``."""
    rows = [f"{'limb':16s} {'median':>8s} {'largest':>8s}  (direction against the source)"]
    rows += [f"{name:16s} {r['median_deg']:7.2f}° {r['max_deg']:7.2f}°" for name, r in report["limbs"].items()]
    if report["end_effectors"]:
        rows.append(f"{'end effector':16s} {'median':>8s} {'p95':>8s}  (from the pelvis, in leg lengths: "
                    f"{report['leg_lengths_m'][0]:.3f} m source, {report['leg_lengths_m'][1]:.3f} m target)")
        rows += [f"{name:16s} {r['median']:8.3f} {r['p95']:8.3f}" for name, r in report["end_effectors"].items()]
    if "feet" in report:
        b, a = report["feet"]["before"], report["feet"]["after"]
        rows.append(f"standing feet slide {b['slide_cm_s']:.2f} cm/s in the source, {a['slide_cm_s']:.2f} cm/s after "
                    f"({100 * b['sliding_share']:.0f} % and {100 * a['sliding_share']:.0f} % of contact frames "
                    "more than 2.5 cm from where they landed)")
    return "\n".join(rows)
