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
