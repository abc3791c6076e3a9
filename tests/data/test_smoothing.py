"""Kalman/RTS smoothing reduces injected noise on a known trajectory and is off by default."""

import numpy as np
import pytest

from motif_rl.canonical import matrix_to_quat
from motif_rl.data.smoothing import SmoothingConfig, smooth_tcp_poses


def _known_trajectory(n=120):
    import torch

    t = np.linspace(0, 6, n)
    pos = np.stack((0.3 + 0.1 * np.sin(t), 0.05 * np.cos(0.7 * t), 0.2 + 0.02 * t), -1)
    yaw = 0.5 * np.sin(0.5 * t)
    c, s = np.cos(yaw), np.sin(yaw)
    m = np.zeros((n, 3, 3))
    m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1], m[:, 2, 2] = c, -s, s, c, 1.0
    q = matrix_to_quat(torch.as_tensor(m)).numpy()
    return np.concatenate((pos, q), -1)


def test_smoothing_reduces_noise():
    clean = _known_trajectory()
    rng = np.random.default_rng(0)
    noisy = clean.copy()
    noisy[:, :3] += rng.normal(0, 0.005, size=(len(clean), 3))
    noisy[:, 3:] += rng.normal(0, 0.01, size=(len(clean), 4))
    noisy[:, 3:] /= np.linalg.norm(noisy[:, 3:], axis=-1, keepdims=True)
    out = smooth_tcp_poses(noisy, SmoothingConfig(enabled=True))
    err_noisy = np.sqrt(((noisy[:, :3] - clean[:, :3]) ** 2).mean())
    err_smooth = np.sqrt(((out[:, :3] - clean[:, :3]) ** 2).mean())
    assert err_smooth < 0.6 * err_noisy, (err_smooth, err_noisy)
    qerr_noisy = np.abs(noisy[:, 3:] - clean[:, 3:]).mean()
    qerr_smooth = np.abs(out[:, 3:] - clean[:, 3:]).mean()
    assert qerr_smooth < 0.7 * qerr_noisy
    assert np.allclose(np.linalg.norm(out[:, 3:], axis=-1), 1.0, atol=1e-5)


def test_off_by_default_is_identity():
    clean = _known_trajectory(20)
    assert not SmoothingConfig().enabled
    assert np.allclose(smooth_tcp_poses(clean, SmoothingConfig()), clean, atol=1e-6)


def test_bad_config():
    with pytest.raises(ValueError, match="dt"):
        SmoothingConfig(dt=0)
