import numpy as np
import pytest

import formats
from formats import rotations as rot
from formats import skeletons
from tests.conftest import performer_take

FLAT_RIGHT_HAND = (  # thesis section 4.8.2, verbatim
    "time:4.59343\n"
    "hr{(0.00000000, 0.00000000, -0.70710690, 0.70710680);(-0.13360840, 0.39066280, -0.42435270, 0.80588850);"
    "(-0.57123850, 0.56331650, -0.12396470, 0.58394710);(0.01196110, 0.70700570, -0.01196110, 0.70700570);"
    "(-0.48917750, 0.51059310, 0.48917760, 0.51059320);(-0.70686930, 0.01832482, 0.70686930, 0.01832481);"
    "(0.00152866, 0.70710520, -0.00152866, 0.70710520);(-0.46338300, 0.53411270, 0.46338300, 0.53411280);"
    "(-0.70024610, 0.09826287, 0.70024610, 0.09826288);(0.00082776, 0.70710640, -0.00082776, 0.70710640);"
    "(-0.49941440, 0.50058510, 0.49941450, 0.50058510);(-0.70710650, 0.00082776, 0.70710650, 0.00082776);"
    "(0.08160488, 0.70238210, -0.08160488, 0.70238210);(-0.17296770, 0.68562540, 0.17296770, 0.68562540);"
    "(-0.40502400, 0.57961680, 0.40502400, 0.57961680);}\n"
)
BODY_START = "(-0.02991204, 0.94905940, -0.09112739, -0.30014610)"
FACE_START = ["(0.00531995, -0.02025503, 0.00000000)", "(0.00487498, 0.01646760, 0.00000000)"]


def unity_to_ours(x, y, z, w):
    return np.array([w, x, -y, -z])


def world_of(m, name, frame=0):
    return m.world()[0][frame, m.skeleton.index(name)]


def same(a, b, atol=1e-9):
    return abs(abs(np.dot(a, b)) / (np.linalg.norm(a) * np.linalg.norm(b)) - 1.0) < atol


def test_thesis_flat_hand_parses(tmp_path):
    p = tmp_path / "hand.anim"
    p.write_text(FLAT_RIGHT_HAND)
    m = formats.read(p)
    assert m.frames == 1 and m.times[0] == 4.59343
    hand = skeletons.anim_hand_order("Right")
    sk = m.skeleton
    assert np.all(m.confidence[0, sk.indices(hand)] == 1)
    assert np.all(m.confidence[0, sk.indices(skeletons.anim_body_order()[:10])] == 0)  # no body section
    assert same(world_of(m, "HandRight"), unity_to_ours(0.0, 0.0, -0.70710690, 0.70710680))
    assert same(world_of(m, "IndexPIPRight"), unity_to_ours(-0.48917750, 0.51059310, 0.48917760, 0.51059320))
    assert same(world_of(m, "LittleDIPRight"), unity_to_ours(-0.40502400, 0.57961680, 0.40502400, 0.57961680))
    out = tmp_path / "again.anim"
    formats.write(out, m)
    assert out.read_text() == FLAT_RIGHT_HAND  # byte for byte at the thesis's precision


def test_body_and_face_examples_wrapped_lines_and_any_separator(tmp_path):
    body = ";\n".join([BODY_START] * 28) + ";"
    face = ".".join(FACE_START * 33)  # '.' as the thesis table names the separator
    text = f"time:1.5\nroot:(0.01000000, 0.93000000, 2.10000000)\nf{{{face}}}\nb{{{body}}}\ntime:1.5333e0\nb{{{body}}}\n"
    p = tmp_path / "b.anim"
    p.write_text(text)
    m = formats.read(p)
    assert m.frames == 2 and np.isclose(m.times[1], 1.5333)
    assert same(world_of(m, "Head"), unity_to_ours(-0.02991204, 0.94905940, -0.09112739, -0.30014610))
    pos = m.world()[1][0, m.skeleton.index("SpineBase")]
    np.testing.assert_allclose(pos, [-0.01, 0.93, 2.10], atol=1e-12)  # x negated into our frame
    f0 = m.translations[0, m.skeleton.index("Face00")]
    np.testing.assert_allclose(f0, [-0.00531995, -0.02025503, 0.0])
    assert np.all(m.confidence[1, m.skeleton.indices(skeletons.face_names())] == 0)  # face missing in frame 2


def test_stars_and_zero_quaternions_are_missing_and_hold_the_pose(tmp_path):
    take = tmp_path / "t.anim"
    entries = ["(0.00000000, 0.00000000, 0.00000000, 1.00000000)"] * 15
    entries2 = list(entries)
    entries2[3] = "*"
    entries2[4] = "(0, 0, 0, 0)"
    take.write_text(
        "time:0.0\nhl{" + ";".join(entries) + ";}\n"
        "time:0.1\nhl{" + ";".join(entries2) + ";}\n"
        "time:0.2\nhl{*}\n"
    )
    m = formats.read(take)
    sk = m.skeleton
    order = skeletons.anim_hand_order("Left")
    assert m.confidence[1, sk.index(order[3])] == 0 and m.confidence[1, sk.index(order[4])] == 0
    assert m.confidence[1, sk.index(order[5])] == 1
    assert np.all(m.confidence[2, sk.indices(order)] == 0)
    np.testing.assert_allclose(m.rotations[2], m.rotations[1])  # held


def test_full_take_survives_anim_usd_anim_exactly(take, tmp_path):
    """Bit-exact through USD with its double-precision copies."""
    a1, usd_path, a2 = tmp_path / "a.anim", tmp_path / "t.usdc", tmp_path / "b.anim"
    formats.write(a1, take)
    formats.write(usd_path, formats.read(a1), precise=True)
    formats.write(a2, formats.read(usd_path))
    first, second = a1.read_text(), a2.read_text()
    assert "*" not in first and "hl{" in first and "f{" in first and "b{" in first and "root:" in first
    assert first == second


def test_full_take_through_bvh_within_a_hundredth_degree(take, tmp_path):
    a1 = tmp_path / "a.anim"
    formats.write(a1, take)
    source = formats.read(a1)
    formats.write(tmp_path / "t.bvh", source)
    bvh = formats.read(tmp_path / "t.bvh")
    formats.write(tmp_path / "b.anim", bvh)
    back = formats.read(tmp_path / "b.anim")
    expect = source.resample(bvh.fps)
    assert back.frames == expect.frames
    np.testing.assert_allclose(back.times, expect.times - expect.times[0], atol=1e-7)  # BVH starts at 0
    w_expect, p_expect = expect.world()
    w_back, p_back = back.world()
    err = np.degrees(rot.angle_between(w_expect, w_back))
    assert err.max() < 0.01
    face = back.skeleton.indices(skeletons.face_names())
    np.testing.assert_allclose(p_back[:, face], p_expect[:, face], atol=1e-6)


def test_rest_frame_makes_rotations_relative_to_the_t_pose(tmp_path):
    # a prototype file: frame 0 is the T-pose with the model's own joint frames
    rng = np.random.default_rng(1)
    frames_rest = rot.normalize(rng.normal(size=(28, 4)))
    turn = rot.from_euler([0.0, 30.0, 0.0], "XYZ", degrees=True)

    def body(qs):
        return "b{" + "".join("(%.8f, %.8f, %.8f, %.8f);" % (q[1], -q[2], -q[3], q[0]) for q in qs) + "}"

    p = tmp_path / "proto.anim"
    p.write_text(f"time:0.0\n{body(frames_rest)}\ntime:0.1\n{body(rot.mul(turn, frames_rest))}\n")
    m = formats.read(p, rest_frame=0)
    w = m.world()[0]
    assert np.allclose(np.degrees(rot.angle(w[0, m.skeleton.indices(skeletons.anim_body_order())])), 0, atol=1e-5)
    assert np.allclose(np.degrees(rot.angle(w[1, m.skeleton.indices(skeletons.anim_body_order())])), 30, atol=1e-5)


def test_non_performer_needs_retargeting(tmp_path):
    from tests.conftest import DATA

    m = formats.read(DATA / "bvh" / "bvhio_example.bvh")
    with pytest.raises(formats.FormatError, match="retarget"):
        formats.write(tmp_path / "x.anim", m)
    assert not (tmp_path / "x.anim").exists()


def test_untracked_joints_keep_their_rotation_so_the_pose_reads_back_where_it_was(tmp_path):
    """A joint with confidence 0 still has a rotation: written, a tracked hand under it
    reads back where it was (a '*' would leave it to the reader and move it)."""
    take = performer_take(frames=30, missing=True)
    assert (take.confidence[:, take.groups["body"]] == 0).any()
    formats.write(tmp_path / "t.anim", take)
    back = formats.read(tmp_path / "t.anim")
    _, before = take.world()
    _, after = back.world()
    assert np.max(np.linalg.norm(after - before, axis=-1)) < 1e-5


def test_a_limited_take_is_still_limited_after_anim(tmp_path):
    from mocap_cli import limits as lim
    from mocap_cli.steps import Limits

    limited = Limits()(performer_take(frames=40, missing=True))
    formats.write(tmp_path / "l.anim", limited)
    _, violations = lim.enforce(formats.read(tmp_path / "l.anim"))
    assert max((v["max_degrees"] for v in violations), default=0.0) < 0.01


def assert_same_reading(fast, exact):
    """``anim._regular`` and ``anim._scanned`` results hold the same numbers."""
    for a, b in zip(fast[:4], exact[:4]):
        np.testing.assert_array_equal(a, b)
    assert sorted(fast[4]) == sorted(exact[4])
    for name in fast[4]:
        for a, b in zip(fast[4][name], exact[4][name]):
            np.testing.assert_array_equal(a, b)


def test_whole_file_reader_agrees_with_the_exact_one_and_refuses_what_it_refuses(take, tmp_path):
    """The fast path (``_regular``) reads the writer's layout in whole-file passes; it must
    give what the exact, frame-by-frame reader gives, and hand every fault to it."""
    from formats import anim
    from formats.anim import _Reader, _regular, _scanned

    path = tmp_path / "a.anim"
    formats.write(path, take)
    data = path.read_bytes()
    fast = _regular(data)
    exact = _scanned(_Reader(data, path))
    assert fast is not None
    assert_same_reading(fast, exact)
    line3 = data.split(b"\n")[2]  # the first frame's hl{ section
    assert line3.startswith(b"hl{(")
    faults = {
        "a letter between entries": line3.replace(b");(", b");x(", 1),
        "an entry of five numbers": line3.replace(b"(", b"(0.5, ", 1),
        "an entry of three numbers": line3[:4] + line3[line3.index(b", ") + 2:],
    }
    lenient = data.replace(line3, line3.replace(b", ", b", , ", 1), 1)  # an empty field: the exact reader's call
    assert _regular(lenient) is None
    for why, bad in faults.items():
        broken = data.replace(line3, bad, 1)
        assert _regular(broken) is None, why
        bad_path = tmp_path / "b.anim"
        bad_path.write_bytes(broken)
        with pytest.raises(formats.FormatError) as e:
            anim.parse(bad_path)
        assert e.value.line == 3, (why, str(e.value))


def test_a_missing_entry_holds_its_local_pose_and_its_tracked_child_keeps_its_world(take, tmp_path):
    """``*`` for the left elbow in frame 5 (and from the start for the right one): the elbow
    holds its local rotation from frame 4 (the rest where it never was), while the wrist
    below it, still in the file, keeps the world rotation the file gives it."""
    from formats import skeletons

    path = tmp_path / "a.anim"
    formats.write(path, take)
    lines = path.read_text().split("\n")
    body = skeletons.anim_body_order()
    left, right = body.index("ElbowLeft"), body.index("ElbowRight")
    b_lines = [i for i, line in enumerate(lines) if line.startswith("b{")]

    def star(line, k):
        entries = line[2:-1].split(";")
        entries[k] = "*"
        return "b{" + ";".join(entries) + "}"

    lines[b_lines[5]] = star(lines[b_lines[5]], left)
    for i in b_lines:
        lines[i] = star(lines[i], right)
    path.write_text("\n".join(lines))
    full = tmp_path / "full.anim"
    formats.write(full, take)
    whole, holed = formats.read(full), formats.read(path)
    sk = holed.skeleton
    e, w, r = sk.index("ElbowLeft"), sk.index("WristLeft"), sk.index("ElbowRight")
    assert holed.confidence[5, e] == 0 and holed.confidence[4, e] > 0 and np.all(holed.confidence[:, r] == 0)
    np.testing.assert_allclose(holed.rotations[5, e], holed.rotations[4, e], atol=1e-12)  # held
    np.testing.assert_allclose(holed.rotations[:, r], np.broadcast_to(sk.rest[r], (holed.frames, 4)), atol=1e-12)
    hw, _ = holed.world()
    ww, _ = whole.world()
    np.testing.assert_allclose(np.abs(np.sum(hw[:, w] * ww[:, w], -1)), 1.0, atol=1e-9)  # the wrist, as in the file
    others = [j for j in range(len(sk)) if j not in (e, r)]
    np.testing.assert_allclose(np.abs(np.sum(hw[:, others] * ww[:, others], -1)), 1.0, atol=1e-9)


def test_sections_out_of_the_writer_s_order_read_the_same(take, tmp_path):
    """Each frame's hr{ before its hl{: the whole-file path must not read it (it takes the
    writer's order), and the exact reader puts every section where its name says."""
    from formats.anim import _regular

    path = tmp_path / "a.anim"
    formats.write(path, take)
    text = path.read_text()
    frames = text.split("time:")[1:]
    swapped = []
    for fr in frames:
        lines = fr.split("\n")
        hl = next(i for i, line in enumerate(lines) if line.startswith("hl{"))
        hr = next(i for i, line in enumerate(lines) if line.startswith("hr{"))
        lines[hl], lines[hr] = lines[hr], lines[hl]
        swapped.append("\n".join(lines))
    (tmp_path / "b.anim").write_text("time:" + "time:".join(swapped))
    assert _regular((tmp_path / "b.anim").read_bytes()) is None
    a, b = formats.read(path), formats.read(tmp_path / "b.anim")
    np.testing.assert_array_equal(a.rotations, b.rotations)
