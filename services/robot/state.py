"""RobotState from what the controller commanded and what the driver measured."""

from __future__ import annotations

import numpy as np

from schemas import Header, RobotState
from services.robot.core.controller import ArmFeedback, Controller
from umi3d.geometry import so3


def robot_state(
    controller: Controller, fb: ArmFeedback | None, stamp_ns: int, age_ms: float, seq: int, source: str
) -> RobotState:
    """`stamp_ns`: rig time of the measurement (feedback receipt − the configured observation latency)."""
    arm = controller.arm
    header = Header(stamp_ns=stamp_ns, seq=seq, frame_id="robot_base", source=source)
    if fb is None:
        T = arm.fk(controller.q_cmd)
        q = dq = tau = np.zeros(arm.dof)
        width = 0.0
    else:
        T, q, dq, tau, width = arm.fk(fb.q), fb.q, fb.dq, fb.tau, fb.gripper_m
    T_cmd = controller.commanded_tcp()
    return RobotState(
        header=header,
        joint_pos=np.asarray(q, dtype="<f8"),
        joint_vel=np.asarray(dq, dtype="<f8"),
        joint_effort=np.asarray(tau, dtype="<f8"),
        tcp_position=tuple(float(v) for v in T[:3, 3]),  # type: ignore[arg-type]
        tcp_orientation_xyzw=so3.quat_from_R(T[:3, :3]),
        gripper_width_m=float(width),
        mode=controller.mode,
        feedback_age_ms=float(age_ms),
        faults=list(controller.faults),
        joint_cmd=np.asarray(controller.q_cmd, dtype="<f8"),
        tcp_cmd_position=tuple(float(v) for v in T_cmd[:3, 3]),  # type: ignore[arg-type]
        tcp_cmd_orientation_xyzw=so3.quat_from_R(T_cmd[:3, :3]),
        gripper_cmd_m=float(controller.gripper_cmd),
    )
