"""Files made to hurt (tests/hostile.py) through info, convert, solve and batch, each in a
child process limited in memory and CPU time: one error line naming the file, exit 2,
no planted secret in any output, peak memory within 2x the file's size + 200 MB."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import formats
from formats import rawtake
from tests import hostile
from tests.conftest import DATA

MB = 1 << 20


def run(args, base: Path, timeout: float = 240):
    """mocap ``args`` in a limited child (``hostile.RUNNER``); (result, peak resident bytes)."""
    peak = base / "peak.txt"
    env = {**os.environ, "MOCAP_PEAK_FILE": str(peak), hostile.SECRET_ENV: hostile.SECRET.decode()}
    r = subprocess.run([sys.executable, "-c", hostile.RUNNER, *map(str, args)], capture_output=True, text=True,
                       env=env, timeout=timeout)
    return r, int(peak.read_text()) * 1024 if peak.exists() else 0


def case_size(base: Path) -> int:
    """Bytes of every file the case holds (the hostile file and what lies beside it)."""
    return sum(f.stat().st_size for f in (base / "case").rglob("*") if f.is_file() and not f.is_symlink())


def assert_no_secret(base: Path, *texts: str) -> None:
    for t in texts:
        assert hostile.SECRET.decode()[:20] not in t
    for f in base.rglob("*"):
        if f.is_file() and not f.is_symlink() and f.name != "secret.txt" and f.parent != base:
            assert hostile.SECRET[:20] not in f.read_bytes(), f


def single_runs():
    return [(name, cmd) for name, (_, _, cmds) in hostile.CASES.items() for cmd in cmds if cmd != "batch"]


@pytest.mark.parametrize("name,cmd", single_runs(), ids=lambda v: v)
def test_hostile_file_is_one_error_line(name, cmd, tmp_path):
    src = hostile.build(name, tmp_path)
    expected = hostile.CASES[name][1]
    out = tmp_path / "out" / "result.usda"
    out.parent.mkdir()
    args = [cmd, src] + (["-o", out] if cmd in ("convert", "solve") else [])
    r, peak = run(args, tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr[-2000:]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert re.match(rf"error: {re.escape(str(src))}", lines[0]), lines[0]
    assert expected in lines[0], lines[0]
    assert not any(out.parent.iterdir()), "nothing is written"
    assert_no_secret(tmp_path, r.stdout, r.stderr)
    assert peak <= 2 * case_size(tmp_path) + 200 * MB, f"peak {peak / MB:.0f} MB for {case_size(tmp_path) / MB:.1f} MB"


@pytest.mark.parametrize("name", [n for n, (_, _, cmds) in hostile.CASES.items() if "batch" in cmds])
def test_hostile_file_in_a_batch_is_one_failed_record(name, tmp_path):
    src = hostile.build(name, tmp_path)
    out = tmp_path / "out"
    r, peak = run(["batch", tmp_path / "case", "-o", out, "--format", "usda", "--jobs", "1"], tmp_path)
    assert r.returncode == 2, r.stderr[-2000:]
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and str(src) in errors[0] and hostile.CASES[name][1] in errors[0], r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    records = [json.loads(ln) for ln in (out / "batch.jsonl").read_text().splitlines()]
    assert [(rec["source"], rec["status"]) for rec in records] == [(str(src.resolve()), s) for s in ("started", "failed")]
    assert sorted(p.name for p in out.rglob("*") if p.is_file()) == ["batch.jsonl"]
    assert_no_secret(tmp_path, r.stdout, r.stderr)
    assert peak <= 2 * case_size(tmp_path) + 200 * MB


def test_a_file_trusted_with_allow_outside_reads_what_it_names(tmp_path):
    src = hostile.build("gltf-traversal", tmp_path)
    r, _ = run(["convert", src, "-o", tmp_path / "t.bvh", "--allow-outside"], tmp_path)
    assert r.returncode == 0, r.stderr
    hips = formats.read(tmp_path / "t.bvh").translations[:, 0] / 1.0
    planted = np.frombuffer(hostile.SECRET[:24], np.float32).reshape(2, 3)
    assert np.allclose(hips, planted, rtol=1e-5, atol=1e-6), "the bytes outside were read as the hips' translations"
    (tmp_path / "usd").mkdir()
    usd = hostile.build("usd-sublayer", tmp_path / "usd")
    r, _ = run(["info", usd, "--json", "--allow-outside"], tmp_path / "usd")
    assert r.returncode == 0 and json.loads(r.stdout)["joints"] == 2, r.stderr


def test_files_that_name_files_inside_their_folder_read(tmp_path):
    """The same structures kept inside the folder: a glTF buffer beside it (a percent-encoded
    name, a subfolder), a USD sublayer and a referenced layer beside it, a take stream."""
    case = tmp_path / "case"
    (case / "sub dir").mkdir(parents=True)
    (case / "sub dir" / "buf.bin").write_bytes(np.array([0, 0, 0, 0.1, 0.2, 0.3], np.float32).tobytes())
    (case / "a.gltf").write_text(json.dumps(hostile._gltf([{"byteLength": 24, "uri": "sub%20dir/buf.bin"}])))
    m = formats.read(case / "a.gltf")
    assert np.allclose(m.translations[-1, 0], [0.1, 0.2, 0.3])
    (case / "skeleton.usda").write_text("#usda 1.0\n" + hostile._usda_skeleton())
    (case / "sub.usda").write_text("#usda 1.0\n(\n    subLayers = [@./skeleton.usda@]\n)\n")
    (case / "ref.usda").write_text('#usda 1.0\ndef "Root" (references = @sub dir/../skeleton.usda@</Root>) {}\n')
    for name in ("sub.usda", "ref.usda"):
        assert formats.read(case / name).skeleton.names == ("Hips", "Spine")
    take = case / "take"
    take.mkdir()
    (take / "glove-right.stream").write_bytes(hostile.stream_bytes(20, 64))
    (take / "take.json").write_text(json.dumps({"status": "complete", "streams": {"glove-right": {}}}))
    assert len(rawtake.read_take(take).streams["glove-right"].payloads) == 20


def test_an_fbx_mesh_bomb_costs_nothing_when_its_mesh_is_not_needed(tmp_path):
    case = tmp_path / "case"
    case.mkdir()
    src = hostile.fbx_zlib_bomb("geometry")(case, None)
    r, peak = run(["info", src, "--json"], tmp_path)
    assert r.returncode == 0 and json.loads(r.stdout)["joints"] == 1, r.stderr
    assert peak <= 2 * src.stat().st_size + 200 * MB, "the 256 MiB mesh array is never inflated"


def test_a_stream_with_a_flipped_length_bit_reads_every_other_record(tmp_path):
    """One bit flipped in one record's length of a 40 MB stream: the reader resyncs in one
    forward pass (the old one rescanned quadratically: minutes, past the child's CPU limit)."""
    take = tmp_path / "take"
    take.mkdir()
    (take / "glove-right.stream").write_bytes(hostile.stream_bytes(4000, 10_000, flip=1000))
    (take / "take.json").write_text(json.dumps({"status": "complete", "streams": {"glove-right": {}}}))
    r, _ = run(["info", take, "--json"], tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr
    stats = json.loads(r.stdout)["streams"]["glove-right"]
    assert stats["samples"] == 3999 and stats["errors"] == 1 and "byte" in stats["problem"]
    s = rawtake.read_stream(take / "glove-right.stream")
    assert list(s.sequence[998:1001]) == [998, 999, 1001] and s.skipped_records == 1


def test_batch_walks_a_symlink_loop_once(tmp_path):
    src = tmp_path / "src"
    (src / "a").mkdir(parents=True)
    (src / "a" / "walk.bvh").write_bytes((DATA / "bvh" / "bvhio_example.bvh").read_bytes())
    os.symlink("..", src / "a" / "up")  # a/up -> src: a loop for a walk that follows links blindly
    for k, sources in enumerate(([src], [f"{src}/**/*.bvh"])):
        out = tmp_path / f"out{k}"
        r, _ = run(["batch", *sources, "-o", out, "--format", "bvh", "--jobs", "1"], tmp_path, timeout=60)
        assert r.returncode == 0, r.stderr
        assert [p.relative_to(out).as_posix() for p in sorted(out.rglob("*.bvh"))] == ["a/walk.bvh"]


def test_batch_never_appends_through_a_symlinked_record_file(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    out = tmp_path / "out"
    out.mkdir()
    os.symlink(victim, out / "batch.jsonl")
    r, _ = run(["batch", DATA / "bvh" / "bvhio_example.bvh", "-o", out, "--format", "bvh"], tmp_path)
    assert r.returncode == 2 and "symlink" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert victim.read_text() == "precious\n" and not (out / "bvhio_example.bvh").exists()


def test_control_characters_in_names_reach_the_terminal_escaped(tmp_path):
    bvh = (DATA / "bvh" / "bvhio_example.bvh").read_text()
    root = re.search(r"ROOT (\S+)", bvh).group(1)
    src = tmp_path / "esc.bvh"
    src.write_text(bvh.replace(f"ROOT {root}", "ROOT \x1b]0;owned\x07\u202eHips", 1))
    r, _ = run(["info", src], tmp_path)
    assert r.returncode == 0 and "\x1b" not in r.stdout and "\u202e" not in r.stdout
    assert "\\x1b]0;owned\\x07\\u202eHips" in r.stdout
    r, _ = run(["info", src, "--json"], tmp_path)
    assert json.loads(r.stdout)["roots"] == ["\x1b]0;owned\x07\u202eHips"], "JSON keeps the name exactly"


@pytest.mark.parametrize("ext", [".anim", ".bvh", ".usda", ".usdc", ".fbx", ".glb", ".gltf"])
def test_every_writer_syncs_the_file_before_the_rename_and_the_folder_after(ext, tmp_path, monkeypatch, take):
    from formats import atomic

    events = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        st = os.fstat(fd)
        events.append(("fsync", "dir" if os.path.isdir(f"/proc/self/fd/{fd}") else "file", st.st_ino))
        return real_fsync(fd)

    def replace(a, b):
        events.append(("replace", os.stat(a).st_ino))
        return real_replace(a, b)

    monkeypatch.setattr(atomic.os, "fsync", fsync)
    monkeypatch.setattr(atomic.os, "replace", replace)
    formats.write(tmp_path / f"t{ext}", take)
    at = [e[0] for e in events].index("replace")
    renamed = events[at][1]
    assert ("fsync", "file", renamed) in events[:at], events
    assert ("fsync", "dir") in [e[:2] for e in events[at + 1:]], events
    assert os.stat(tmp_path / f"t{ext}").st_ino == renamed
