"""The fusion's smoother (``solve.smoother``) against known trajectories and noise."""

from __future__ import annotations

import numpy as np

from mocap_cli.solve.smoother import noise_per_weight, smooth


def trajectory(rate=30.0, seconds=10.0):
    t = np.arange(0.0, seconds, 1.0 / rate)
    x = 2.0 + 0.3 * np.sin(2 * np.pi * 0.4 * t)  # metres from the sensor: a joint swaying at 0.4 Hz
    return t, np.stack([x, 0.5 * x, -x], axis=-1)[:, None, :]  # (G, 1, 3)


def test_white_noise_is_reduced_without_lag():
    t, truth = trajectory()
    sigma = 0.02
    noisy = truth + np.random.default_rng(0).normal(0.0, sigma, truth.shape)
    out = smooth(noisy, np.full((len(t), 1), sigma ** 2), 30.0)
    rms = np.sqrt(np.mean((out - truth) ** 2))
    assert rms < 0.5 * sigma, rms  # a third to a half of the noise remains
    lag = np.argmax(np.correlate(out[:, 0, 0] - out[:, 0, 0].mean(), truth[:, 0, 0] - truth[:, 0, 0].mean(), "full"))
    assert lag == len(t) - 1  # no lag: the estimate uses the frames after it too


def test_a_gap_is_bridged_along_the_motion():
    t, truth = trajectory()
    var = np.full((len(t), 1), 0.01 ** 2)
    var[150:156] = np.inf  # 0.2 s without any sensor
    noisy = truth + np.random.default_rng(1).normal(0.0, 0.01, truth.shape)
    noisy[150:156] = 0.0  # what the frames without a measurement hold must not matter
    out = smooth(noisy, var, 30.0)
    assert np.abs(out[150:156] - truth[150:156]).max() < 0.02
    var[150:180] = np.inf  # a second: whatever those frames hold changes nothing
    other = noisy.copy()
    other[150:180] = 5.0
    np.testing.assert_array_equal(smooth(noisy, var, 30.0), smooth(other, var, 30.0))


def test_the_noise_of_a_unit_weight_comes_from_the_sensors_spread():
    rng = np.random.default_rng(2)
    truth = rng.normal(0.0, 1.0, (2000, 25, 3))
    w = np.array([1.0, 0.25, 4.0])  # the sensors' noise is 0.03 / sqrt(w)
    pos = truth[None] + rng.normal(0.0, 1.0, (3, 2000, 25, 3)) * (0.03 / np.sqrt(w))[:, None, None, None]
    weights = np.broadcast_to(w[:, None, None], (3, 2000, 25))
    mean = np.einsum("sgj,sgjc->gjc", weights, pos) / weights.sum(axis=0)[..., None]
    np.testing.assert_allclose(noise_per_weight(pos, weights, mean), 0.03 ** 2, rtol=0.05)


def test_a_long_gap_in_a_steady_walk_follows_the_walk():
    t = np.arange(0.0, 6.0, 1.0 / 30.0)
    truth = np.stack([2.0 + 0.8 * t, np.full_like(t, 1.0), 3.0 - 0.4 * t], axis=-1)[:, None, :]  # 0.9 m/s
    var = np.full((len(t), 1), 0.005 ** 2)
    var[60:120] = np.inf  # two seconds unseen
    noisy = truth + np.random.default_rng(3).normal(0.0, 0.005, truth.shape)
    out = smooth(noisy, var, 30.0)
    assert np.abs(out[60:120] - truth[60:120]).max() < 0.03
