"""Every tunable of the estimator, with units. Defaults are tuned for a handheld MID-360 indoors.

Noise values follow the HKU convention (FAST-LIO, VoxelMap, UMI-3D): the IMU "covariances" are
per-sample discrete variances, and the propagation scales them by dt² (lio.md §1.2), so published values
carry over unchanged.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class LioParams(BaseModel):
    """LiDAR-inertial odometry settings (nested as `lio:` in the service config)."""

    model_config = ConfigDict(extra="forbid")

    # IMU initialisation from a static start.
    init_duration_s: float = Field(0.5, gt=0, le=10, description="static IMU window used for initialisation")
    init_max_gyro_rad_s: float = Field(0.05, gt=0, description="refuse to start if mean |ω| exceeds this")
    init_max_acc_std_m_s2: float = Field(0.3, gt=0, description="refuse to start if acc std exceeds this")
    gravity_m_s2: float = Field(9.81, gt=9, lt=10.5, description="|g| used for the world frame")

    # IMU noise (per-sample variances, dt² convention). The MID-360's ICM-40609 datasheet densities at
    # 200 Hz (gyro 4.5 mdps/√Hz, acc 100 µg/√Hz; σ_c²·rate) times 10 for vibration and model error.
    # The HKU values (acc 0.1–0.8) are 50–400× looser: harmless in a room, but in a corridor they let
    # LiDAR noise steer the velocity through the filter's correlations (0.84 m vs 0.12 m drift in 10 s).
    acc_cov: float = Field(2e-3, gt=0, description="accelerometer noise, (m/s²)²")
    gyr_cov: float = Field(1.2e-5, gt=0, description="gyroscope noise, (rad/s)²")
    b_acc_cov: float = Field(8e-5, gt=0, description="accelerometer bias random walk, (m/s²)²")
    b_gyr_cov: float = Field(8e-7, gt=0, description="gyroscope bias random walk, (rad/s)²")
    estimate_extrinsic: bool = Field(False, description="estimate T_imu_lidar online (IKFoM-style)")

    # Scan preprocessing.
    min_range_m: float = Field(0.3, ge=0, description="drop returns closer than this (gripper, hand)")
    max_range_m: float = Field(40.0, gt=0, description="drop returns farther than this")
    # 0.1 m / 4000 points (was 0.15 m / 3000): sim room seed 1 ATE 1.03 -> 0.79 mm, corridor seed 0 worst
    # 10 s drift 0.46 -> 0.22 m, for ~15-20 % more CPU per scan (still below KISS-ICP's).
    downsample_m: float = Field(0.1, gt=0, description="voxel-grid filter before matching")
    max_points: int = Field(4000, ge=100, description="cap on points per scan after downsampling")

    # Point noise model (VoxelMap eq. 1).
    range_std_m: float = Field(0.02, gt=0, description="1σ ranging error (MID-360: 2 cm)")
    # The datasheet bounds the MID-360's angular precision by 0.15°; Voxel-SLAM's mid360.yaml uses 0.05°
    # (beam_err). Modelling the bound made the sim corridor worse (worst 10 s, 8-seed mean over three voxel
    # grids: 1.15 / 0.85 / 0.68 m at 0.15°, 0.79 / 0.62 / 0.48 m at 0.05°).
    bearing_std_deg: float = Field(0.05, gt=0, description="1σ bearing error (MID-360: < 0.15°)")

    # Voxel-plane map.
    voxel_size_m: float = Field(0.4, gt=0, description="root voxel edge; layer l has edge size/2^l")
    max_layer: int = Field(2, ge=0, le=4, description="deepest octree layer")
    min_plane_points: int = Field(8, ge=4, description="points needed before a voxel fits a plane")
    plane_max_eigen_m2: float = Field(0.0009, gt=0, description="plane iff λ_min of the scatter is below")
    plane_min_ratio: float = Field(6.0, ge=1, description="…and λ_mid / λ_min is at least this")
    map_radius_m: float = Field(
        60.0, gt=0, description="keep the map within this (per axis) of the rig; farther voxels are evicted"
    )
    max_points_per_voxel: int = Field(100, ge=10, description="freeze a plane after this many points")
    refit_every: int = Field(5, ge=1, description="refit a plane after this many new points")

    # Iterated update.
    max_iterations: int = Field(5, ge=1, le=20)
    converge_rot_deg: float = Field(0.01, gt=0, description="stop when the rotation step is below")
    converge_pos_m: float = Field(1.5e-4, gt=0, description="stop when the translation step is below")
    rematch_m: float = Field(0.01, gt=0, description="re-associate after converging if moved more than this")
    rematch_deg: float = Field(0.2, gt=0, description="… or rotated more than this")
    gate_sigma: float = Field(3.0, gt=0, description="Mahalanobis gate on point-to-plane residuals")
    min_residual_var_m2: float = Field(1e-4, ge=0, description="variance floor on each residual")

    # Zero-velocity updates (zupt.py): v = 0 while both the IMU and the LiDAR say the rig is still.
    zupt: bool = Field(True, description="apply zero-velocity updates at detected rest")
    zupt_window_s: float = Field(0.5, gt=0, le=5, description="how long the rig must be still")
    zupt_max_acc_m_s2: float = Field(0.05, gt=0, description="limit on 50 ms means of world acceleration")
    # A constant offset of the mean is tolerated up to 0.03 m/s²: at rest, a 1-3 mrad pitch error of the
    # LiDAR map reads as 0.01-0.03 m/s² (sim corridor); a slow start shows as a change across the window.
    zupt_max_mean_acc_m_s2: float = Field(0.03, gt=0, description="limit on the window's mean world accel.")
    zupt_max_acc_change_m_s2: float = Field(
        0.01, gt=0, description="limit on the mean world acceleration's change from first to second half"
    )
    zupt_max_gyro_rad_s: float = Field(0.02, gt=0, description="limit on 50 ms means of the body rate")
    zupt_max_motion_m: float = Field(0.003, gt=0, description="LiDAR-observed displacement in the window")
    zupt_max_rot_deg: float = Field(0.1, gt=0, description="LiDAR-observed rotation in the window")
    remove_zupt_drift: bool = Field(True, description="offline: take back the axial drift ZUPTs reveal")
    zupt_vel_std_m_s: float = Field(0.01, gt=0, description="1σ of the v = 0 measurement, per scan")

    # Quality flags.
    min_matched_points: int = Field(50, ge=1, description="fewer matches: few_points")
    degenerate_min_eig: float = Field(20.0, gt=0, description="λ_min of Σ n nᵀ below this: degenerate")
    project_degenerate: bool = Field(True, description="no LiDAR update along unobservable directions")
    remap_max_ratio: float = Field(10.0, gt=0, description="unobservable: info ≤ this × plane-noise info")
    degenerate_acc_std_m_s2: float = Field(
        0.01,
        ge=0,
        description="1σ acceleration error dead-reckoned along directions the LiDAR cannot see: the "
        "reported covariance, and the velocity variance a ZUPT starts from there (unobserved.py; g × 1 mrad "
        "of pitch error)",
    )
    max_residual_rms_m: float = Field(0.05, gt=0, description="above: high_residual")
    max_jump_m: float = Field(0.10, gt=0, description="update correction above this: jump")
    max_jump_deg: float = Field(5.0, gt=0, description="update rotation correction above this: jump")
    max_speed_m_s: float = Field(6.0, gt=0, description="faster than a hand can move: too_fast")
    max_gyro_rad_s: float = Field(20.0, gt=0, description="faster rotation: too_fast")

    # LiDAR-only mode (no IMU): constant-velocity prior.
    lidar_only_rot_std_rad: float = Field(0.05, gt=0, description="prior 1σ on the predicted rotation")
    lidar_only_pos_std_m: float = Field(0.1, gt=0, description="prior 1σ on the predicted position")
