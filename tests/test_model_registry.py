"""MediaPipe's landmark models from an npm registry (``mocap_cli/solve/model_registry.py``): a
registry served on 127.0.0.1 by the test, with the real lite model kept in ``tests/data/models``
(the npm package's own file, so the pinned SHA-256 is the independent truth), and tarballs made
to hurt."""

from __future__ import annotations

import hashlib
import http.server
import io
import tarfile
import threading

import pytest

from mocap_cli.errors import InputError
from mocap_cli.solve import model_registry, pose
from tests.pose_models import KEPT

LITE = "pose_landmark_lite.tflite"


def tarball(*members: tuple[tarfile.TarInfo, bytes | None]) -> bytes:
    out = io.BytesIO()
    with tarfile.open(fileobj=out, mode="w:gz") as tar:
        for info, data in members:
            tar.addfile(info, io.BytesIO(data) if data is not None else None)
    return out.getvalue()


def regular(name: str, data: bytes) -> tuple[tarfile.TarInfo, bytes]:
    info = tarfile.TarInfo(f"package/{name}")
    info.size = len(data)
    return info, data


def link(name: str, target: str) -> tuple[tarfile.TarInfo, None]:
    info = tarfile.TarInfo(f"package/{name}")
    info.type, info.linkname = tarfile.SYMTYPE, target
    return info, None


@pytest.fixture
def registry(monkeypatch, tmp_path):
    """Serve ``body`` (set it: bytes) at the pinned tarball's path on 127.0.0.1, the registry npm's
    setting names; MediaPipe's own download fails; the models' folder is ``tmp_path``. Yields the
    served state: ``body``, and ``paths`` asked for."""
    state = {"body": b"", "paths": []}

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 (the standard library's name)
            state["paths"].append(self.path)
            self.send_response(200)
            self.send_header("Content-Length", str(len(state["body"])))
            self.end_headers()
            self.wfile.write(state["body"])

        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    from mediapipe.python.solutions import download_utils

    def unreachable(_name):
        raise ConnectionRefusedError("storage.googleapis.com unreachable")

    monkeypatch.setenv("npm_config_registry", f"http://127.0.0.1:{server.server_address[1]}/")
    monkeypatch.setattr(download_utils, "download_oss_model", unreachable)
    monkeypatch.setattr(pose, "model_path", lambda model: tmp_path / f"pose_landmark_{model}.tflite")
    try:
        yield state
    finally:
        server.shutdown()
        server.server_close()
        thread.join(5)


def test_the_lite_model_comes_from_the_registry_whole_and_checked(registry, tmp_path):
    """The package's tarball (other files around the model, as npm's has) gives the model file as it
    is in the package, from the pinned version's path; the note says so, and a second call fetches
    nothing."""
    lite = (KEPT / LITE).read_bytes()
    registry["body"] = tarball(regular("package.json", b"{}"), regular("pose_landmark_full.tflite", b"x" * 100),
                               regular(f"old/{LITE}", b"an older copy"), regular(LITE, lite))
    said = []
    pose.ensure_model("lite", note=said.append)
    assert (tmp_path / LITE).read_bytes() == lite
    assert hashlib.sha256(lite).hexdigest() == model_registry.SHA256[LITE]
    assert registry["paths"] == [f"/@mediapipe/pose/-/pose-{model_registry.VERSION}.tgz"]
    assert len(said) == 1 and "npm registry" in said[0] and str(tmp_path) in said[0]
    pose.ensure_model("lite", note=said.append)
    assert len(said) == 1 and len(registry["paths"]) == 1
    assert [p.name for p in tmp_path.iterdir()] == [LITE]


@pytest.mark.parametrize("label, members, reason", [
    ("one byte changed", lambda lite: [regular(LITE, lite[:-1] + bytes([lite[-1] ^ 1]))], "SHA-256 differs"),
    ("no model in it", lambda lite: [regular("pose.js", b"//")], "has no pose_landmark_lite.tflite"),
    ("the model a link to another file", lambda lite: [link(LITE, "/etc/passwd")], "is not a file"),
    ("traversal before it", lambda lite: [regular("../../escaped", b"x"), regular(LITE, lite[:-1] + b"?")],
     "SHA-256 differs"),
])
def test_a_registry_that_gives_something_else_is_one_line_and_nothing_written(registry, tmp_path, label, members,
                                                                               reason):
    """A tarball whose model is not the pinned file, or is missing, or is a link, is refused: one
    ``InputError`` naming both sources and where the file goes, and no file (nor anything a member
    name points at) written."""
    registry["body"] = tarball(*members((KEPT / LITE).read_bytes()))
    with pytest.raises(InputError) as e:
        pose.ensure_model("lite")
    message = str(e.value)
    assert reason in message and "MediaPipe's own download" in message and str(tmp_path) in message, label
    assert list(tmp_path.iterdir()) == [] and not (tmp_path.parent.parent / "escaped").exists()


def test_a_bomb_or_a_body_that_is_not_a_whole_tarball_is_refused(registry, tmp_path, monkeypatch):
    """Bytes that are not gzip, a tarball cut short, one with bytes changed in its stream, a member claiming more than a package holds, and more bytes than a package has (the
    limit made small): each one line, nothing written."""
    whole = tarball(regular("pose.js", b"//" * 50_000), regular(LITE, (KEPT / LITE).read_bytes()))
    changed = bytearray(tarball(regular("pose.js", b"x" * 100_000), regular(LITE, bytes(range(256)) * 4000)))
    changed[len(changed) // 2: len(changed) // 2 + 4] = b"\xff\x00\xff\x00"  # changed on the way
    huge = tarfile.TarInfo(f"package/{LITE}")
    huge.size = 10**9
    for body, reason in ((b"not a tarball at all", "not a readable package"),
                         (whole[: len(whole) // 2], "not a readable package"),
                         (bytes(changed), "SHA-256 differs"),
                         (_claiming(huge), "claims 1000000000 bytes")):
        registry["body"] = body
        with pytest.raises(InputError, match=reason):
            pose.ensure_model("lite")
    monkeypatch.setattr(model_registry, "MAX_BYTES", 4096)
    registry["body"] = b"\0" * 10_000
    with pytest.raises(InputError, match="over 4096 bytes"):
        pose.ensure_model("lite")
    assert list(tmp_path.iterdir()) == []


def _claiming(info: tarfile.TarInfo) -> bytes:
    """A gzip tarball of one header claiming ``info.size`` bytes, with none of them after it."""
    import gzip

    return gzip.compress(info.tobuf(format=tarfile.GNU_FORMAT) + bytes(1024))


def test_the_pinned_package_is_the_generation_of_mediapipe_s_wheel():
    """The package's full model, as pinned, is byte for byte the one MediaPipe's wheel installed
    here carries: its lite and heavy models are of the release this MediaPipe runs."""
    full = pose.model_path("full").read_bytes()
    assert hashlib.sha256(full).hexdigest() == model_registry.SHA256["pose_landmark_full.tflite"]
