import numpy as np
import pytest

from mocap_cli import filters
from formats import rotations as rot
from tests.conftest import DATA, performer_take


def test_one_euro_reproduces_the_reference_output():
    d = np.loadtxt(DATA / "filters" / "oneeuro_groundtruth.csv", delimiter=",", skiprows=1)
    out = filters.one_euro(d[:, 2], d[:, 0], min_cutoff=1.0, beta=0.1, d_cutoff=1.0)
    assert np.max(np.abs(out - d[:, 3])) < 1e-4


def gain_db(fps, freq, fn):
    t = np.arange(600) / fps
    x = np.sin(2 * np.pi * freq * t)
    y = fn(x)
    mid = slice(150, 450)  # away from the ends
    return 20 * np.log10(np.std(y[mid]) / np.std(x[mid])), x, y


def test_butterworth_attenuates_above_cutoff_passes_below_with_no_lag():
    fn = lambda x: filters.butterworth(x, 60.0, cutoff=6.0, order=4)  # noqa: E731
    high, _, _ = gain_db(60.0, 12.0, fn)
    low, x, y = gain_db(60.0, 1.0, fn)
    assert high <= -20.0
    assert abs(low) <= 0.5
    lags = np.arange(-5, 6)
    corr = [np.dot(x[150:450], np.roll(y, -k)[150:450]) for k in lags]
    assert lags[int(np.argmax(corr))] == 0  # zero-phase


def test_butterworth_auto_cutoff_and_short_series():
    rng = np.random.default_rng(0)
    t = np.arange(300) / 60.0
    x = np.sin(2 * np.pi * 1.0 * t) + rng.normal(0, 0.05, t.size)
    fc = filters.residual_cutoff(x, 60.0)
    assert 1.0 < fc < 27.0
    np.testing.assert_array_equal(filters.butterworth(np.array([1.0]), 60.0), [1.0])


def test_savgol_keeps_polynomials_and_checks_window():
    t = np.linspace(0, 1, 50)
    x = 3 * t**2 - t + 1
    np.testing.assert_allclose(filters.savgol(x, 11, 2), x, atol=1e-10)
    with pytest.raises(ValueError, match="exceed"):
        filters.savgol(x, 3, 3)


def reference_holt(x, conf, S, C, P, JR, MD):
    """The Kinect SDK's joint filter for one joint, written out scalar by scalar."""
    out, filtered, trend, prev_raw, count = [], np.zeros(3), np.zeros(3), np.zeros(3), 0
    for raw, c in zip(x, conf):
        jr, md = (JR * 2, MD * 2) if 0 < c < 1 else (JR, MD)
        jr = max(jr, 0.0001)
        if raw[0] == 0 and raw[1] == 0 and raw[2] == 0:
            count = 0
        if count == 0:
            f, t = raw.copy(), np.zeros(3)
        elif count == 1:
            f = (raw + prev_raw) * 0.5
            t = (f - filtered) * C + trend * (1 - C)
        else:
            diff = raw - filtered
            length = np.sqrt(diff @ diff)
            f = raw * (length / jr) + filtered * (1 - length / jr) if length <= jr else raw.copy()
            f = f * (1 - S) + (filtered + trend) * S
            t = (f - filtered) * C + trend * (1 - C)
        pred = f + t * P
        diff = pred - raw
        length = np.sqrt(diff @ diff)
        if length > md:
            pred = pred * (md / length) + raw * (1 - md / length)
        out.append(pred)
        filtered, trend, prev_raw = f, t, raw
        count += 1
    return np.array(out)


@pytest.mark.parametrize("preset", sorted(filters.HOLT_PRESETS))
def test_holt_matches_an_independent_implementation(preset):
    rng = np.random.default_rng(1)
    F, J = 200, 4
    x = np.cumsum(rng.normal(0, 0.02, (F, J, 3)), axis=0) + 1.0
    conf = np.ones((F, J))
    conf[50:80, 1] = 0.5  # inferred: doubled radii
    x[100, 2] = 0.0  # a zero position resets the joint
    conf[100, 2] = 0.0
    p = filters.HOLT_PRESETS[preset]
    got = filters.holt(x, conf, p.smoothing, p.correction, p.prediction, p.jitter_radius, p.max_deviation_radius)
    for j in range(J):
        ref = reference_holt(x[:, j], conf[:, j], p.smoothing, p.correction, p.prediction,
                             p.jitter_radius, p.max_deviation_radius)
        np.testing.assert_allclose(got[:, j], ref, atol=1e-12)


def noisy_rotations(seed=2):
    rng = np.random.default_rng(seed)
    t = np.arange(240) / 60.0
    truth = rot.exp(np.stack([0.8 * np.sin(1.3 * t), 0.5 * np.cos(0.7 * t), 0.3 * t], -1))
    noise = rot.exp(rng.normal(0, np.radians(2.0), truth.shape[:-1] + (3,)))
    noisy = rot.mul(truth, noise)
    flips = rng.random(len(t)) < 0.3
    noisy[flips] *= -1  # q and -q: the same rotation, a discontinuous sequence
    return t, truth, noisy


@pytest.mark.parametrize("method", filters.METHODS)
def test_rotations_come_out_continuous_unit_and_closer_to_truth(method):
    t, truth, noisy = noisy_rotations()
    if method == "one-euro":
        out = filters.one_euro_rotations(noisy, t, min_cutoff=2.0, beta=1.0)
    elif method == "holt":
        out = filters.holt_rotations(noisy[:, None], None, smoothing=0.5, correction=0.25, prediction=0.25,
                                     jitter_radius=0.05, max_deviation_radius=0.1)[:, 0]
    elif method == "butterworth":
        out = filters.zero_phase_rotations(noisy, 60.0, lambda v: filters.butterworth(v, 60.0, 4.0))
    else:
        out = filters.zero_phase_rotations(noisy, 60.0, lambda v: filters.savgol(v, 15, 2))
    assert np.allclose(np.linalg.norm(out, axis=-1), 1.0)
    assert np.all(np.sum(out[1:] * out[:-1], -1) > 0)  # continuous
    before = np.degrees(rot.angle_between(truth, noisy)).mean()
    after = np.degrees(rot.angle_between(truth, out)).mean()
    print(f"{method}: mean error {before:.2f} -> {after:.2f} degrees")
    assert after < 0.8 * before


def test_missing_samples_are_bridged_not_smeared():
    take = performer_take(frames=60, missing=False)
    j = take.skeleton.index("ElbowLeft")
    conf = take.confidence.copy()
    conf[20:25, j] = 0
    rots = take.rotations.copy()
    rots[20:25, j] = rot.from_euler([0.0, 170.0, 0.0], "XYZ", degrees=True)  # garbage while lost
    bad = take.replace(rotations=rots, confidence=conf)
    out = filters.filter_motion(bad, "butterworth", cutoff=6.0)
    clean = filters.filter_motion(take.replace(confidence=conf), "butterworth", cutoff=6.0)
    assert np.degrees(rot.angle_between(out.rotations[:, j], clean.rotations[:, j])).max() < 1e-6
    np.testing.assert_array_equal(out.confidence, conf)


def test_a_lone_sample_is_never_moved_and_groups_are_respected():
    take = performer_take(frames=30, missing=False)
    conf = take.confidence.copy()
    k = take.skeleton.index("KneeLeft")
    conf[:, k] = 0
    conf[10, k] = 1
    out = filters.filter_motion(take.replace(confidence=conf), "one-euro", ["body"], min_cutoff=0.5)
    np.testing.assert_array_equal(out.rotations[:, k], take.rotations[:, k])
    hand = take.groups["hand_left"]
    np.testing.assert_array_equal(out.rotations[:, hand], take.rotations[:, hand])
    with pytest.raises(ValueError, match="unknown group"):
        filters.filter_motion(take, "savgol", ["tail"])


def test_jitter_is_rms_of_second_difference():
    x = np.array([0.0, 1.0, 0.0, 1.0, 0.0])
    assert filters.jitter(x) == pytest.approx(np.sqrt(np.mean(np.array([-2.0, 2.0, -2.0]) ** 2)))


@pytest.mark.parametrize("method", ["one-euro", "holt", "butterworth", "savgol"])
def test_filtering_a_few_joints_at_a_time_gives_the_same_take(take, method, monkeypatch):
    """Long takes are filtered in blocks of joints to bound memory; joints are independent,
    so the result is the one of filtering them all together."""
    from mocap_cli import filters

    whole = filters.filter_motion(take, method)
    monkeypatch.setattr(filters, "BLOCK_SAMPLES", take.frames * 3)  # three joints per block
    blocks = filters.filter_motion(take, method)
    np.testing.assert_allclose(blocks.rotations, whole.rotations, atol=1e-12)  # SIMD may round the last bit
    np.testing.assert_allclose(blocks.translations, whole.translations, atol=1e-12)
    assert np.abs(whole.rotations - take.rotations).max() > 1e-3  # it did filter
