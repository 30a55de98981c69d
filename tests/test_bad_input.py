"""Malformed files: one clear line, exit code 2, no traceback, no output; readers never crash."""

import random
import re
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import formats
from tests.conftest import DATA

GOOD_BVH = (DATA / "bvh" / "bvhio_example.bvh").read_text()
ANIM_ENTRY = "(0.00000000, 0.00000000, 0.00000000, 1.00000000);"
GOOD_ANIM = "time:0.5\nhl{" + ANIM_ENTRY * 15 + "}\n"


def bvh_with(old, new, count=1):
    assert old in GOOD_BVH
    return GOOD_BVH.replace(old, new, count)


def motion_lines():
    head, data = GOOD_BVH.split("Frame Time: 0.033333\n")
    return head + "Frame Time: 0.033333\n", data.splitlines()


HEAD, ROWS = motion_lines()

CASES = {
    "empty.bvh": (b"", "empty"),
    "garbage.bvh": (bytes(range(256)) * 8, "binary"),
    "truncated.bvh": (GOOD_BVH[: GOOD_BVH.index("JOINT LeftUpLeg")].encode(), "MOTION"),
    "no_motion.bvh": (GOOD_BVH[: GOOD_BVH.index("MOTION")].encode(), "MOTION"),
    "letters.bvh": ((HEAD + ROWS[0].replace("0.00", "abc", 1) + "\n" + ROWS[1] + "\n").encode(), "expected a number"),
    "few.bvh": ((HEAD + ROWS[0].rsplit(" ", 3)[0] + "\n" + ROWS[1] + "\n").encode(), "too few"),
    "many.bvh": ((HEAD + ROWS[0] + " 1.0 2.0\n" + ROWS[1] + "\n").encode(), "too many"),
    "braces.bvh": (bvh_with("End Site\n\t\t\t\t{", "End Site\n\t\t\t\t{\n{").encode(), "expected 'OFFSET'"),
    "unbalanced.bvh": (bvh_with("\t}\n}\nMOTION", "\t}\nMOTION").encode(), "unbalanced"),
    "channel.bvh": (bvh_with("Zrotation Xrotation Yrotation", "Zrotation Xrotation Wrotation").encode(), "channel"),
    "typo.bvh": (bvh_with("OFFSET", "OFSET").encode(), "found 'OFSET'"),
    "nan.bvh": ((HEAD + ROWS[0].replace("0.00", "nan", 1) + "\n").encode(), "finite"),
    "huge_count.bvh": ((HEAD.replace("Frames:    2", "Frames: 1000000000000")).encode(), "found none"),
    "section14.anim": (("time:0.5\nhl{" + ANIM_ENTRY * 14 + "}\n").encode(), "expected 15 entries"),
    "empty.anim": (b"  \n", "empty"),
    "letters.anim": (GOOD_ANIM.replace("1.00000000", "x.0", 1).encode(), "expected a number"),
    "open.anim": (GOOD_ANIM.replace("}", "").encode(), "unbalanced"),
    "times.anim": ((GOOD_ANIM + GOOD_ANIM).encode(), "expected a time after"),
    "garbage.usda": (b"#usda 1.0\n(\n  bogus = [\n", "USD"),
    "binary.usdc": (bytes(range(256)) * 4, "USD"),
}


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "mocap_cli.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd)


@pytest.mark.parametrize("name", sorted(CASES))
def test_malformed_file_gives_one_error_line(name, tmp_path):
    data, expected = CASES[name]
    src = tmp_path / name
    src.write_bytes(data)
    out = tmp_path / ("out.bvh" if not name.endswith(".bvh") else "out.usda")
    r = run_cli("convert", src, out)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert re.match(rf"error: {re.escape(str(src))}(:\d+)?: ", lines[0]), lines[0]
    assert expected.lower() in lines[0].lower(), lines[0]
    if name.endswith((".bvh", ".anim")) and name not in ("empty.bvh", "garbage.bvh", "empty.anim"):
        assert re.match(rf"error: {re.escape(str(src))}:\d+: ", lines[0]), "a text error names its line"
    assert not out.exists()
    assert src.read_bytes() == data  # the input is never changed
    assert [p.name for p in tmp_path.iterdir()] == [name]  # no temporary files left either
    r = run_cli("info", src)
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_debug_shows_the_traceback(tmp_path):
    src = tmp_path / "typo.bvh"
    src.write_bytes(CASES["typo.bvh"][0])
    r = run_cli("--debug", "info", src)
    assert r.returncode == 2 and "Traceback" in r.stderr


MUTATION_SOURCES = {
    "bvh": (DATA / "bvh" / "usdbvhanim_test_bvh.bvh").read_bytes(),
    "anim": GOOD_ANIM.encode() + b"time:0.6\nroot:(0.1, 0.9, 2.0)\nf{" + b"(0.01, 0.02, 0.0);" * 66 + b"}\n",
}


def mutate(data: bytes, seed: int, edits: int) -> bytes:
    rnd = random.Random(seed)
    b = bytearray(data)
    alphabet = b"0123456789.-+eE{}()*;:, \n\tabcXYZ"
    for _ in range(edits):
        op = rnd.randrange(5)
        i = rnd.randrange(len(b) + 1)
        if op == 0 and b:
            del b[i % len(b)]
        elif op == 1:
            b.insert(i, rnd.choice(alphabet))
        elif op == 2 and b:
            b[i % len(b)] = rnd.choice(alphabet)
        elif op == 3:
            b = b[:i]
        else:  # repeat a slice: duplicated lines, sections and braces
            j = rnd.randrange(len(b) + 1)
            lo, hi = sorted((i, j))
            b[hi:hi] = b[lo:hi][:200]
    return bytes(b)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(sorted(MUTATION_SOURCES)), seed=st.integers(0, 2**32), edits=st.integers(1, 6))
def test_mutated_real_files_raise_format_error_or_read(tmp_path, kind, seed, edits):
    data = mutate(MUTATION_SOURCES[kind], seed, edits)
    path = tmp_path / f"m.{kind}"
    path.write_bytes(data)
    tracemalloc.start()
    try:
        motion = formats.read(path)
    except formats.FormatError as e:
        assert str(e).startswith(f"{path}") and "\n" not in str(e)  # one line naming the file
    else:  # what it read is a whole motion: consistent shapes, finite unit rotations, rising times
        F, J = motion.frames, len(motion.skeleton)
        assert motion.rotations.shape == (F, J, 4) and motion.translations.shape == (F, J, 3)
        assert np.isfinite(motion.rotations).all() and np.isfinite(motion.translations).all()
        np.testing.assert_allclose(np.linalg.norm(motion.rotations, axis=-1), 1.0, atol=1e-6)
        assert np.all(np.diff(motion.times) > 0)
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    # bounded by what the data holds (an .anim frame always expands to the full performer)
    frames = max(1, data.count(b"time:"), data.count(b"\n"))
    assert peak < 2_000_000 + 200_000 * frames


def test_declared_frame_count_is_never_allocated(tmp_path):
    head = HEAD.replace("Frames:    2", "Frames: 1000000000000")
    p = tmp_path / "big.bvh"
    p.write_text(head + ROWS[0] + "\n")
    tracemalloc.start()
    m = formats.read(p)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert m.frames == 1 and peak < 5_000_000
    assert any("1000000000000" in w for w in m.meta["warnings"])


def test_usd_mutations_raise_format_error_or_read(tmp_path):
    m = formats.read(DATA / "bvh" / "usdbvhanim_test_bvh.bvh")
    formats.write(tmp_path / "a.usda", m)
    text = (tmp_path / "a.usda").read_bytes()
    refused = read = 0
    for seed in range(80):
        p = tmp_path / f"m{seed}.usda"
        p.write_bytes(mutate(text, seed, 1 + seed % 3))
        try:
            back = formats.read(p)
        except formats.FormatError as e:
            refused += 1
            assert str(e).startswith(str(p)) and "\n" not in str(e), str(e)  # one line, naming the file
        else:
            read += 1
            assert np.isfinite(back.rotations).all() and np.isfinite(back.translations).all()
            assert back.frames < 2 or np.all(np.diff(back.times) > 0)
    assert refused >= 20 and read >= 3, (refused, read)  # the mutations reach both outcomes


def test_unknown_extension(tmp_path):
    src = Path(tmp_path / "a.xyz")
    src.write_text("hello")
    r = run_cli("info", src)
    assert r.returncode == 2 and "cannot tell the format" in r.stderr


def test_a_file_cut_off_mid_frame_reads_up_to_the_last_whole_frame(tmp_path):
    """A crashed exporter: the last line stops mid-number. Read every whole frame, warn."""
    cut = tmp_path / "cut.bvh"
    cut.write_text(HEAD + ROWS[0] + "\n" + ROWS[1][: len(ROWS[1]) // 2])
    motion = formats.read(cut)
    assert motion.frames == 1
    assert any("cut off" in w and "cut.bvh:" in w for w in motion.meta["warnings"])
    whole = tmp_path / "whole.bvh"
    whole.write_text(HEAD.replace("Frames:    2", "Frames: 1") + ROWS[0] + "\n")
    np.testing.assert_array_equal(motion.rotations, formats.read(whole).rotations)
    r = run_cli("convert", cut, tmp_path / "out.usda")
    assert r.returncode == 0 and "warning:" in r.stderr and "cut off" in r.stderr


def test_an_anim_cut_off_mid_frame_reads_up_to_the_last_whole_frame(tmp_path):
    from tests.conftest import performer_take

    whole = tmp_path / "whole.anim"
    formats.write(whole, performer_take(frames=6, missing=False))
    text = whole.read_text()
    lines = text.splitlines(keepends=True)
    last = max(i for i, line in enumerate(lines) if line.startswith("time:"))
    for cut_at in (len(text) - 40, len(text) - 2000, sum(map(len, lines[:last])) + 8):
        cut = tmp_path / "cut.anim"
        cut.write_text(text[:cut_at])
        motion = formats.read(cut)
        assert motion.frames == 5 and any("cut off" in w for w in motion.meta["warnings"])
        np.testing.assert_array_equal(motion.rotations, formats.read(whole).rotations[:5])


def test_the_whole_file_anim_reader_agrees_with_the_exact_one_on_mutated_files(take, tmp_path):
    """On 600 mutations of a file as the writer writes it, ``.anim``'s fast path either
    declines (the exact reader then decides) or reads exactly what the exact,
    frame-by-frame reader reads."""
    from formats.anim import _Reader, _regular, _scanned
    from tests.test_anim import assert_same_reading

    formats.write(tmp_path / "t.anim", take.slice(0, take.times[4]))
    source = (tmp_path / "t.anim").read_bytes()
    assert _regular(source) is not None
    accepted = 0
    for seed in range(600):
        data = mutate(source, seed, 1 + seed % 3)
        fast = _regular(data)
        if fast is None:
            continue
        accepted += 1
        exact = _scanned(_Reader(data, "m.anim"))  # must not raise: the fast path took it as whole
        assert_same_reading(fast, exact)
    assert accepted > 30  # the edits that keep a file whole (a digit for a digit) take the fast path
