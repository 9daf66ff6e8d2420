"""The robot controller, one tick at a time: inputs in, one joint command out. No bus, no CAN, no clock.

    tick(now):  feedback age → arm lost?     arm-reported faults / joints past limits → fault (latched)
                estop / damping              → pass through to the driver
                watchdog (policy stream)     → hold (or damp) when chunks stop
                target = trajectory(now)     → workspace box → table height → IK (seed: last command)
                                             → joint-velocity clip → joints + gripper to the driver

Modes: idle (no feedback yet), tracking, holding, damping, estop (latched until reset), fault (latched
until reset; `arm_lost` clears itself when feedback returns). After any of damping/estop/fault/loss the
commanded state is re-synchronised to the measured joints, so nothing jumps.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from schemas import ActionChunk, RobotCommand
from services.robot.core.arms import ArmSpec
from services.robot.core.ensemble import TemporalEnsembler
from services.robot.core.execution import ChunkExecutor, ExecutionSettings
from services.robot.core.ik import IkResult, IkSolver
from services.robot.core.safety import (
    Rejected,
    SafetyLimits,
    check_chunk,
    check_gripper,
    check_joints,
    check_pose,
    clamp_table,
    clamp_workspace,
    joints_out_of_limits,
    limit_joint_step,
)
from services.robot.core.trajectory import PoseTrajectory, ScalarTrajectory
from umi3d.geometry.so3 import make_T

Mode = Literal["idle", "tracking", "holding", "damping", "estop", "fault"]


@dataclass(frozen=True)
class ArmFeedback:
    """What a driver measured. `stamp_mono_ns`: receive time of the oldest frame in this joint vector."""

    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    gripper_m: float
    stamp_mono_ns: int
    faults: tuple[str, ...] = ()


@dataclass(frozen=True)
class ArmOutput:
    """What the driver must do this tick."""

    kind: Literal["none", "joints", "damp", "estop"]
    q: np.ndarray | None = None
    dq: np.ndarray | None = None  # feed-forward joint velocity, rad/s
    gripper_m: float = 0.0


@dataclass(frozen=True)
class ControllerSettings:
    execution: ExecutionSettings = field(default_factory=ExecutionSettings)
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    period_ns: int = 5_000_000
    watchdog_ns: int = 200_000_000
    watchdog_action: Literal["hold", "damp"] = "hold"
    arm_loss_ns: int = 50_000_000
    max_chunk_age_ns: int = 1_000_000_000
    ensemble_k: float | None = None  # None: receding horizon only (UMI); a number: ACT ensembling
    joint_move_speed: float = 0.5  # rad/s, for RobotCommand kind=joints
    # IK iterations per tick. Warm-started on a moving target the solver converges in 1-3; a target out
    # of reach would take all 50 (3.7 ms of a 5 ms tick on one core), and a loop that never sleeps
    # starves the process's CAN reader of the GIL: the arm looks lost while it answers on time.
    servo_ik_iterations: int = 10


class Controller:
    def __init__(
        self, arm: ArmSpec, settings: ControllerSettings, reject: Callable[[str, str], None] | None = None
    ):
        self.arm, self.settings = arm, settings
        self._reject = reject or (lambda reason, detail: None)
        ensembler = TemporalEnsembler(settings.ensemble_k) if settings.ensemble_k is not None else None
        self.executor = ChunkExecutor(settings.execution, ensembler)
        self.ik = IkSolver(arm)
        self.mode: Mode = "idle"
        self.faults: list[str] = []
        self.counts: Counter[str] = Counter()  # clamps, drops, watchdog trips: health values
        self.q_cmd = arm.q_home.copy()
        self.gripper_cmd = 0.0
        self.pose = PoseTrajectory.hold(0, arm.fk(self.q_cmd))
        self.grip = ScalarTrajectory.hold(0, 0.0)
        self.obs_to_command_ns: int | None = None
        self.last_ik: IkResult | None = None  # the servo's last solve (iterations, errors)
        self._source: Literal["none", "policy", "tcp", "joints"] = "none"
        self._joint_target: np.ndarray | None = None
        self._last_input_ns = 0
        self._last_tick_ns: int | None = None
        self._fb: ArmFeedback | None = None
        self._lost = False
        self._stale_ticks = 0
        self._pending_obs_ns: int | None = None
        self._ik_seed: np.ndarray | None = None  # an unconverged solve to continue from

    # -- inputs -------------------------------------------------------------------------------------------

    def on_chunk(self, chunk: ActionChunk, now_ns: int) -> bool:
        """Schedule a policy chunk. False (and counted by reason) if refused."""
        # Decoded arrays are read-only views of the received bytes: own copies from here on.
        stamps = np.array(chunk.stamps_ns, dtype=np.int64)
        pos, rot = np.array(chunk.eef_pos, dtype=float), np.array(chunk.eef_rot_axis_angle, dtype=float)
        grip = np.array(chunk.gripper_width, dtype=float)
        try:
            self._ready_for_motion()
            check_chunk(
                stamps,
                chunk.obs_stamp_ns,
                pos,
                rot,
                grip,
                self.arm,
                self.settings.limits,
                now_ns,
                self.settings.max_chunk_age_ns,
            )
        except Rejected as e:
            self._reject(e.reason, e.detail)
            return False
        if self.mode == "damping":
            self._resync(now_ns)
        grip = np.clip(grip, 0.0, self.arm.gripper_max_m)
        plan = self.executor.plan(now_ns, stamps, pos, rot, grip, self.pose, self.grip)
        self.pose, self.grip = plan.pose, plan.gripper
        self.counts["actions_dropped"] += plan.dropped
        self.counts["over_budget"] += int(plan.over_budget)
        self.counts["chunks"] += 1
        self._start_motion("policy", now_ns)
        self._pending_obs_ns = chunk.obs_stamp_ns
        return True

    def on_command(self, cmd: RobotCommand, now_ns: int) -> bool:
        try:
            if cmd.kind == "estop":
                self.mode = "estop"
                return True
            if cmd.kind == "reset":
                if self._fb is None:
                    raise Rejected("not_ready", "no feedback from the arm")
                self.faults = []
                self._resync(now_ns)
                return True
            self._ready_for_motion()
            if cmd.kind == "damp":
                self.mode = "damping"
            elif cmd.kind == "hold":
                self._resync_to_command(now_ns)
            elif cmd.kind == "joints":
                q = np.asarray(cmd.joint_pos, dtype=float) if cmd.joint_pos is not None else np.zeros(0)
                check_joints(q, self.arm)
                self._command_gripper(cmd, now_ns)
                self._joint_target = q
                self._start_motion("joints", now_ns)
            elif cmd.kind == "tcp":
                if cmd.tcp_position is None or cmd.tcp_orientation_xyzw is None:
                    raise Rejected("shape", "tcp command without position and orientation")
                p, quat = np.array(cmd.tcp_position), np.array(cmd.tcp_orientation_xyzw)
                check_pose(p, quat, self.settings.limits)
                self._command_gripper(cmd, now_ns)
                if self.mode == "damping":
                    self._resync(now_ns)
                e = self.settings.execution
                R = Rotation.from_quat(quat).as_matrix()
                self.pose = self.pose.replace_after(
                    now_ns, np.array([now_ns + 1]), p[None], R[None], e.max_pos_speed / 2, e.max_rot_speed / 2
                )
                self._start_motion("tcp", now_ns)
            return True
        except Rejected as e:
            self._reject(e.reason, e.detail)
            return False

    # -- the loop -----------------------------------------------------------------------------------------

    def tick(self, now_ns: int, now_mono_ns: int, fb: ArmFeedback | None) -> ArmOutput:
        if fb is not None:
            self._fb = fb
        fb = self._fb
        if fb is None:
            return ArmOutput("none")
        # Arm loss from the age of the feedback itself, never from the bus reporting it is up. Two ticks
        # in a row, so one stall of this process (the feedback thread starved with it) is not a loss.
        stale = now_mono_ns - fb.stamp_mono_ns > self.settings.arm_loss_ns
        self._stale_ticks = self._stale_ticks + 1 if stale else 0
        if self._stale_ticks >= 2:
            if not self._lost:
                self._lost = True
                self.counts["arm_lost"] += 1
                self._set_fault("arm_lost")
            return ArmOutput("none")
        if (
            self._lost and not stale
        ):  # feedback is back: hold where the arm is, unless something else is latched
            self._lost = False
            self.faults.remove("arm_lost")
            if self.mode == "fault" and not self.faults:
                self._resync(now_ns)
        if self.mode == "idle":
            self._resync(now_ns)
        for fault in fb.faults:
            self._set_fault(fault)
        for j in joints_out_of_limits(fb.q, self.arm, self.settings.limits):
            self._set_fault(f"joint{j + 1}_limit_violation")
        if self.mode == "estop":
            return ArmOutput("estop")
        if self.mode == "damping":
            return ArmOutput("damp")
        if self.mode == "fault":
            return ArmOutput("joints", self.q_cmd, np.zeros(self.arm.dof), self.gripper_cmd)
        self._watchdog(now_ns)
        return self._servo(now_ns)

    def commanded_tcp(self) -> np.ndarray:
        return self.arm.fk(self.q_cmd)

    # -- internals ----------------------------------------------------------------------------------------

    def _servo(self, now_ns: int) -> ArmOutput:
        s = self.settings
        dt_s = s.period_ns / 1e9
        if self._last_tick_ns is not None:
            dt_s = min(max(now_ns - self._last_tick_ns, 0) / 1e9, 3 * s.period_ns / 1e9)
        self._last_tick_ns = now_ns
        self.gripper_cmd = self.grip.at(now_ns)
        if self._source == "joints" and self._joint_target is not None:
            step = s.joint_move_speed * dt_s
            q = self.q_cmd + np.clip(self._joint_target - self.q_cmd, -step, step)
            if np.allclose(q, self._joint_target, atol=1e-6):
                self._joint_target = None
                self._source = "none"
                self.pose = PoseTrajectory.hold(now_ns, self.arm.fk(q))
        else:
            T, boxed = clamp_workspace(self.pose.at(now_ns), s.limits)
            T, lifted = clamp_table(T, self.gripper_cmd, s.limits)
            self.counts["workspace_clamp"] += int(boxed)
            self.counts["table_clamp"] += int(lifted)
            seed = self.q_cmd if self._ik_seed is None else self._ik_seed
            result = self.last_ik = self.ik.solve(T, seed, s.servo_ik_iterations)
            # Unconverged within the budget: hold, and go on from where the solver got to next tick, so
            # a far but reachable target still converges (over a few ticks) and only the out-of-reach
            # one keeps being refused.
            self._ik_seed = None if result.ok else result.q
            if not result.ok:
                self._reject(
                    "ik_failed",
                    f"{result.position_error_m * 1000:.1f} mm, "
                    f"{np.degrees(result.rotation_error_rad):.1f}° from target",
                )
                q = self.q_cmd
            else:
                q = result.q
        q, clipped = limit_joint_step(q, self.q_cmd, self.arm, dt_s, s.limits)
        self.counts["joint_velocity_clamp"] += int(clipped)
        dq = (q - self.q_cmd) / dt_s if dt_s > 0 else np.zeros(self.arm.dof)
        self.q_cmd = q
        moving = self._source != "none" and (self._joint_target is not None or now_ns < self.pose.end_ns)
        self.mode = "tracking" if moving else "holding"
        if self._pending_obs_ns is not None:
            self.obs_to_command_ns = now_ns - self._pending_obs_ns
            self._pending_obs_ns = None
        return ArmOutput("joints", q, dq, self.gripper_cmd)

    def _watchdog(self, now_ns: int) -> None:
        if self._source != "policy" or now_ns - self._last_input_ns <= self.settings.watchdog_ns:
            return
        self.counts["watchdog_trips"] += 1
        self._source = "none"
        if self.settings.watchdog_action == "damp":
            self.mode = "damping"
        else:
            self._resync_to_command(now_ns)

    def _ready_for_motion(self) -> None:
        if self.mode == "estop":
            raise Rejected("estopped", "emergency stop is latched; send reset")
        if self.mode == "fault":
            raise Rejected("fault", ", ".join(self.faults) or "fault latched; send reset")
        if self.mode == "idle" or self._fb is None:
            raise Rejected("not_ready", "no feedback from the arm yet")

    def _start_motion(self, source: Literal["policy", "tcp", "joints"], now_ns: int) -> None:
        self._source = source
        self._last_input_ns = now_ns
        if source != "joints":
            self._joint_target = None
        self.mode = "tracking"

    def _command_gripper(self, cmd: RobotCommand, now_ns: int) -> None:
        if cmd.gripper_width_m is None:
            return
        check_gripper(cmd.gripper_width_m, self.arm)
        w = float(np.clip(cmd.gripper_width_m, 0.0, self.arm.gripper_max_m))
        self.grip = self.grip.replace_after(
            now_ns, np.array([now_ns + 1]), np.array([w]), self.settings.execution.max_gripper_speed
        )

    def _set_fault(self, fault: str) -> None:
        if fault not in self.faults:
            self.faults.append(fault)
            self.counts["faults"] += 1
        if self.mode != "estop":
            self.mode = "fault"

    def _resync(self, now_ns: int) -> None:
        """Commanded state := measured state, holding."""
        assert self._fb is not None
        self.q_cmd = np.clip(self._fb.q, self.arm.q_min, self.arm.q_max)
        self.gripper_cmd = self._fb.gripper_m
        self._resync_to_command(now_ns)
        if self.executor.ensembler is not None:
            self.executor.ensembler.clear()

    def _resync_to_command(self, now_ns: int) -> None:
        """Hold the last command: the trajectory collapses to the commanded pose now."""
        self.pose = PoseTrajectory.hold(now_ns, self.arm.fk(self.q_cmd))
        self.grip = ScalarTrajectory.hold(now_ns, self.gripper_cmd)
        self._source, self._joint_target, self._ik_seed = "none", None, None
        self._last_tick_ns = None
        self.mode = "holding"


def tcp_matrix(position: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    return make_T(Rotation.from_rotvec(rotvec).as_matrix(), position)
