"""Poses with covariance and honest quality flags."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from schemas.base import Array, Message

Vec3 = tuple[float, float, float]
QualityFlag = Literal[
    "initialising",
    "degenerate",
    "few_points",
    "high_residual",
    "diverged",
    "jump",
    "too_fast",
    "lagging",
    "extrapolated",
    "lost",
]


class PoseQuality(BaseModel):
    """Why a pose can or cannot be trusted. `ok` is False as soon as any flag is set."""

    model_config = ConfigDict(extra="forbid")

    ok: bool = True
    flags: list[QualityFlag] = Field(default_factory=list)
    matched_points: int = Field(0, ge=0)
    condition_number: float = Field(0.0, ge=0, description="of the 6×6 pose information block")
    degenerate_direction: Vec3 | None = Field(None, description="weakest translation direction, world")
    residual_rms_m: float = Field(0.0, ge=0)


class Pose(Message):
    """`T_parent_child` as position and unit quaternion (x, y, z, w); `header.frame_id` is the parent,
    `child_frame_id` the child (e.g. world ← lidar)."""

    SCHEMA = "umi3d.Pose"

    child_frame_id: str
    position: Vec3 = Field(description="m, in the parent frame")
    orientation_xyzw: tuple[float, float, float, float]
    velocity: Vec3 | None = Field(None, description="m/s, parent frame")
    covariance: Annotated[np.ndarray, Array("<f8", (6, 6))] | None = Field(
        None, description="rotation (rad) then translation (m), in the child frame"
    )
    quality: PoseQuality = Field(default_factory=PoseQuality)

    def matrix(self) -> np.ndarray:
        from scipy.spatial.transform import Rotation

        T = np.eye(4)
        T[:3, :3] = Rotation.from_quat(self.orientation_xyzw).as_matrix()
        T[:3, 3] = self.position
        return T


class GripperWidth(Message):
    """Distance between the fingers."""

    SCHEMA = "umi3d.GripperWidth"

    width_m: float = Field(ge=0)
    method: Literal["aruco", "encoder", "command", "truth"] = "aruco"
    confidence: float = Field(1.0, ge=0, le=1)


class PoseRequest(Message):
    """Ask a LIO node for a rig frame's pose at `header.stamp_ns` (e.g. an image's mid-exposure time)."""

    SCHEMA = "umi3d.PoseRequest"

    frame: Literal["imu", "lidar", "camera", "tcp"] = "camera"


class PoseReply(Message):
    """The answer to a PoseRequest, stamped with the requested time. `status`: `ok` (on the LiDAR-corrected
    trajectory), `predicted` (IMU-propagated past the last processed scan: ask again later for the
    corrected one), `not_yet` (newer than any IMU sample), `too_old` (older than the kept history),
    `initialising` (no pose yet). The pose fields (as in Pose) are set for ok and predicted;
    `oldest_ns`/`newest_ns` give the span that can be asked for now."""

    SCHEMA = "umi3d.PoseReply"

    status: Literal["ok", "predicted", "not_yet", "too_old", "initialising"]
    child_frame_id: str = ""
    position: Vec3 | None = Field(None, description="m, world")
    orientation_xyzw: tuple[float, float, float, float] | None = None
    covariance: Annotated[np.ndarray, Array("<f8", (6, 6))] | None = Field(
        None, description="rotation (rad) then translation (m), in the child frame"
    )
    quality: PoseQuality = Field(default_factory=PoseQuality)
    oldest_ns: int | None = None
    newest_ns: int | None = None
    detail: str = ""

    def pose(self) -> Pose | None:
        """The answer as a Pose message (None unless status is ok or predicted)."""
        if self.position is None or self.orientation_xyzw is None:
            return None
        return Pose(
            header=self.header,
            child_frame_id=self.child_frame_id,
            position=self.position,
            orientation_xyzw=self.orientation_xyzw,
            covariance=self.covariance,
            quality=self.quality,
        )
