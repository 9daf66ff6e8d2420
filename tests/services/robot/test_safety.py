"""Every clamp and every rejection, on the pure controller (each tick fed the feedback it commanded)."""

from __future__ import annotations

import time
from collections import Counter

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from schemas import ActionChunk, Header, RobotCommand
from services.robot.core.arms import arm_spec
from services.robot.core.controller import ArmFeedback, Controller, ControllerSettings
from services.robot.core.safety import SafetyLimits

MS = 1_000_000


class Bench:
    """Controller + a perfect arm: measured = last commanded. Time is ours to step."""

    def __init__(self, settings: ControllerSettings | None = None):
        self.arm = arm_spec("piper")
        self.rejected: Counter[str] = Counter()
        self.ctl = Controller(
            self.arm, settings or ControllerSettings(), lambda r, d: self.rejected.update([r])
        )
        self.now = 1_700_000_000_000_000_000
        self.mono = 10**12
        self.q = self.arm.q_home.copy()
        self.tick()

    def tick(self, n: int = 1, fresh: bool = True):  # type: ignore[no-untyped-def]
        out = None
        for _ in range(n):
            self.now += 5 * MS
            self.mono += 5 * MS
            fb = ArmFeedback(self.q.copy(), np.zeros(6), np.zeros(6), 0.0, self.mono) if fresh else None
            out = self.ctl.tick(self.now, self.mono, fb)
            if out.kind == "joints" and out.q is not None:
                self.q = out.q.copy()
        return out

    def chunk(self, pos, rot=None, grip=None, stamps=None, obs=None, k=8):  # type: ignore[no-untyped-def]
        obs = self.now if obs is None else obs
        stamps = obs + np.arange(k, dtype=np.int64) * 50 * MS if stamps is None else stamps
        R0 = Rotation.from_matrix(self.arm.fk(self.arm.q_home)[:3, :3]).as_rotvec()
        return ActionChunk(
            header=Header(stamp_ns=obs),
            obs_stamp_ns=obs,
            stamps_ns=stamps,
            eef_pos=np.broadcast_to(np.asarray(pos, float), (k, 3)).copy(),
            eef_rot_axis_angle=np.broadcast_to(R0 if rot is None else rot, (k, 3)).copy(),
            gripper_width=np.full(k, 0.03) if grip is None else grip,
        )


def home_pos(b: Bench) -> np.ndarray:
    return b.arm.fk(b.arm.q_home)[:3, 3]


@pytest.mark.parametrize(
    ("reason", "mutate"),
    [
        ("nan", lambda b: b.chunk(home_pos(b) + [np.nan, 0, 0])),
        ("nan", lambda b: b.chunk(home_pos(b), grip=np.full(8, np.inf))),
        ("out_of_range", lambda b: b.chunk([3.0, 0.0, 0.2])),
        ("out_of_range", lambda b: b.chunk(home_pos(b), grip=np.full(8, 0.5))),
        ("out_of_range", lambda b: b.chunk(home_pos(b), rot=np.array([10.0, 0, 0]))),
        ("bad_stamps", lambda b: b.chunk(home_pos(b), stamps=b.now + np.zeros(8, np.int64))),
        (
            "bad_stamps",
            lambda b: b.chunk(home_pos(b), stamps=b.now - 10**9 + np.arange(8) * 50 * MS, obs=b.now),
        ),
        ("stale", lambda b: b.chunk(home_pos(b), obs=b.now - 5 * 10**9)),
    ],
)
def test_bad_chunks_are_rejected_with_a_reason(reason, mutate):
    b = Bench()
    q_before = b.q.copy()
    assert not b.ctl.on_chunk(mutate(b), b.now)
    assert b.rejected[reason] == 1
    b.tick(20)
    assert np.allclose(b.q, q_before) and b.ctl.mode == "holding"


def test_shape_mismatch_is_rejected():
    b = Bench()
    c = b.chunk(home_pos(b))
    bad = c.model_copy(update={"gripper_width": np.zeros(3)})
    assert not b.ctl.on_chunk(bad, b.now) and b.rejected["shape"] == 1


@pytest.mark.parametrize(
    ("reason", "cmd"),
    [
        ("nan", RobotCommand(header=Header(stamp_ns=0), kind="joints", joint_pos=np.full(6, np.nan))),
        ("out_of_range", RobotCommand(header=Header(stamp_ns=0), kind="joints", joint_pos=np.full(6, 3.0))),
        ("shape", RobotCommand(header=Header(stamp_ns=0), kind="joints", joint_pos=np.zeros(4))),
        (
            "out_of_range",
            RobotCommand(
                header=Header(stamp_ns=0),
                kind="tcp",
                tcp_position=(0.3, 0, 0.2),
                tcp_orientation_xyzw=(0, 0, 0, 2.0),
            ),
        ),
        (
            "nan",
            RobotCommand(
                header=Header(stamp_ns=0),
                kind="tcp",
                tcp_position=(np.inf, 0, 0.2),
                tcp_orientation_xyzw=(0, 0, 0, 1.0),
            ),
        ),
        ("out_of_range", RobotCommand(header=Header(stamp_ns=0), kind="hold", gripper_width_m=0.2)),
    ],
)
def test_bad_commands_are_rejected_with_a_reason(reason, cmd):
    b = Bench()
    accepted = b.ctl.on_command(cmd, b.now)
    if cmd.kind == "hold":  # hold ignores the gripper field; a joints command with it must not
        cmd = cmd.model_copy(update={"kind": "joints", "joint_pos": b.arm.q_home})
        accepted = b.ctl.on_command(cmd, b.now)
    assert not accepted and b.rejected[reason] == 1


def test_workspace_box_clamps_before_ik():
    limits = SafetyLimits(box_max_m=(0.65, 0.45, 0.25))
    b = Bench(ControllerSettings(limits=limits))
    target = home_pos(b) + [0.0, 0.0, 0.2]  # above the box top
    assert b.ctl.on_chunk(b.chunk(target, stamps=b.now + 200 * MS + np.arange(8) * 50 * MS), b.now)
    b.tick(200)
    z = b.arm.fk(b.q)[2, 3]
    assert z == pytest.approx(0.25, abs=1e-3) and b.ctl.counts["workspace_clamp"] > 0


def test_table_height_lifts_the_fingers():
    limits = SafetyLimits(box_min_m=(0.05, -0.45, -0.5), table_z_m=0.1)
    b = Bench(ControllerSettings(limits=limits))
    target = home_pos(b).copy()
    target[2] = 0.05  # fingertips would go 5 cm into the table
    assert b.ctl.on_chunk(b.chunk(target, grip=np.full(8, 0.06)), b.now)
    b.tick(200)
    T = b.arm.fk(b.q)
    hw, ht = b.ctl.gripper_cmd / 2, limits.finger_thickness_m / 2
    keypoints = np.array([[sx * hw, sy * ht, 0] for sx in (-1, 1) for sy in (-1, 1)])
    z = (keypoints @ T[:3, :3].T + T[:3, 3])[:, 2]
    assert z.min() == pytest.approx(0.1, abs=1e-3) and b.ctl.counts["table_clamp"] > 0


def test_joint_velocity_is_limited_after_ik():
    b = Bench(ControllerSettings(limits=SafetyLimits(joint_vel_scale=0.1)))
    cmd = RobotCommand(
        header=Header(stamp_ns=0),
        kind="tcp",
        tcp_position=tuple(home_pos(b) + [0, 0.15, 0]),
        tcp_orientation_xyzw=tuple(Rotation.from_matrix(b.arm.fk(b.arm.q_home)[:3, :3]).as_quat()),
    )
    assert b.ctl.on_command(cmd, b.now)
    steps = []
    for _ in range(100):
        q0 = b.q.copy()
        b.tick()
        steps.append(np.abs(b.q - q0))
    max_step = b.arm.qd_max * 0.1 * 0.005
    assert np.all(np.array(steps) <= max_step + 1e-9) and b.ctl.counts["joint_velocity_clamp"] > 0


def test_unreachable_target_counts_ik_failure_and_holds():
    b = Bench(ControllerSettings(limits=SafetyLimits(box_max_m=(1.0, 1.0, 1.0)), watchdog_ns=10 * 10**9))
    assert b.ctl.on_chunk(b.chunk([0.95, 0.0, 0.9]), b.now)  # in the box, out of the Piper's reach
    steps = []
    for _ in range(600):
        q0 = b.q.copy()
        b.tick()
        steps.append(np.max(np.abs(b.q - q0)))
    assert b.rejected["ik_failed"] > 0
    assert np.linalg.norm(b.arm.fk(b.q)[:3, 3] - [0.95, 0, 0.9]) > 0.2  # stopped at the edge of reach
    assert max(steps) <= b.arm.qd_max.max() * 0.8 * 0.005 + 1e-9  # never a jump
    # Each tick spends at most its IK budget on the hopeless target (50 iterations would fill the tick).
    assert b.ctl.last_ik is not None and b.ctl.last_ik.iterations == b.ctl.settings.servo_ik_iterations


def test_far_reachable_target_converges_across_ticks_within_the_ik_budget():
    # A 1-iteration budget cannot reach a target 10 cm away in one tick; the next tick goes on from where
    # the solver got to, so the arm still gets there instead of holding forever.
    b = Bench(ControllerSettings(servo_ik_iterations=1, watchdog_ns=10 * 10**9))
    target = home_pos(b) + [0.0, 0.1, -0.05]
    stamps = b.now + np.array([0, 1], dtype=np.int64) * MS  # a step: the whole move at once
    assert b.ctl.on_chunk(b.chunk(target, stamps=stamps, k=2), b.now)
    for _ in range(400):
        b.tick()
    assert b.rejected["ik_failed"] > 0  # the budget did bite
    assert np.linalg.norm(b.arm.fk(b.q)[:3, 3] - target) < 1e-3
    assert b.ctl.last_ik is not None and b.ctl.last_ik.ok


def test_watchdog_holds_within_its_timeout():
    b = Bench(ControllerSettings(watchdog_ns=200 * MS))
    far = home_pos(b) + [0.0, 0.1, 0.0]
    stamps = b.now + np.arange(40, dtype=np.int64) * 50 * MS  # a 2 s chunk, then silence
    assert b.ctl.on_chunk(b.chunk(far, stamps=stamps, k=40), b.now)
    b.tick(39)  # 195 ms
    assert b.ctl.mode == "tracking"
    b.tick(2)  # 205 ms of silence
    assert b.ctl.mode == "holding" and b.ctl.counts["watchdog_trips"] == 1
    q_hold = b.q.copy()
    b.tick(50)
    assert np.allclose(b.q, q_hold)


def test_estop_latches_and_refuses_motion_until_reset():
    b = Bench()
    assert b.ctl.on_command(RobotCommand(header=Header(stamp_ns=0), kind="estop"), b.now)
    assert b.tick().kind == "estop" and b.ctl.mode == "estop"
    assert not b.ctl.on_chunk(b.chunk(home_pos(b)), b.now) and b.rejected["estopped"] == 1
    assert b.ctl.on_command(RobotCommand(header=Header(stamp_ns=0), kind="reset"), b.now)
    assert b.tick().kind == "joints" and b.ctl.mode == "holding"


def test_arm_loss_from_feedback_age():
    b = Bench(ControllerSettings(arm_loss_ns=60 * MS))
    t0 = time.monotonic()
    for _ in range(11):  # 55 ms without fresh feedback: not yet
        b.tick(fresh=False)
        b.ctl._fb = b.ctl._fb  # the last feedback keeps its old stamp
    assert b.ctl.mode != "fault"
    b.tick(3, fresh=False)  # 70 ms: lost
    assert b.ctl.mode == "fault" and "arm_lost" in b.ctl.faults and b.tick(fresh=False).kind == "none"
    b.tick(1, fresh=True)
    assert b.ctl.mode == "holding" and not b.ctl.faults
    assert time.monotonic() - t0 < 5
