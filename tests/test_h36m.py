"""The webcam body on real Human3.6M photos against their 3-D truth (``tests/h36m.py``)."""

import numpy as np
import pytest

from tests import h36m


def solve_all(folder, model: str = "full"):
    """(our body, MediaPipe's own, which joints it saw, the truth) of each photo; the photos two
    at a time (each in its own child processes, so neither changes the other's results)."""
    from concurrent.futures import ThreadPoolExecutor

    def one(frame):
        photo, fov, truth = frame
        own, seen = h36m.mediapipe_own(photo, folder, model)
        return h36m.solved(photo, fov, folder, "--pose-model", model), own, seen, truth

    with ThreadPoolExecutor(2) as pool:
        return list(pool.map(one, h36m.frames()))


def seen_errors(results) -> tuple[float, float]:
    """Mean PA-MPJPE (m) over the joints MediaPipe saw: ours, MediaPipe's own."""
    ours = [h36m.pa_errors(got[seen], truth[seen]).mean() for got, _, seen, truth in results]
    own = [h36m.pa_errors(mp[seen], truth[seen]).mean() for _, mp, seen, truth in results]
    return float(np.mean(ours)), float(np.mean(own))


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    return solve_all(tmp_path_factory.mktemp("h36m"))


def test_the_body_of_a_photo_is_as_near_the_truth_as_mediapipe_s_own_where_the_camera_saw_it(results):
    """PA-MPJPE over the joints MediaPipe saw (one similarity fit per photo): the solved body
    within 5 mm of MediaPipe's own metric landmarks, and both under 10 cm on average."""
    ours, own = seen_errors(results)
    assert ours <= own + 0.005, (ours, own)
    assert ours < 0.10 and own < 0.10


def test_a_photo_s_bones_are_measured_from_its_one_frame(results):
    """A one-frame take measures its bones too (a photo was solved on the performer's default
    proportions, its shoulders 11 cm above its chest): the thorax is between the shoulders."""
    for got, *_ in results:
        thorax, left, right = (got[list(sorted(h36m.JOINTS)).index(j)] for j in (8, 11, 14))
        assert np.linalg.norm(thorax - (left + right) / 2) < 0.02


def test_a_photo_s_hidden_joints_are_mediapipe_s_guess_not_the_neutral_pose(results):
    """Over every joint, the ones MediaPipe did not see too, each photo's body within 5 mm of
    MediaPipe's own (the sitting S5's far leg, eased to the standing pose, was 13 mm worse)."""
    for got, own, _, truth in results:
        assert h36m.pa_errors(got, truth).mean() <= h36m.pa_errors(own, truth).mean() + 0.005


def test_with_the_heavy_model_a_photo_s_body_meets_the_goal(tmp_path):
    """``--pose-model heavy`` (fetched from the npm registry as ``solve`` fetches it): PA-MPJPE over
    the joints seen within the goal's 80 mm (68.1 mm measured; the full model's 88.0), and no
    worse than MediaPipe's own heavy landmarks (70.4) by 5 mm; over all 14 joints no worse than
    MediaPipe's own (79.7 against 81.6)."""
    from tests import pose_models

    with pose_models.installed("heavy"):
        heavy = solve_all(tmp_path, "heavy")
    ours, own = seen_errors(heavy)
    ours_all, own_all = (np.mean([h36m.pa_errors(r[i], r[3]).mean() for r in heavy]) for i in (0, 1))
    print(f"heavy model: {1000 * ours:.1f} mm over the joints seen, {1000 * ours_all:.1f} over all; MediaPipe's own "
          f"{1000 * own:.1f} and {1000 * own_all:.1f}")
    assert ours <= 0.080 and ours <= own + 0.005, (ours, own)
    assert ours_all <= own_all, (ours_all, own_all)
