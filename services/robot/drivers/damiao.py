"""An arm of Damiao motors in MIT mode on one bus (ARX L5: six joints and the gripper motor).

Each tick sends one MIT frame per motor (position, feed-forward velocity, kp, kd, no torque: we have no
dynamics model for gravity compensation yet) and each motor answers with one feedback frame. Damping
(also our emergency stop: Damiao motors have no brake) is kp = 0 with a small kd, as arx5-sdk's
`set_to_damping`. Gripper width ↔ motor angle: `angle = width / gripper_max · open_readout` (arx5-sdk).
"""

from __future__ import annotations

import can
import numpy as np

from services.robot.core import damiao_frames as df
from services.robot.core.arms import ArmSpec, arm_spec
from services.robot.core.controller import ArmFeedback
from services.robot.drivers.base import ArmDriver

DAMPING_KD = 1.0


class DamiaoArmDriver(ArmDriver):
    def __init__(self, bus: can.BusABC, arm: ArmSpec | None = None):
        super().__init__(bus, arm or arm_spec("arx_l5"))
        if len(self.arm.motors) != self.arm.dof + 1:
            raise ValueError(f"{self.arm.name}: a Damiao arm needs {self.arm.dof} joint motors and a gripper")
        self._by_master = {m.master_id: i for i, m in enumerate(self.arm.motors)}
        n = len(self.arm.motors)
        self._fb: list[df.MotorFeedback | None] = [None] * n
        self._rx = np.zeros(n, dtype=np.int64)
        self._last: list[df.MitCommand] | None = None

    def enable(self) -> None:
        for m in self.arm.motors:
            self._send(*df.special(m, df.ENABLE))

    def reset(self) -> None:
        for m in self.arm.motors:
            self._send(*df.special(m, df.CLEAR_ERROR))
        self.enable()

    def on_frame(self, msg: can.Message, rx_mono_ns: int) -> None:
        i = self._by_master.get(msg.arbitration_id)
        if i is None or len(msg.data) != 8:
            return
        self._fb[i] = df.decode_feedback(self.arm.motors[i], bytes(msg.data))
        self._rx[i] = rx_mono_ns

    def feedback(self) -> ArmFeedback | None:
        with self.lock:
            if any(f is None for f in self._fb):
                return None
            fbs: list[df.MotorFeedback] = self._fb  # type: ignore[assignment]
            faults = []
            for i, f in enumerate(fbs):
                name = "gripper" if i == self.arm.dof else f"joint{i + 1}"
                if f.fault():
                    faults.append(f"{name}_{f.fault()}")
            joints = fbs[: self.arm.dof]
            width = fbs[-1].q / self.arm.gripper_open_readout_rad * self.arm.gripper_max_m
            return ArmFeedback(
                np.array([f.q for f in joints]),
                np.array([f.dq for f in joints]),
                np.array([f.tau for f in joints]),
                float(width),
                int(self._rx.min()),
                tuple(faults),
            )

    def send_joints(self, q, dq, gripper_m: float) -> None:  # type: ignore[no-untyped-def]
        dq = np.zeros(self.arm.dof) if dq is None else dq
        g = gripper_m / self.arm.gripper_max_m * self.arm.gripper_open_readout_rad
        cmds = [
            df.MitCommand(float(q[i]), float(dq[i]), float(self.arm.kp[i]), float(self.arm.kd[i]), 0.0)
            for i in range(self.arm.dof)
        ]
        cmds.append(df.MitCommand(g, 0.0, float(self.arm.kp[-1]), float(self.arm.kd[-1]), 0.0))
        self._send_all(cmds)

    def damp(self) -> None:
        self._send_all([df.MitCommand(0.0, 0.0, 0.0, DAMPING_KD, 0.0)] * len(self.arm.motors))

    estop = damp

    def idle(self) -> None:
        # Motors answer only commands: keep asking (the last command, or damping before the first) so
        # feedback resumes by itself when a lost arm comes back.
        if self._last is None:
            self.damp()
        else:
            self._send_all(self._last)

    def _send_all(self, cmds: list[df.MitCommand]) -> None:
        self._last = cmds
        self._send_burst([df.mit_command(motor, cmd) for motor, cmd in zip(self.arm.motors, cmds)])
