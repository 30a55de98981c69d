import io

import formats
from mocap_cli.progress import progress
from tests.conftest import performer_take


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_bar_on_a_terminal_silence_in_a_pipe():
    tty, pipe = Terminal(), io.StringIO()
    with progress("writing", 5000, tty) as update:
        for done in range(0, 5001, 1000):
            update(done)
    assert "writing" in tty.getvalue() and "100%" in tty.getvalue()
    with progress("writing", 5000, pipe) as update:
        update(5000)
    assert pipe.getvalue() == ""


def test_writers_report_frames_written(tmp_path):
    take = performer_take(frames=2500, missing=False)
    for ext in ("anim", "bvh", "usdc"):
        seen = []
        formats.write(tmp_path / f"t.{ext}", take, progress=seen.append)
        written = formats.read(tmp_path / f"t.{ext}").frames  # BVH resamples the irregular take
        assert seen and seen == sorted(seen) and 1000 <= seen[-1] <= written, (ext, seen)
