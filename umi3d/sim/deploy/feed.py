"""The arm twin's true state from the bus into an `ArmTrack` (its own zenoh session, any process)."""

from __future__ import annotations

import numpy as np

from schemas import RobotState
from umi3d.geometry import so3
from umi3d.runtime import keys
from umi3d.runtime.bus import Bus, BusConfig
from umi3d.sim.deploy.track import ArmTrack


def T_of(state: RobotState) -> np.ndarray:
    return so3.T_from_pose(state.tcp_position, state.tcp_orientation_xyzw)


class ArmFeed:
    """Subscribes to `umi3d/<rig>/<node>/truth` (RobotState, rig clock) and keeps every sample."""

    def __init__(self, connect, rig: str = "wrist", node: str = "robot_twin") -> None:  # type: ignore[no-untyped-def]
        self.track = ArmTrack()
        self.key = keys.stream(rig, node, "truth")
        self.bus = Bus(BusConfig(connect=list(connect)))
        self.bus.subscribe(self.key, RobotState, self._on_state)

    def _on_state(self, state: RobotState) -> None:
        self.track.add(state.header.stamp_ns, T_of(state), state.gripper_width_m)

    def close(self) -> None:
        self.bus.close()
