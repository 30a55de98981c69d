"""What users get: the built wheel holds every module and data file of the source tree,
and, installed into a fresh environment, runs ``mocap demo`` from outside the clone."""

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mocap_cli", "formats", "devices")


def source_files() -> set[str]:
    """Every file of the product packages in the source tree (what git would ship)."""
    out = set()
    for pkg in PACKAGES:
        for p in (ROOT / pkg).rglob("*"):
            if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc":
                out.add(p.relative_to(ROOT).as_posix())
    return out


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel, built from a copy of what a clone holds (no stale build/ of the work tree)."""
    src, out = tmp_path_factory.mktemp("src"), tmp_path_factory.mktemp("wheel")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, src / pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(out), str(src)],
                   check=True, capture_output=True, text=True)
    (whl,) = out.glob("mocap_cli-*.whl")
    return whl


def test_wheel_holds_every_module_and_data_file(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = sorted(source_files() - names)
    assert not missing, f"left out of the wheel: {missing}"
    extra = sorted(n for n in names if n.split("/")[0] in PACKAGES and n not in source_files())
    assert not extra, f"in the wheel but not in the source tree: {extra}"
    assert not [n for n in names if n.startswith("tests/")], "the test suite is not part of the product"
    entry = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    assert "mocap = mocap_cli.cli:main" in zipfile.ZipFile(wheel).read(entry).decode()


def test_installed_wheel_runs_the_demo_outside_the_clone(wheel, tmp_path):
    """A fresh venv gets the wheel itself; its dependencies come from the test's own
    environment (a path entry, so the editable install of the clone is not seen)."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    bindir = venv / ("Scripts" if os.name == "nt" else "bin")
    py = bindir / "python"
    site = Path(subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                               check=True, capture_output=True, text=True).stdout.strip())
    (site / "_deps_of_the_suite.pth").write_text(sysconfig.get_path("purelib") + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--quiet", "--no-deps", str(wheel)],
                   check=True, capture_output=True, text=True)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    where = subprocess.run([py, "-c", "import mocap_cli, formats, devices; "
                            "print(mocap_cli.__file__, formats.__file__, devices.__file__)"],
                           cwd=work, env=env, check=True, capture_output=True, text=True).stdout
    assert str(ROOT) not in where and all(str(site) in p for p in where.split())
    run = subprocess.run([bindir / "mocap", "demo", "-o", "out", "--seconds", "2"], cwd=work, env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    for name in ("take.anim", "take.bvh", "take.usda", "preview.png", "take/take.json"):
        assert (work / "out" / name).stat().st_size > 0, name
    assert "format:     usd" in run.stdout and "frames:" in run.stdout
