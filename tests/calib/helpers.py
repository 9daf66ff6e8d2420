"""Helpers of the calibration tests: the real data folder, a synthetic 185° lens, synthetic views."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.fixtures.shared_data import SHARED_DATA
from umi3d.geometry import so3
from umi3d.geometry.camera import KannalaBrandt

# The UMI-3D lens (official-umi3d.md §3.6, fx ≠ fy) as the truth of synthetic tests.
UMI3D_LENS = KannalaBrandt(396.11, 395.18, 668.36, 477.48, (-0.01743796, 0.0082378, -0.01465171, 0.00525416))


def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.fail(f"real test data missing: {SHARED_DATA} (the shared data folder next to the repo)")
    return SHARED_DATA


def board_facing_camera(rng: np.random.Generator, centre_deg: float, distance_m: float, tilt_deg: float):
    """T_cam_board: board centre `centre_deg` off-axis, its printed face turned to the camera ± tilt."""
    phi = rng.uniform(-np.pi, np.pi)
    t = np.radians(centre_deg)
    direction = np.array([np.sin(t) * np.cos(phi), np.sin(t) * np.sin(phi), np.cos(t)])
    tilt = so3.exp(rng.normal(size=3) * np.radians(tilt_deg) / np.sqrt(3))
    z = tilt @ -direction  # board normal points back at the camera
    x = np.cross(rng.normal(size=3), z)
    x /= np.linalg.norm(x)
    return so3.make_T(np.column_stack([x, np.cross(z, x), z]), direction * distance_m)


def synthetic_views(
    camera: KannalaBrandt, board_points: np.ndarray, n: int, seed: int, noise_px: float = 0.2
):
    """`n` views (T_cam_board, pixels) of a centred board spread over the whole field, some past 90°."""
    rng = np.random.default_rng(seed)
    centred = board_points - board_points.mean(axis=0)
    views = []
    while len(views) < n:
        # sqrt: more views near the edge of the field, where the distortion is constrained
        T = board_facing_camera(rng, 88 * np.sqrt(rng.uniform()), rng.uniform(0.35, 0.8), 35)
        uv, valid = camera.project(so3.transform_points(T, centred))
        if valid.all() and camera.in_image(uv, margin_px=5).all():
            views.append((T, uv + rng.normal(0, noise_px, uv.shape)))
    return centred, views


def board_cloud(
    T_lidar_board: np.ndarray,
    board,
    n_rays: int,
    seed: int,
    noise_m: float = 0.002,
    wall_behind_m: float = 0.6,
) -> np.ndarray:
    """A static LiDAR cloud (LiDAR frame) of the hole board with a wall `wall_behind_m` behind it:
    rays aimed at the board's surroundings, range noise along each ray."""
    rng = np.random.default_rng(seed)
    T_board_lidar = so3.inv_T(T_lidar_board)
    origin = T_board_lidar[:3, 3]
    # Aim at random targets on a 1.6× board-sized patch: the board, its holes, and the wall around it.
    target = np.column_stack(
        [
            rng.uniform(-0.8, 0.8, n_rays) * board.width_m,
            rng.uniform(-0.8, 0.8, n_rays) * board.height_m,
            np.zeros(n_rays),
        ]
    )
    d = target - origin
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    s_board = -origin[2] / d[:, 2]
    hit = origin + s_board[:, None] * d
    on_board = (np.abs(hit[:, 0]) <= board.width_m / 2) & (np.abs(hit[:, 1]) <= board.height_m / 2)
    for cx, cy, _ in board.hole_centres():
        on_board &= np.hypot(hit[:, 0] - cx, hit[:, 1] - cy) > board.hole_radius_m
    s_wall = (-wall_behind_m - origin[2]) / d[:, 2]
    s = np.where(on_board, s_board, s_wall) + rng.normal(0, noise_m, n_rays)
    return so3.transform_points(T_lidar_board, origin + s[:, None] * d)


# A rig like the simulated one: camera 6 cm ahead and 4 cm below the LiDAR, looking 32° above LiDAR x.
R_CAM_LIDAR = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])  # camera z = LiDAR x
T_CAM_LIDAR = so3.make_T(
    so3.exp(np.array([np.radians(-32.0), 0.0, 0.0])) @ R_CAM_LIDAR, [0.003, -0.066, -0.031]
)


def board_poses_lidar(n: int, seed: int, parallel: bool = False) -> list[np.ndarray]:
    """T_lidar_board for `n` poses 0.9–1.4 m in front of the rig, facing it, turned left/right/up."""
    rng = np.random.default_rng(seed)
    poses = []
    for i in range(n):
        yaw = 0.0 if parallel else np.radians([-35, 35, 0, -20, 20, 10, -10, 30][i % 8] + rng.normal(0, 3))
        pitch = 0.0 if parallel else np.radians(rng.uniform(-15, 15))
        centre = np.array([rng.uniform(0.9, 1.4), rng.uniform(-0.3, 0.3), rng.uniform(0.3, 0.7)])
        # Board frame: z towards the rig (−LiDAR x), x to the rig's right (−LiDAR y), y up.
        R0 = np.column_stack([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
        R = so3.exp(np.array([0.0, 0.0, yaw])) @ so3.exp(np.array([0.0, pitch, 0.0])) @ R0
        poses.append(so3.make_T(R, centre))
    return poses
