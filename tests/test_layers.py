"""The packages' layers go one way: ``mocap_cli -> formats, devices``; ``formats`` and
``devices`` import nothing of ours above them (``devices`` nothing of ours at all)."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN = {"formats": {"mocap_cli", "devices"}, "devices": {"mocap_cli", "formats"}}


def imported_packages(path: Path) -> set[tuple[int, str]]:
    """(line, top-level package) of every import in the file, in functions too."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {(node.lineno, a.name.split(".")[0]) for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add((node.lineno, node.module.split(".")[0]))
    return found


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_upward_imports(package):
    files = sorted((ROOT / package).rglob("*.py"))
    assert files
    upward = [f"{f.relative_to(ROOT)}:{line}: imports {top}"
              for f in files for line, top in sorted(imported_packages(f)) if top in FORBIDDEN[package]]
    assert not upward, "\n".join(upward)


def test_the_check_sees_an_upward_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from mocap_cli.filters import filter_motion\n")
    assert (2, "mocap_cli") in imported_packages(bad)


def test_help_does_not_import_numpy():
    code = ("import sys\nfrom mocap_cli.cli import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "heavy = sorted(m for m in ('numpy', 'scipy', 'pxr', 'cv2') if m in sys.modules)\n"
            "print('heavy=' + ','.join(heavy))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert "Commands:" in out.stdout and "convert" in out.stdout
    assert out.stdout.splitlines()[-1] == "heavy=", f"mocap --help imported {out.stdout.splitlines()[-1]}"


def motion_builders(path: Path) -> list[int]:
    """Lines of ``path`` that call ``Motion(...)`` or ``Skeleton(...)``."""
    return [node.lineno for node in ast.walk(ast.parse(path.read_text(), str(path)))
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("Motion", "Skeleton")]


def test_readers_return_arrays_and_one_function_builds_the_motion(tmp_path):
    """Every registered format module has ``parse`` (arrays) and no ``read``; only
    ``formats/parsed.py`` (and the data model's own modules) build a Motion."""
    import importlib

    from formats import FORMATS

    for fmt in FORMATS.values():
        module = importlib.import_module(fmt.module)
        assert hasattr(module, "parse") and not hasattr(module, "read"), fmt.module
        assert motion_builders(Path(module.__file__)) == [], fmt.module
    assert motion_builders(ROOT / "formats" / "parsed.py")
    bad = tmp_path / "bad.py"
    bad.write_text("def parse(p):\n    return Motion(sk, t, r)\n")
    assert motion_builders(bad) == [2]
