"""Joints measured by several sensors, estimated over time: a Rauch-Tung-Striebel smoother.

Each joint's axis is a constant-velocity state (position, velocity) driven by white
acceleration; each frame gives one measurement, the sensors' weighted mean, whose
variance is the sensors' noise over their summed weight (no measurement where no
sensor has the joint: the smoother bridges the gap). Both noises come from the data:
the measurement noise of a unit weight from how far the sensors' joints lie from
their mean (``noise_per_weight``), the acceleration's from the robust spread of the
measurements' second differences less what their noise puts there (or given, where a
motion's is known). Offline, so the estimate at a frame
uses the frames after it too: no lag.
"""

from __future__ import annotations

import numpy as np

MIN_ACCEL = 1.0  # m/s^2: the least acceleration a joint's spread is taken to have


def noise_per_weight(pos: np.ndarray, w: np.ndarray, mean: np.ndarray) -> np.ndarray:
    """Per joint, the variance (m^2, per axis) of a measurement of unit weight (25,): the
    sensors' weighted spread about their mean (S, G, 25, 3), over the frames where two or
    more have it. Where none is seen by two, 4 cm."""
    d2 = np.sum((pos - mean[None]) ** 2, axis=-1)  # (S, G, 25)
    count = np.sum(w > 0, axis=0)  # (G, 25)
    # with weights w_s = var0 / var_s, E[sum_s w_s |p_s - mean|^2] = 3 (n - 1) var0 per frame
    num = np.sum(np.where(count >= 2, np.sum(w * d2, axis=0), 0.0), axis=0)
    den = 3.0 * np.sum(np.where(count >= 2, count - 1, 0), axis=0)
    return np.where(den > 0, num / np.maximum(den, 1), 0.04 ** 2)


def smooth(mean: np.ndarray, var: np.ndarray, rate: float, accel: float | None = None) -> np.ndarray:
    """Positions (G, J, 3) estimated from measurements ``mean`` (G, J, 3) of variance ``var``
    (G, J; per axis, m^2; inf or nan where there is none) at ``rate`` Hz; ``accel``: the
    acceleration's standard deviation (m/s^2) when known, else estimated from the data."""
    G, J, _ = mean.shape
    dt = 1.0 / rate
    z = mean.transpose(1, 2, 0).reshape(J * 3, G)  # (N, G)
    r = np.repeat(var.T, 3, axis=0)  # (N, G)
    have = np.isfinite(r) & np.isfinite(z)
    # the acceleration's variance: second differences less the measurements' noise
    d2 = z[:, 2:] - 2 * z[:, 1:-1] + z[:, :-2]
    both = have[:, 2:] & have[:, 1:-1] & have[:, :-2]
    noise = np.where(both, r[:, 2:] + 4 * r[:, 1:-1] + r[:, :-2], 0.0)
    if accel is not None:
        acc_var = np.full(len(z), float(accel) ** 2)
    else:  # robust spreads: a take's few fast moves must not make its stillness noisy
        spread = np.array([(1.4826 * np.median(np.abs(row[ok] - np.median(row[ok])))) ** 2 if ok.any() else 0.0
                           for row, ok in zip(d2, both)])
        typical = np.array([np.median(row[ok]) if ok.any() else 0.0 for row, ok in zip(noise, both)])
        acc_var = np.maximum((spread - typical) / dt ** 4, MIN_ACCEL ** 2)
    F = np.array([[1.0, dt], [0.0, 1.0]])
    Q = acc_var[:, None, None] * np.array([[dt ** 4 / 4, dt ** 3 / 2], [dt ** 3 / 2, dt ** 2]])
    N = len(z)
    xs, Ps = np.zeros((G, N, 2)), np.zeros((G, N, 2, 2))
    xp_all, Pp_all = np.zeros((G, N, 2)), np.zeros((G, N, 2, 2))
    first = np.argmax(have, axis=1)
    x = np.stack([z[np.arange(N), first], np.zeros(N)], axis=1)
    P = np.tile(np.diag([1.0, 10.0]), (N, 1, 1))
    for g in range(G):
        if g:
            x = x @ F.T
            P = F @ P @ F.T + Q
        xp_all[g], Pp_all[g] = x, P
        h = have[:, g]
        s = P[:, 0, 0] + np.where(h, r[:, g], 1.0)
        k = P[:, :, 0] / s[:, None] * h[:, None]  # gain (N, 2), zero without a measurement
        x = x + k * (np.where(h, z[:, g], 0.0) - x[:, 0])[:, None]
        P = P - k[:, :, None] * P[:, None, 0, :]
        xs[g], Ps[g] = x, P
    for g in range(G - 2, -1, -1):  # Rauch-Tung-Striebel, backwards
        c = Ps[g] @ F.T @ np.linalg.inv(Pp_all[g + 1])
        xs[g] = xs[g] + np.einsum("nij,nj->ni", c, xs[g + 1] - xp_all[g + 1])
        Ps[g] = Ps[g] + c @ (Ps[g + 1] - Pp_all[g + 1]) @ c.transpose(0, 2, 1)
    return xs[:, :, 0].reshape(G, J, 3)
