"""Point noise: the sensor model (VoxelMap eq. 1) and its world-frame form (eq. 3, with the fix).

VoxelMap builds the bearing term from a tangent basis that divides by zero at z = 0; here it is the
projector I - ωωᵀ, which is the same matrix without a basis. The world covariance includes the pose
uncertainty through the rotation with the outer R that the published code drops (VoxelMap#11).
"""

from __future__ import annotations

import numpy as np

from services.lio.core.rows import rows
from umi3d.geometry import so3


def sensor_covariance(points: np.ndarray, range_std_m: float, bearing_std_deg: float) -> np.ndarray:
    """Σ = σ_d² ωωᵀ + d² sin²(σ_θ) (I - ωωᵀ) per point (N×3×3), ω the unit bearing, d the range."""
    d2 = np.einsum("ni,ni->n", points, points)
    w = points / np.sqrt(np.maximum(d2, 1e-12))[:, None]
    wwT = w[:, :, None] * w[:, None, :]
    s2 = np.sin(np.radians(bearing_std_deg)) ** 2
    return range_std_m**2 * wwT + (d2 * s2)[:, None, None] * (np.eye(3) - wwT)


def rotate_covariance(R: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """R Σ Rᵀ for a stack of covariances and one rotation."""
    return R @ cov @ R.T


def world_covariance(
    points_imu: np.ndarray, cov_lidar: np.ndarray, R_wl: np.ndarray, R: np.ndarray, P_pose: np.ndarray
) -> np.ndarray:
    """Σ_W = R_wl Σ_L R_wlᵀ + J P Jᵀ with J = [-R [p_I]×, I], P_pose the 6×6 (rot, pos) state covariance.

    With R = R̂ Exp(δθ), p_W = R p_I + t moves by -R [p_I]× δθ + δt: the rotation term is
    R [p_I]× Σ_θ [p_I]×ᵀ Rᵀ (plus the θ–t cross terms), not [p_I]× Σ_θ [p_I]×ᵀ as published.
    """
    J = np.empty((len(points_imu), 3, 6))
    J[:, :, :3] = -R @ so3.hat(points_imu)
    J[:, :, 3:] = np.eye(3)
    return rotate_covariance(R_wl, cov_lidar) + J @ P_pose @ np.swapaxes(J, 1, 2)


class PointNoise:
    """Variance of world points along given normals, nᵀ Σ_W n, without forming Σ_W per point.

    nᵀ R_wl Σ_L R_wlᵀ n = mᵀ Σ_L m with m = R_wlᵀ n, and the pose part is h P hᵀ with
    h = [[p_I]× Rᵀ n, n]: the very row the update uses as its Jacobian.
    """

    def __init__(
        self,
        points_imu: np.ndarray,
        cov_lidar: np.ndarray,
        R: np.ndarray,
        R_il: np.ndarray,
        P_pose: np.ndarray | None,
    ):
        self.points_imu, self.cov_lidar, self.P_pose = points_imu, cov_lidar, P_pose
        self.R, self.R_wl = R, R @ R_il

    def jacobian(self, index: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Rows ∂(nᵀ p_W)/∂(δθ, δp) = [([p_I]× Rᵀ n)ᵀ, nᵀ] (N×6)."""
        p, m = rows(self.points_imu, index), normals @ self.R
        H = np.empty((len(index), 6))
        H[:, 0] = p[:, 1] * m[:, 2] - p[:, 2] * m[:, 1]  # p × m, spelled out (np.cross is slower)
        H[:, 1] = p[:, 2] * m[:, 0] - p[:, 0] * m[:, 2]
        H[:, 2] = p[:, 0] * m[:, 1] - p[:, 1] * m[:, 0]
        H[:, 3:] = normals
        return H

    def variance(self, index: np.ndarray, normals: np.ndarray, with_pose: bool = True) -> np.ndarray:
        m = normals @ self.R_wl
        var = np.einsum("ni,ni->n", np.einsum("nij,nj->ni", rows(self.cov_lidar, index), m), m)
        if with_pose and self.P_pose is not None:
            h = self.jacobian(index, normals)
            var += np.einsum("ni,ni->n", h @ self.P_pose, h)
        return var
