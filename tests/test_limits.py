import json

import numpy as np
import pytest

from mocap_cli import limits as lim
from formats import rotations as rot
from formats import skeletons


def pose(changes, frames=4):
    sk = skeletons.performer()
    m = skeletons.rest_motion(sk, frames)
    r = m.rotations.copy()
    for name, axis, deg in changes:
        r[1:, sk.index(name)] = rot.exp(np.array(axis, float) / np.linalg.norm(axis) * np.radians(deg))
    return m.replace(rotations=r)


IMPOSSIBLE = [
    ("KneeLeft", [1, 0, 0], -35),  # knee bent forward
    ("ElbowRight", [0, 1, 0], -40),  # right elbow hyperextended 40 degrees
    ("Head", [0, 1, 0], 170),  # head turned 170 degrees
    ("IndexPIPLeft", [0, 0, -1], -60),  # fingers bent backwards
    ("MiddleMCPRight", [0, 0, 1], -70),
    ("ThumbIPLeft", [0, 1, 0], 50),
]


def within(motion, table=None):
    limits = lim.build(motion.skeleton, table or lim.load_table())
    worst = 0.0
    for j, limit in limits.items():
        excess, _ = lim.measure(rot.mul(rot.conjugate(motion.skeleton.rest[j]), motion.rotations[:, j]), limit)
        worst = max(worst, float(np.degrees(excess.max())))
    return worst


def test_every_performer_body_and_finger_joint_has_a_sourced_limit():
    table = lim.load_table()
    sk = skeletons.performer()
    limits = lim.build(sk, table)
    entries = lim._expand(table["joints"])
    groups = skeletons.performer_groups(sk)
    for j in np.concatenate([groups["body"], groups["hand_left"], groups["hand_right"]]):
        name = sk.names[j]
        assert name in entries, name
        assert entries[name]["source"], name
        assert entries[name]["type"] == "free" or j in limits


def test_impossible_poses_end_within_limits_and_twice_changes_nothing():
    m = pose(IMPOSSIBLE)
    assert within(m) > 30
    out, violations = lim.enforce(m)
    assert {v["joint"] for v in violations} == {n for n, _, _ in IMPOSSIBLE}
    by = {v["joint"]: v["max_degrees"] for v in violations}
    assert by["ElbowRight"] == pytest.approx(40.0, abs=1e-6)
    assert by["Head"] == pytest.approx(130.0, abs=1e-6)  # twist limit 40 at the head joint
    assert within(out) <= lim.TOLERANCE_DEG
    again, v2 = lim.enforce(out)
    assert v2 == [] and np.array_equal(again.rotations, out.rotations)


def test_a_take_inside_is_returned_unchanged_bit_for_bit():
    m = pose([("ElbowLeft", [0, -1, 0], 90), ("KneeRight", [1, 0, 0], 60), ("ShoulderLeft", [0, 0, 1], 40),
              ("HipLeft", [-1, 0, 0], 70), ("IndexMCPLeft", [0, 0, -1], 45), ("Neck", [0, 1, 0], 30)])
    out, violations = lim.enforce(m)
    assert violations == []
    assert np.array_equal(out.rotations, m.rotations)


def test_nearest_allowed_rotation_for_a_cone():
    # the wrist bent 120 degrees toward the palm (limit 80): clamped onto the cone, same direction
    m = pose([("WristLeft", [0, 0, -1], 120)])
    out, _ = lim.enforce(m)
    assert np.degrees(rot.angle(out.rotations[1, m.skeleton.index("WristLeft")])) == pytest.approx(80.0)


def test_user_table_overrides_a_joint(tmp_path):
    table = tmp_path / "t.json"
    table.write_text(json.dumps({"joints": {"Knee{S}": {"type": "hinge", "bone": "Ankle{S}", "flexion_dir": [0, 0, -1],
                                                       "range": [-10, 100], "twist": [0, 0], "source": "mine"}}}))
    m = pose([("KneeLeft", [1, 0, 0], -8), ("KneeRight", [1, 0, 0], 120)])
    out, violations = lim.enforce(m, lim.load_table(table))
    assert [v["joint"] for v in violations] == ["KneeRight"]
    assert np.degrees(rot.angle(out.rotations[1, m.skeleton.index("KneeRight")])) == pytest.approx(100.0)
    bad = tmp_path / "bad.json"
    bad.write_text("{oops")
    with pytest.raises(ValueError, match="bad.json:1"):
        lim.load_table(bad)


def test_align_anatomy_moves_no_joint_and_makes_hinges_hinges():
    # an elbow bent about the wrong axis of the upper arm (a twist convention mismatch)
    m = pose([("ElbowLeft", [0, -1, -1], 70)])  # bends forward and up: 45 degrees off the elbow's hinge
    _, before = lim.enforce(m)
    assert any(v["joint"] == "ElbowLeft" for v in before)
    aligned = lim.align_anatomy(m)
    np.testing.assert_allclose(aligned.world()[1], m.world()[1], atol=1e-12)
    _, after = lim.enforce(aligned)
    assert not any(v["joint"] == "ElbowLeft" for v in after)
