"""IMU initialisation from a static start: gravity direction, gyro bias, and a gravity-aligned world.

The world frame is the IMU pose at the end of the static window with z up (yaw = initial heading),
as in UMI-3D. The accelerometer bias starts at zero: while static it cannot be told apart from gravity
(FAST_LIO#143), the filter estimates it once the rig moves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.lio.core.imu_buffer import ImuSamples
from services.lio.core.params import LioParams


class ImuInitError(ValueError):
    """The IMU data cannot initialise the filter (moving start, wrong units, too few samples)."""


@dataclass(frozen=True)
class ImuInit:
    R_world_imu: np.ndarray
    gyro_bias: np.ndarray
    gravity_world: np.ndarray
    mean_acc_norm_m_s2: float
    acc_std_m_s2: float
    gyro_mean_rad_s: float
    n_samples: int


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation R with R · a/|a| = b/|b|."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v, c = np.cross(a, b), float(a @ b)
    if c < -1 + 1e-12:  # opposite: turn π about any axis perpendicular to a
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1 + c)


def initialise(samples: ImuSamples, params: LioParams) -> ImuInit:
    """Estimate the initial attitude and gyro bias; raise ImuInitError if the start is not static."""
    n = len(samples)
    if n < 10:
        raise ImuInitError(f"IMU init needs at least 10 samples in the static window, got {n}")
    acc_mean = samples.acc.mean(0)
    norm = float(np.linalg.norm(acc_mean))
    acc_std = float(np.linalg.norm(samples.acc.std(0)))
    gyro_mean = samples.gyro.mean(0)
    if 0.8 < norm < 1.2:
        raise ImuInitError(
            f"IMU |mean acc| = {norm:.4f}: the accelerometer looks like it reports g, not m/s² "
            "(the MID-360 does; its parser must multiply by 9.81)"
        )
    if abs(norm - params.gravity_m_s2) > 0.05 * params.gravity_m_s2:
        raise ImuInitError(
            f"IMU |mean acc| = {norm:.3f} m/s² is not gravity ({params.gravity_m_s2}): "
            "the rig is accelerating or the accelerometer scale is wrong"
        )
    if acc_std > params.init_max_acc_std_m_s2 or np.linalg.norm(gyro_mean) > params.init_max_gyro_rad_s:
        raise ImuInitError(
            f"IMU init needs a static start: over the first {n} samples |mean gyro| = "
            f"{np.linalg.norm(gyro_mean):.3f} rad/s (limit {params.init_max_gyro_rad_s}) and acc std = "
            f"{acc_std:.3f} m/s² (limit {params.init_max_acc_std_m_s2}); hold the rig still at the start"
        )
    # At rest the accelerometer measures -g, i.e. "up": rotate it onto the world's +z.
    R = rotation_between(acc_mean, np.array([0.0, 0.0, 1.0]))
    return ImuInit(
        R,
        gyro_mean,
        np.array([0.0, 0.0, -params.gravity_m_s2]),
        norm,
        acc_std,
        float(np.linalg.norm(gyro_mean)),
        n,
    )
