"""MediaPipe's other landmark models where MediaPipe looks for them, for the tests: the lite one
from ``tests/data/models`` (the npm package's own file), the heavy one (27 MB, not kept) fetched
from the npm registry as ``solve`` would (``model_registry``; the registries are what CI reaches)."""

from __future__ import annotations

import contextlib
import shutil

from tests.conftest import DATA

KEPT = DATA / "models"


@contextlib.contextmanager
def installed(model: str = "lite"):
    """The landmark model ``model`` where MediaPipe looks for it, as its own download would put
    it; removed afterwards if it was not there before."""
    from mocap_cli.solve import model_registry, pose

    path = pose.model_path(model)
    placed = not path.exists()
    if placed and (KEPT / path.name).exists():
        shutil.copyfile(KEPT / path.name, path)
    elif placed:
        model_registry.fetch(path.name, path)
    try:
        yield path
    finally:
        if placed:
            path.unlink(missing_ok=True)
