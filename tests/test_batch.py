"""``mocap batch``: a mixed tree with broken files, local processes, --resume after a
SIGKILL, and a real Dask scheduler with two workers (one killed mid-batch), all on
127.0.0.1 and stopped by the tests."""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from mocap_cli.cli import cli
from tests.conftest import DATA

BVH = DATA / "bvh"
SMALL = ["bvhtoolbox_walk01.bvh", "fairmotion_sinusoidal.bvh", "bvhio_example.bvh", "usdbvhanim_test_bvh.bvh"]


def tree(root: Path, copies: int = 1) -> list[Path]:
    """Sources in nested folders, a broken BVH, a non-motion file and a USD file; the good files."""
    good = []
    for k in range(copies):
        for i, name in enumerate(SMALL):
            dest = root / f"set{k}" / ("deep" if i % 2 else "") / f"{k}_{name}"
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(BVH / name, dest)
            good.append(dest)
    (root / "set0" / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    (root / "set0" / "notes.txt").write_text("not motion")
    shutil.copy(DATA / "usd" / "pixar_testUsdSkelBakeSkinning_lbs.usda", root / "set0" / "pixar.usda")
    return good + [root / "set0" / "pixar.usda"]


def records(outdir: Path, started: bool = False) -> list[dict]:
    """The records of batch.jsonl; the 'started' ones (written as each job is handed out) only with ``started``."""
    out = [json.loads(line) for line in (outdir / "batch.jsonl").read_text().splitlines() if line.strip()]
    return [r for r in out if started or r["status"] != "started"]


def outputs(outdir: Path) -> dict[str, bytes]:
    return {str(p.relative_to(outdir)): p.read_bytes() for p in sorted(outdir.rglob("*.bvh"))}


def run(args):
    return CliRunner().invoke(cli, ["batch", *map(str, args)])


def test_a_mixed_tree_mirrors_records_and_fails_only_the_broken_file(tmp_path):
    good = tree(tmp_path / "src")
    r = run([tmp_path / "src", "-o", tmp_path / "one", "--format", "bvh", "--jobs", "1"])
    assert r.exit_code == 2, r.output
    recs = {Path(x["source"]).name: x for x in records(tmp_path / "one")}
    assert set(recs) == {p.name for p in good} | {"broken.bvh"}  # notes.txt is not a motion format
    assert recs["broken.bvh"]["status"] == "failed"
    assert recs["broken.bvh"]["error"].startswith(f"{(tmp_path / 'src' / 'set0' / 'broken.bvh').resolve()}:4: ")
    assert all(recs[p.name]["status"] == "ok" for p in good)
    assert all(set(x) >= {"source", "target", "status", "error", "seconds", "worker"} for x in recs.values())
    for p in good:  # the tree is mirrored
        assert (tmp_path / "one" / p.relative_to(tmp_path / "src")).with_suffix(".bvh").is_file()
    assert f"batch: {len(good)} ok, 1 failed, 0 skipped" in r.output
    # two processes: the same bytes
    r2 = run([tmp_path / "src", "-o", tmp_path / "two", "--format", "bvh", "--jobs", "2"])
    assert r2.exit_code == 2
    assert outputs(tmp_path / "two") == outputs(tmp_path / "one")
    assert len({x["worker"] for x in records(tmp_path / "two")}) == 2
    # again without --force: every existing output is a failure that says so, and is kept
    before = outputs(tmp_path / "one")
    r3 = run([tmp_path / "src", "-o", tmp_path / "one", "--format", "bvh", "--jobs", "1"])
    assert r3.exit_code == 2
    last = records(tmp_path / "one")[-len(recs):]
    assert sum("the output exists" in (x["error"] or "") for x in last) == len(good)
    assert outputs(tmp_path / "one") == before
    spoilt = tmp_path / "one" / "set0" / "0_bvhio_example.bvh"
    spoilt.write_text("not what the batch wrote")
    assert run([tmp_path / "src", "-o", tmp_path / "one", "--format", "bvh", "--force", "--jobs", "1"]).exit_code == 2
    assert outputs(tmp_path / "one") == before  # every output redone: the spoilt one too


def test_bad_options_are_one_line_before_any_work(tmp_path):
    tree(tmp_path / "src")
    for args, says in [(["--format", "obj"], "--format obj"), (["--format", "bvh", "--cutoff", "6"], "give --filter"),
                       (["--format", "bvh", "--filter", "savgol", "--window", "4"], "--window"),
                       (["--format", "bvh", "--resume", "--force"], "contradict"),
                       (["--format", "bvh", "--to", "nowhere.glb"], "nowhere.glb")]:
        r = run([tmp_path / "src", "-o", tmp_path / "out", *args])
        assert r.exit_code == 2 and says in r.output, (args, r.output)
        assert not (tmp_path / "out").exists()
    (tmp_path / "empty").mkdir()
    assert "no readable files" in run([tmp_path / "empty", "-o", tmp_path / "o", "--format", "bvh"]).output
    named = run([tmp_path / "src" / "set0" / "notes.txt", "-o", tmp_path / "o", "--format", "bvh"])  # named: tried
    assert named.exit_code == 2 and records(tmp_path / "o")[0]["status"] == "failed"


def test_resume_after_sigkill_skips_what_was_done(tmp_path):
    tree(tmp_path / "src", copies=6)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "mocap_cli.cli", "batch", str(tmp_path / "src"), "-o", str(out), "--format", "usda",
           "--jobs", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if (out / "batch.jsonl").exists() and sum(x["status"] == "ok" for x in records(out)) >= 3:
                break
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    done = {x["source"] for x in records(out) if x["status"] == "ok"}
    assert 3 <= len(done) < 26
    r = run([tmp_path / "src", "-o", out, "--format", "usda", "--resume", "--jobs", "1"])
    assert r.exit_code == 2  # the broken file
    resumed = records(out)[-26:]
    assert {x["source"] for x in resumed if x["status"] == "skipped"} == done
    assert all(x["status"] == "ok" for x in resumed if x["source"] not in done and "broken" not in x["source"])
    assert len(list(out.rglob("[!.]*.usda"))) == 25
    assert not list(out.rglob(".*.part*"))  # what the killed write left was removed


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_cluster(tmp_path):
    """A Dask scheduler and two single-thread workers (w1, w2) on 127.0.0.1."""
    pytest.importorskip("distributed")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = {"scheduler": subprocess.Popen(dask + ["--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)}
    for name in ("w1", "w2"):
        procs[name] = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--name", name,
             "--host", "127.0.0.1", "--no-dashboard", "--local-directory", str(tmp_path / name)],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    from distributed import Client

    with Client(address, timeout="30s") as client:
        client.wait_for_workers(2, timeout=60)
    try:
        yield address, procs
    finally:
        for p in procs.values():
            p.kill()
            p.wait()


def test_a_dask_cluster_losing_a_worker_finishes_every_file_as_the_local_run(tmp_path, dask_cluster):
    address, procs = dask_cluster
    tree(tmp_path / "src", copies=10)
    local = run([tmp_path / "src", "-o", tmp_path / "local", "--format", "bvh", "--jobs", "1"])
    assert local.exit_code == 2
    out = tmp_path / "dask"
    batch = subprocess.Popen([sys.executable, "-m", "mocap_cli.cli", "batch", str(tmp_path / "src"), "-o", str(out),
                              "--format", "bvh", "--scheduler", address], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:  # kill w1 once it has finished a file
        if (out / "batch.jsonl").exists() and any(x["worker"] == "w1" for x in records(out)):
            break
        time.sleep(0.01)
    os.kill(procs["w1"].pid, signal.SIGKILL)
    assert len(records(out)) < 30  # mid-batch: most files were still to do
    _, err = batch.communicate(timeout=180)
    assert batch.returncode == 2, err  # only the broken file
    recs = records(out)
    assert len(recs) == 42
    assert all(x["status"] == "ok" for x in recs if "broken" not in x["source"])
    assert {x["worker"] for x in recs} >= {"w1", "w2"}
    assert outputs(out) == outputs(tmp_path / "local")  # and no part-written file of the lost worker left


def certificates(folder: Path) -> dict[str, Path]:
    """A CA and a certificate it signs for 127.0.0.1 (the scheduler's, workers' and client's), by openssl."""
    folder.mkdir()
    ca, key, cert = folder / "ca.pem", folder / "node.key", folder / "node.pem"
    ssl = ["openssl"]
    subprocess.run(ssl + ["req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", folder / "ca.key", "-out", ca,
                          "-days", "2", "-subj", "/CN=mocap test CA"], check=True, capture_output=True)
    subprocess.run(ssl + ["req", "-newkey", "rsa:2048", "-nodes", "-keyout", key, "-out", folder / "node.csr",
                          "-subj", "/CN=127.0.0.1"], check=True, capture_output=True)
    (folder / "san.cnf").write_text("subjectAltName=IP:127.0.0.1\n")
    subprocess.run(ssl + ["x509", "-req", "-in", folder / "node.csr", "-CA", ca, "-CAkey", folder / "ca.key",
                          "-CAcreateserial", "-out", cert, "-days", "2", "-extfile", folder / "san.cnf"],
                   check=True, capture_output=True)
    return {"ca": ca, "cert": cert, "key": key}


def test_a_tls_scheduler_takes_the_batch_with_certificates_and_refuses_it_without(tmp_path):
    pytest.importorskip("distributed")
    certs = certificates(tmp_path / "certs")
    tls = ["--tls-ca-file", str(certs["ca"]), "--tls-cert", str(certs["cert"]), "--tls-key", str(certs["key"])]
    port = free_port()
    address = f"tls://127.0.0.1:{port}"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--protocol", "tls", "--host",
                               "127.0.0.1", "--port", str(port), "--no-dashboard", *tls],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                   "--host", "127.0.0.1", "--no-dashboard", "--local-directory", str(tmp_path / "w"),
                                   *tls], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    try:
        from distributed import Client
        from distributed.security import Security

        security = Security(tls_ca_file=str(certs["ca"]), tls_client_cert=str(certs["cert"]),
                            tls_client_key=str(certs["key"]), require_encryption=True)
        with Client(address, timeout="30s", security=security) as client:
            client.wait_for_workers(1, timeout=60)
        src = tmp_path / "src"
        src.mkdir()
        shutil.copy(BVH / "bvhio_example.bvh", src)
        r = run([src, "-o", tmp_path / "out", "--format", "bvh", "--scheduler", address, *tls])
        assert r.exit_code == 0, r.output
        assert [x["status"] for x in records(tmp_path / "out")] == ["ok"]
        cmd = [sys.executable, "-m", "mocap_cli.cli", "batch", str(src), "-o", str(tmp_path / "plain"), "--format", "bvh"]
        no_certs = subprocess.run(cmd + ["--scheduler", address], capture_output=True, text=True, timeout=120)
        assert no_certs.returncode == 2 and "Traceback" not in no_certs.stderr, no_certs.stderr
        assert no_certs.stderr.strip().splitlines()[-1].startswith("error: --scheduler"), no_certs.stderr
        plain = subprocess.run(cmd + ["--scheduler", f"tcp://127.0.0.1:{port}"], capture_output=True, text=True,
                               timeout=120)
        assert plain.returncode == 2 and "error: --scheduler" in plain.stderr, plain.stderr
        assert not (tmp_path / "plain" / "bvhio_example.bvh").exists()
    finally:
        for p in procs:
            p.kill()
            p.wait()


def test_more_files_than_the_pool_holds_at_once_are_all_done(tmp_path):
    """Two processes take 4 jobs each at a time: 19 files need the window refilled as jobs end."""
    src = tmp_path / "src"
    src.mkdir()
    for i in range(19):
        shutil.copy(BVH / "bvhio_example.bvh", src / f"f{i:02d}.bvh")
    r = run([src, "-o", tmp_path / "out", "--format", "bvh", "--jobs", "2"])
    assert r.exit_code == 0, r.output
    assert sorted(Path(x["source"]).name for x in records(tmp_path / "out") if x["status"] == "ok") == \
        sorted(p.name for p in src.iterdir())
    assert len(list((tmp_path / "out").glob("*.bvh"))) == 19


def test_resume_redoes_nothing_made_with_other_options(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(BVH / "bvhtoolbox_walk01.bvh", src)
    out = tmp_path / "out"
    assert run([src, "-o", out, "--format", "bvh", "--jobs", "1"]).exit_code == 0
    before = (out / "bvhtoolbox_walk01.bvh").read_bytes()
    r = run([src, "-o", out, "--format", "bvh", "--fps", "12", "--resume", "--jobs", "1"])
    assert r.exit_code == 2 and "not made by a batch with these options; --force replaces it" in r.output
    assert (out / "bvhtoolbox_walk01.bvh").read_bytes() == before
    same = run([src, "-o", out, "--format", "bvh", "--resume", "--jobs", "1"])
    assert same.exit_code == 0 and "0 ok, 0 failed, 1 skipped" in same.output


def test_batch_takes_the_filter_parameters_and_allow_outside_as_the_single_commands_do(tmp_path):
    from formats import read

    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(BVH / "bvhtoolbox_walk01.bvh", src / "walk.bvh")
    runner = CliRunner()
    for name, args in (("b3", ["--cutoff", "3"]), ("b8", [])):
        r = runner.invoke(cli, ["batch", str(src), "-o", str(tmp_path / name), "--format", "bvh", "--jobs", "1",
                                "--filter", "butterworth", *args])
        assert r.exit_code == 0, r.output
    r = runner.invoke(cli, ["filter", str(src / "walk.bvh"), "-o", str(tmp_path / "f3.bvh"), "--method", "butterworth",
                            "--cutoff", "3"])
    assert r.exit_code == 0, r.output
    three, default, single = (read(p).rotations for p in (tmp_path / "b3" / "walk.bvh", tmp_path / "b8" / "walk.bvh",
                                                           tmp_path / "f3.bvh"))
    assert abs(three - single).max() < 1e-6 and abs(three - default).max() > 1e-3  # --cutoff reached the filter

    from tests import hostile

    (tmp_path / "g").mkdir()
    gltf = hostile.build("gltf-traversal", tmp_path / "g")
    for flag, ok in (([], False), (["--allow-outside"], True)):
        out = tmp_path / ("trusted" if ok else "refused")
        r = runner.invoke(cli, ["batch", str(gltf), "-o", str(out), "--format", "bvh", "--jobs", "1", *flag])
        assert (r.exit_code == 0) == ok and (out / (gltf.stem + ".bvh")).exists() == ok, r.output
