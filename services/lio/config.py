from __future__ import annotations

from pydantic import Field

from services.lio.core.params import LioParams
from umi3d.runtime.service import ServiceConfig


class LioConfig(ServiceConfig):
    """Live LiDAR-inertial odometry: scans and IMU in, poses and map snippets out."""

    lio: LioParams = Field(default_factory=LioParams)
    use_imu: bool = Field(True, description="false: LiDAR-only odometry (constant-velocity prior)")
    max_lag_ms: float = Field(250.0, gt=0, description="a scan older than this when processed: lagging")
    imu_wait_ms: float = Field(200.0, ge=0, description="process a scan without full IMU cover after this")
    map_every: int = Field(1, ge=1, description="publish a map snippet every N scans")
    pose_history_s: float = Field(
        30.0, gt=0, le=600, description="how far back poses can be asked for (cmd/pose_at); memory bound"
    )
