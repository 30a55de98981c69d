"""The webcam body on real Human3.6M photos against their 3-D truth (``tests/h36m.py``)."""

import numpy as np
import pytest

from tests import h36m


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    folder = tmp_path_factory.mktemp("h36m")
    out = []
    for photo, fov, truth in h36m.frames():
        own, seen = h36m.mediapipe_own(photo, folder)
        out.append((h36m.solved(photo, fov, folder), own, seen, truth))
    return out


def test_the_body_of_a_photo_is_as_near_the_truth_as_mediapipe_s_own_where_the_camera_saw_it(results):
    """PA-MPJPE over the joints MediaPipe saw (one similarity fit per photo): the solved body
    within 5 mm of MediaPipe's own metric landmarks, and both under 10 cm on average."""
    ours = [h36m.pa_errors(got[seen], truth[seen]).mean() for got, _, seen, truth in results]
    own = [h36m.pa_errors(mp[seen], truth[seen]).mean() for _, mp, seen, truth in results]
    assert np.mean(ours) <= np.mean(own) + 0.005, (ours, own)
    assert np.mean(ours) < 0.10 and np.mean(own) < 0.10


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
