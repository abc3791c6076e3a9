"""Optional Kalman + Rauch-Tung-Striebel smoothing of TCP trajectories (filterpy). Off by default.

Meant for noisy teleoperated or real-robot data; simulated experts are clean. Model: a
constant-velocity Kalman filter per channel (state [value, rate]), run forward over the
episode and smoothed backward (RTS). Positions (3 channels) and quaternions (4 channels,
made sign-continuous first, re-normalised after) are smoothed separately, because their
noise levels differ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SmoothingConfig:
    """Kalman/RTS smoothing of TCP poses at load time (part of the cache key)."""

    # Turn smoothing on (off by default: simulated demos are noise-free).
    enabled: bool = False
    # Control period of the recorded data (s); ManiSkill's default control_freq is 20 Hz.
    dt: float = 0.05
    # Std of the measurement noise on positions (m) and on quaternion components.
    position_noise: float = 0.005
    rotation_noise: float = 0.01
    # Std of the white-noise acceleration driving the constant-velocity model (m/s^2, 1/s^2).
    position_accel: float = 1.0
    rotation_accel: float = 2.0

    def __post_init__(self):
        for name in ("dt", "position_noise", "rotation_noise", "position_accel", "rotation_accel"):
            if getattr(self, name) <= 0:
                raise ValueError(f"smoothing.{name} must be > 0, got {getattr(self, name)}")


def rts_smooth(z: np.ndarray, dt: float, measurement_std: float, accel_std: float) -> np.ndarray:
    """Smooth a (T, D) signal with a constant-velocity Kalman filter + RTS smoother."""
    from filterpy.common import Q_discrete_white_noise
    from filterpy.kalman import KalmanFilter
    from scipy.linalg import block_diag

    z = np.asarray(z, dtype=np.float64)
    T, D = z.shape
    if T < 3:
        return z.copy()
    kf = KalmanFilter(dim_x=2 * D, dim_z=D)
    kf.F = block_diag(*[np.array([[1.0, dt], [0.0, 1.0]])] * D)
    kf.H = np.zeros((D, 2 * D))
    kf.H[np.arange(D), 2 * np.arange(D)] = 1.0
    kf.R = np.eye(D) * measurement_std**2
    kf.Q = block_diag(*[Q_discrete_white_noise(dim=2, dt=dt, var=accel_std**2)] * D)
    x0 = np.zeros(2 * D)
    x0[0::2] = z[0]
    x0[1::2] = (z[1] - z[0]) / dt
    kf.x = x0
    kf.P = np.eye(2 * D) * measurement_std**2
    kf.P[1::2, 1::2] *= 100.0 / dt**2
    mu, cov, _, _ = kf.batch_filter(z)
    xs, _, _, _ = kf.rts_smoother(mu, cov)
    return xs[:, 0::2]


def smooth_tcp_poses(poses: np.ndarray, config: SmoothingConfig) -> np.ndarray:
    """Smoothed copy of TCP poses (T, 7) [x, y, z, qw, qx, qy, qz]; unchanged when disabled."""
    poses = np.asarray(poses, dtype=np.float64)
    if not config.enabled:
        return poses.astype(np.float32)
    pos = rts_smooth(poses[:, :3], config.dt, config.position_noise, config.position_accel)
    q = poses[:, 3:].copy()
    for t in range(1, len(q)):  # q and -q are the same rotation: keep consecutive ones close
        if np.dot(q[t], q[t - 1]) < 0:
            q[t] = -q[t]
    q = rts_smooth(q, config.dt, config.rotation_noise, config.rotation_accel)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.concatenate((pos, q), -1).astype(np.float32)
