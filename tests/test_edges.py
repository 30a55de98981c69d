"""Bad values and unsafe writes through the real command line: exit 2, exactly one
``error:`` line, no traceback, no output file, nothing of the user's changed."""

import contextlib
import os
import stat
import subprocess
import sys
import uuid

import numpy as np
import pytest

import formats
from tests.conftest import DATA, performer_take

WALK = DATA / "bvh" / "bvhtoolbox_walk01.bvh"


def mocap(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "mocap_cli.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd)


def refused(r, *words):
    """Exit 2, one line on stderr that starts with ``error:`` and says ``words``."""
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert "Traceback" not in r.stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def take(tmp_path_factory):
    path = tmp_path_factory.mktemp("edges") / "take.usdc"
    formats.write(path, performer_take(frames=90, missing=False))
    return path


@pytest.mark.parametrize("args,words", [
    (["--method", "holt", "--smoothing", "5"], ["--smoothing", "<= 1", "5"]),
    (["--method", "holt", "--correction", "-0.5"], ["--correction"]),
    (["--method", "one-euro", "--min-cutoff", "-1"], ["--min-cutoff", "> 0"]),
    (["--method", "one-euro", "--d-cutoff", "0"], ["--d-cutoff"]),
    (["--method", "one-euro", "--beta", "nan"], ["--beta"]),
    (["--method", "savgol", "--window", "10"], ["--window", "odd"]),
    (["--method", "savgol", "--window", "5", "--order", "5"], ["--order", "below the window"]),
    (["--method", "butterworth", "--cutoff", "50"], ["--cutoff", "half the frame rate"]),
    (["--method", "butterworth", "--cutoff", "fast"], ["--cutoff", "auto"]),
    (["--method", "butterworth", "--order", "0"], ["--order"]),
    (["--method", "butterworth", "--groups", "bodyy"], ["--groups", "bodyy"]),
])
def test_filter_parameters_out_of_range(take, tmp_path, args, words):
    out = tmp_path / "out.usdc"
    refused(mocap("filter", take, "-o", out, *args), *words)
    assert not out.exists() and not list(tmp_path.iterdir())


def test_limits_group_typo_and_bad_table(take, tmp_path):
    refused(mocap("limits", take, "-o", tmp_path / "l.usdc", "--groups", "bodyy"), "--groups", "bodyy")
    table = tmp_path / "t.json"
    table.write_text('{"joints": {"ElbowLeft": {"type": "hinge"}}}')
    line = refused(mocap("limits", take, "-o", tmp_path / "l.usdc", "--table", table), "ElbowLeft")
    assert "internal error" not in line
    table.write_text('[1, 2]')
    refused(mocap("limits", take, "-o", tmp_path / "l.usdc", "--table", table), "t.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.json"]


def test_limits_on_another_rig_says_the_table_is_for_the_performer(tmp_path):
    refused(mocap("limits", WALK, "-o", tmp_path / "l.bvh"), "performer", "retarget")


def test_bad_command_values(take, tmp_path):
    refused(mocap("preview", take, "-o", tmp_path / "p.png", "--frames", "0"), "--frames")
    refused(mocap("preview", take, "-o", tmp_path / "p.png", "--frames", "-3"), "--frames")
    refused(mocap("record", "-o", tmp_path / "t", "--glove", "middle=usb", "--simulate"), "--glove", "right or left")
    refused(mocap("record", "-o", tmp_path / "t", "--glove", "right=usb", "--glove", "right=usb1", "--simulate"),
            "--glove", "one glove")
    refused(mocap("filter", take, "-o", tmp_path / "o.usdc", "--bogus"), "--bogus")
    assert not list(tmp_path.iterdir())


def test_non_finite_data_is_refused_naming_joint_and_frame(tmp_path):
    motion = performer_take(frames=10, missing=False)
    motion.translations[4, 0, 1] = np.nan
    for ext in ("bvh", "usda", "anim"):
        with pytest.raises(formats.FormatError, match=r"joint 'Root', frame 4: the translation is not a finite"):
            formats.write(tmp_path / f"x.{ext}", motion)
    assert not list(tmp_path.iterdir())


def test_outputs_get_the_umask_and_force_keeps_them_readable(take, tmp_path):
    out = tmp_path / "c.bvh"
    old = os.umask(0o022)
    try:
        assert mocap("convert", take, out).returncode == 0
        assert stat.S_IMODE(out.stat().st_mode) == 0o644
        out.chmod(0o664)
        os.umask(0o002)
        assert mocap("convert", take, out, "--force").returncode == 0
        assert stat.S_IMODE(out.stat().st_mode) == 0o664
        png = tmp_path / "p.png"
        assert mocap("preview", take, "-o", png).returncode == 0
        assert stat.S_IMODE(png.stat().st_mode) == 0o664
    finally:
        os.umask(old)


def test_demo_never_replaces_the_users_files_without_force(tmp_path):
    out = tmp_path / "d"
    out.mkdir()
    mine = out / "take.bvh"
    mine.write_text("mine")
    refused(mocap("demo", "-o", out, "--seconds", "1"), "take.bvh", "--force")
    assert mine.read_text() == "mine" and sorted(p.name for p in out.iterdir()) == ["take.bvh"]


@contextlib.contextmanager
def tiny_disk(tmp_path, size="256k"):
    """A tmpfs of ``size`` (root only): where a write runs out of space."""
    where = tmp_path / f"disk-{uuid.uuid4().hex[:6]}"
    where.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True)
    if r.returncode:
        pytest.skip("mounting a tmpfs needs root")
    try:
        yield where
    finally:
        subprocess.run(["umount", str(where)], check=True)


@pytest.mark.parametrize("ext", ["bvh", "anim", "usda", "usdc", "png", "mp4"])
def test_full_disk_is_one_line_naming_the_target_and_leaves_nothing(tmp_path, ext):
    src = tmp_path / "big.usdc"
    formats.write(src, performer_take(frames=600, missing=False))
    with tiny_disk(tmp_path, "16k" if ext == "png" else "256k") as disk:
        target = disk / f"out.{ext}"
        args = ("preview", src, "-o", target) if ext in ("png", "mp4") else ("convert", src, target)
        line = refused(mocap(*args), str(target), "disk is full")
        assert ".part" not in line
        assert list(disk.iterdir()) == []


def test_a_read_only_folder_names_the_target_not_the_temporary_file(take, tmp_path):
    if os.geteuid() == 0:
        with tiny_disk(tmp_path) as disk:
            subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
            line = refused(mocap("convert", take, disk / "x.bvh"), str(disk / "x.bvh"))
            assert ".part" not in line
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        line = refused(mocap("convert", take, ro / "x.bvh"), str(ro / "x.bvh"))
        assert ".part" not in line


def test_a_bug_is_reported_as_one(tmp_path, monkeypatch):
    """A programming error is not dressed as bad input: its own line and exit code."""
    script = ("import sys\nimport mocap_cli.steps as s\n"
              "def broken(self, motion):\n    raise TypeError('boom')\n"
              "s.Resample.__call__ = broken\nfrom mocap_cli.cli import main\nmain(sys.argv[1:])\n")
    r = subprocess.run([sys.executable, "-c", script, "convert", str(WALK), str(tmp_path / "x.bvh"), "--fps", "10"],
                       capture_output=True, text=True)
    assert r.returncode == 70
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "internal error" in lines[0] and "--debug" in lines[0] and "TypeError: boom" in lines[0]
    r = subprocess.run([sys.executable, "-c", script, "--debug", "convert", str(WALK), str(tmp_path / "x.bvh"),
                        "--fps", "10"], capture_output=True, text=True)
    assert "Traceback" in r.stderr and r.returncode == 70
    assert not (tmp_path / "x.bvh").exists()


def test_a_degenerate_limit_names_its_joint(take, tmp_path):
    table = tmp_path / "t.json"
    table.write_text('{"joints": {"ElbowLeft": {"type": "hinge", "bone_axis": [1, 0, 0], "flexion_dir": [1, 0, 0], '
                     '"range": [0, 150]}}}')
    refused(mocap("limits", take, "-o", tmp_path / "l.usdc", "--table", table), "ElbowLeft", "parallel")
    hand = tmp_path / "hand.json"
    for text in ('[1, 2]', '{"bend": [90]}', '{"spread": "wide"}'):
        hand.write_text(text)
        refused(mocap("solve", tmp_path, "-o", tmp_path / "s.bvh", "--hand-model", hand), "hand.json")


def test_a_take_of_no_frames_converts_or_is_refused_in_one_line(tmp_path):
    from tests.test_bad_input import HEAD

    zero = tmp_path / "zero.bvh"
    zero.write_text(HEAD.replace("Frames:    2", "Frames: 0"))
    for ext in ("usda", "usdc", "bvh"):
        r = mocap("convert", zero, tmp_path / f"z.{ext}")
        assert r.returncode == 0, r.stderr
        assert formats.read(tmp_path / f"z.{ext}").frames == 0
    refused(mocap("convert", zero, tmp_path / "z.anim"), "no frames")
    refused(mocap("preview", zero, "-o", tmp_path / "z.png"), "no frames")
    assert not (tmp_path / "z.anim").exists() and not (tmp_path / "z.png").exists()


@pytest.mark.parametrize("text,rate", [("0.04", 25.0), ("0.008", 125.0), ("0.0083333", 120.0),
                                       ("0.033333", 30.0), ("0.0416667", 24.0), ("0.03", 100 / 3)])
def test_frame_time_means_its_exact_rate_unless_it_is_a_rounding(tmp_path, text, rate):
    from tests.test_bad_input import HEAD

    src = tmp_path / "r.bvh"
    src.write_text(HEAD.replace("Frame Time: 0.033333", f"Frame Time: {text}") + "0 " * 57 + "\n" + "0 " * 57 + "\n")
    motion = formats.read(src)
    assert motion.fps == pytest.approx(rate, rel=1e-12)
    assert motion.times[1] == pytest.approx(1 / rate, rel=1e-12)
    formats.write(tmp_path / "out.bvh", motion)
    assert f"Frame Time: {text}\n" in (tmp_path / "out.bvh").read_text()  # the source's text, kept
    formats.write(tmp_path / "half.bvh", motion.resample(rate / 2))
    assert f"Frame Time: {text}\n" not in (tmp_path / "half.bvh").read_text()


def test_a_face_model_that_is_not_one_is_refused_before_any_work(tmp_path):
    r = mocap("record", "-o", tmp_path / "take", "--simulate", "--glove", "right=usb", "--duration", "1")
    assert r.returncode == 0, r.stderr
    for name, text in (("junk.yaml", "not a model"), ("other.yaml", "%YAML:1.0\n---\nfoo: 1\n")):
        model = tmp_path / name
        model.write_text(text)
        r = mocap("solve", tmp_path / "take", "-o", tmp_path / "s.bvh", "--face-model", model)
        refused(r, name, "FacemarkLBF")
        assert r.stdout == "" and not (tmp_path / "s.bvh").exists()


def test_failed_runs_leave_no_temporary_files(tmp_path, take):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    runs = [["record", "-o", tmp_path / "t", "--simulate", "--glove", "right=usb", "--glove", "left=usb5"],
            ["record", "-o", tmp_path / "t", "--webcam", tmp_path / "none.avi"],
            ["demo", "-o", tmp_path / "d", "--seconds", "1", "--force"]]
    for args in runs:
        subprocess.run([sys.executable, "-m", "mocap_cli.cli", *map(str, args)], capture_output=True, env=env)
    assert list(tmp.iterdir()) == []
    out = tmp_path / "out"
    out.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "mocap_cli.cli", "preview", str(take), "-o", str(out / "p.mp4")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    import time

    time.sleep(1.0)
    proc.terminate()  # SIGTERM mid-write unwinds like Ctrl-C
    proc.wait(30)
    assert [p.name for p in out.iterdir() if ".part" in p.name] == []


@pytest.mark.parametrize("entry,words", [
    ('5', ["ElbowLeft", "expected an object"]),
    ('{"type": "knee"}', ["ElbowLeft", "'type'"]),
    ('{"type": "hinge", "bone": "WristLeft", "range": [0, 150]}', ["ElbowLeft", "flexion_dir"]),
    ('{"type": "hinge", "bone": "WristLeft", "flexion_dir": [0, 0, 1], "range": 150}', ["ElbowLeft", "range"]),
    ('{"type": "ball", "bone": "WristLeft", "flexion_dir": [0, 0, 1], "abduction_dir": [0, 1, 0], "flexion": "a lot",'
     ' "extension": 10, "abduction": 10, "adduction": 10}', ["ElbowLeft", "flexion"]),
    ('{"type": "hinge", "flexion_dir": [0, 0, 1], "range": [0, 150]}', ["ElbowLeft", "bone"]),
])
def test_a_limits_table_of_the_wrong_shape_is_one_line(take, tmp_path, entry, words):
    table = tmp_path / "t.json"
    table.write_text('{"joints": {"ElbowLeft": ' + entry + '}}')
    line = refused(mocap("limits", take, "-o", tmp_path / "l.usdc", "--table", table), "t.json", *words)
    assert "internal error" not in line and not (tmp_path / "l.usdc").exists()


def test_a_disk_already_full_is_one_line_for_every_writing_command(tmp_path, take):
    with tiny_disk(tmp_path, "1m") as disk:
        fd = os.open(disk / "filler", os.O_WRONLY | os.O_CREAT)
        try:  # fill it to the last block
            while os.write(fd, b"\0" * 4096):
                pass
        except OSError:
            pass
        finally:
            os.close(fd)
        runs = [("convert", take, disk / "x.usda"), ("convert", take, disk / "x.usdc"),
                ("convert", take, disk / "x.bvh"), ("convert", take, disk / "x.anim"),
                ("preview", take, "-o", disk / "p.png"), ("preview", take, "-o", disk / "p.mp4"),
                ("record", "-o", disk / "t", "--simulate", "--glove", "right=usb", "--duration", "1")]
        for args in runs:
            refused(mocap(*args), "disk is full")
        assert [p.name for p in disk.iterdir()] == ["filler"]


def test_writing_leaves_the_processs_umask_as_it_was(tmp_path):
    """A private umask (0o077) holds for every file of a long-running process (a batch
    worker writes many): asking for it must not change it."""
    from tests.conftest import performer_take

    take = performer_take()
    old = os.umask(0o077)
    try:
        for ext in ("bvh", "usda", "glb"):
            formats.write(tmp_path / f"t.{ext}", take)
            assert stat.S_IMODE((tmp_path / f"t.{ext}").stat().st_mode) == 0o600, ext
        assert os.umask(0o077) == 0o077
    finally:
        os.umask(old)
