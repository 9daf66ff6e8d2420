"""Typed messages of the umi3d bus (pydantic v2). Import from here: `from schemas import Imu`."""

from schemas.base import Array, Header, Message
from schemas.camera import Image
from schemas.events import EpisodeEvent, Health, StreamStats
from schemas.policy import ActionChunk, PolicyObservation
from schemas.pose import GripperWidth, Pose, PoseQuality, PoseReply, PoseRequest
from schemas.registry import SchemaError, all_schemas, lookup
from schemas.rig import RigCalibration, Transform
from schemas.robot import RobotCommand, RobotState
from schemas.sensors import Imu, PointCloud
from schemas.timing import CameraTrigger, TimeSync

__all__ = [
    "ActionChunk",
    "Array",
    "CameraTrigger",
    "EpisodeEvent",
    "GripperWidth",
    "Header",
    "Health",
    "Image",
    "Imu",
    "Message",
    "PointCloud",
    "PolicyObservation",
    "Pose",
    "PoseQuality",
    "PoseReply",
    "PoseRequest",
    "RigCalibration",
    "RobotCommand",
    "RobotState",
    "SchemaError",
    "StreamStats",
    "TimeSync",
    "Transform",
    "all_schemas",
    "lookup",
]
