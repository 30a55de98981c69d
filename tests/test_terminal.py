"""Every command that draws progress or live lines, run on a real pseudo-terminal (the
path a pipe never takes), and Ctrl-C typed at it."""

from __future__ import annotations

import json
import shutil
import socket
import time
from pathlib import Path

import formats
from formats import rawtake
from tests.conftest import DATA
from tests.terminal import run_on_terminal


def batch_records(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "batch.jsonl").read_text().splitlines() if line.strip()]


def test_batch_draws_its_bar_and_rate_on_a_terminal(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for i in range(4):
        shutil.copy(DATA / "bvh" / "bvhio_example.bvh", src / f"{i}.bvh")
    code, text = run_on_terminal(["batch", src, "-o", tmp_path / "out", "--format", "bvh", "--jobs", "2"])
    assert code == 0, text
    assert "files  [" in text and "100%" in text and "files/s" in text
    assert "4 ok, 0 failed, 0 skipped" in text


def test_batch_with_the_older_to_format_spelling_runs_on_a_terminal(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(DATA / "bvh" / "bvhio_example.bvh", src / "a.bvh")
    code, text = run_on_terminal(["batch", src, "-o", tmp_path / "out", "--to", "usdc", "--jobs", "2"])
    assert code == 0 and "taken as --format usdc" in text and "1 ok, 0 failed" in text, text
    assert formats.read(tmp_path / "out" / "a.usdc").frames == formats.read(src / "a.bvh").frames


def test_ctrl_c_mid_batch_keeps_a_record_of_every_output_and_resume_finishes_it(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for i in range(40):
        shutil.copy(DATA / "bvh" / "pymo_AV_8Walk.bvh", src / f"f{i:02d}.bvh")
    out = tmp_path / "out"
    args = ["batch", src, "-o", out, "--format", "usdc", "--jobs", "2"]
    code, text = run_on_terminal(args, interrupt=lambda _: len(list(out.glob("*.usdc"))) >= 6)
    assert code == 130 and "interrupted" in text and "--resume finishes it" in text, text
    made = {p.name for p in out.glob("*.usdc")}
    assert 6 <= len(made) < 40, "interrupted mid-batch"
    last = {Path(r["target"]).name: r["status"] for r in batch_records(out)}
    assert made <= set(last), "every output that exists has a record"
    assert {last[n] for n in made} <= {"ok", "started"}
    assert not list(out.glob(".*.part*")), "no cut-off writes left"
    # a plain re-run keeps every output and says truly what --resume would do with it
    code, text = run_on_terminal(args)
    assert code == 2
    ok = [n for n in made if last[n] == "ok"]
    assert ok and all(f"{n}: the output exists; --resume keeps it" in text for n in ok), text
    code, text = run_on_terminal(args + ["--resume"])
    assert code == 0, text
    final = {Path(r["target"]).name: r["status"] for r in batch_records(out)}
    assert len(final) == 40 and set(final.values()) <= {"ok", "skipped"}
    assert all(formats.read(out / n).frames == 1064 for n in ("f00.usdc", "f39.usdc"))


def test_a_long_conversion_draws_a_writing_bar(tmp_path):
    code, text = run_on_terminal(["convert", DATA / "bvh" / "assimp_01_03.bvh", "-o", tmp_path / "t.anim"])
    assert code == 0, text
    assert "writing t.anim" in text and "100%" in text and "wrote" in text


def test_record_draws_live_lines_and_ctrl_c_keeps_the_take(tmp_path):
    take = tmp_path / "take"
    start = time.monotonic()
    code, text = run_on_terminal(["record", "-o", take, "--simulate", "--duration", "60"],
                                 interrupt=lambda o: o.count("Hz") > 12 and time.monotonic() - start > 3)
    assert code == 0, text
    for stream in ("glove-right", "glove-left", "kinect-body", "webcam"):
        assert stream in text
    assert "\x1b[" in text and "samples" in text, "live lines redrawn in place"
    t = rawtake.read_take(take)
    assert t.status == "interrupted" and all(len(s.payloads) > 10 for s in t.streams.values())


def test_live_draws_its_sender_line_and_ctrl_c_ends_everything_cleanly(tmp_path):
    """``mocap live`` on a terminal: the devices' lines and the sender's (latency, fingers,
    faces); Ctrl-C keeps the take, stops the face's process without a traceback, exits 0."""
    take = tmp_path / "take"
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink:
        sink.bind(("127.0.0.1", 0))
        port = sink.getsockname()[1]
        code, text = run_on_terminal(["live", "--simulate", "--vmc", f"127.0.0.1:{port}", "--record", take,
                                      "--duration", "60"], interrupt=lambda o: o.count("latency") > 3)
    assert code == 0, text
    assert "vmc" in text and "finger bundles" in text and "\x1b[" in text
    assert "Traceback" not in text and "KeyboardInterrupt" not in text
    t = rawtake.read_take(take)
    assert t.status == "interrupted" and all(len(s.payloads) > 10 for s in t.streams.values())


def percents(text: str, label: str) -> set[int]:
    import re

    return {int(p) for p in re.findall(rf"{label}\s+\[[#-]+\]\s+(\d+)%", text)}


def test_solve_draws_a_moving_bar_for_the_body_and_the_face(tmp_path):
    take = tmp_path / "cam"
    code, text = run_on_terminal(["record", "-o", take, "--simulate", "--webcam", "0", "--duration", "11"],
                                 timeout=180)
    assert code == 0, text
    code, text = run_on_terminal(["solve", take, "-o", tmp_path / "cam.bvh", "--body", "webcam"], timeout=400)
    assert code == 0, text
    for label in ("solving the body", "solving the face"):
        seen = percents(text, label)
        assert 100 in seen and any(0 < p < 100 for p in seen), (label, sorted(seen))
