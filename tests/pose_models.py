"""MediaPipe's lite landmark model from ``tests/data/models`` (MediaPipe downloads it on first use,
which this machine cannot: the package registries are all it reaches)."""

from __future__ import annotations

import contextlib
import shutil

from tests.conftest import DATA

KEPT = DATA / "models"


@contextlib.contextmanager
def installed(model: str = "lite"):
    """The kept landmark model ``model`` where MediaPipe looks for it, as its own download would
    put it; removed afterwards if it was not there before."""
    from mocap_cli.solve import pose

    path = pose.model_path(model)
    placed = not path.exists()
    if placed:
        shutil.copyfile(KEPT / path.name, path)
    try:
        yield path
    finally:
        if placed:
            path.unlink(missing_ok=True)
