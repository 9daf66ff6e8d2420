"""Replay a recorded chunk sequence through controller → driver → CAN → twin: the twin's true TCP must
follow the demonstrated trajectory within 5 mm and 1°, with the action latency compensated.

The twin's actuation latency (8 ms transport + 20 ms lag) is first measured the way UMI's
`calibrate_robot_latency.py` does: command a motion, find the shift that best aligns measured to
commanded. Running with that latency removes the lag that uncompensated execution shows.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from schemas import Header, RobotCommand
from services.robot.core.controller import ControllerSettings
from services.robot.core.execution import ExecutionSettings
from services.robot.core.latency import estimate_delay_ns
from services.robot.replay import pick_and_place, policy_chunks
from umi3d.geometry.so3 import rotation_angle_deg

# The 200 Hz loop, the CAN bus and the twin share the CPU with whatever else runs: the 5 mm / 1° and lag
# bounds hold only with the CPU to ourselves, so these run in the serial real-time phase.
pytestmark = pytest.mark.realtime

MAX_POS_ERR_M = 0.005
MAX_ROT_ERR_DEG = 1.0
MS = 1_000_000


def replay(live, latency_ns: int):  # type: ignore[no-untyped-def]
    demo = pick_and_place(live.arm)
    t0 = live.clock.now_ns() + 300 * MS
    first_submitted_ns = None
    for publish_ns, chunk in policy_chunks(demo, t0):
        wait = (publish_ns - live.clock.now_ns()) / 1e9
        if wait > 0:
            time.sleep(wait)
        live.loop.submit(chunk)
        first_submitted_ns = first_submitted_ns or live.clock.now_ns()
    time.sleep(0.3)
    stamps, q, _ = live.twin.truth()
    # Score the demo 200 ms after the first chunk has taken over, up to its end. From when this thread
    # handed it over, not when it meant to: a stalled test thread (seen waking 65-106 ms late on a loaded
    # VM) only delays the hand-over from the home pose, which is not what is measured.
    start_ns = max(t0, first_submitted_ns or t0) + 200 * MS
    sel = (stamps >= start_ns) & (stamps <= t0 + demo.duration_ns)
    T_true = np.array([live.arm.fk(qi) for qi in q[sel]])
    T_demo, _ = demo.at(stamps[sel] - t0)
    pos_err = np.linalg.norm(T_true[:, :3, 3] - T_demo[:, :3, 3], axis=1)
    rot_err = rotation_angle_deg(T_true[:, :3, :3], T_demo[:, :3, :3])
    lag_ns = estimate_delay_ns(stamps[sel], T_demo[:, :3, 3], T_true[:, :3, 3])
    return pos_err, rot_err, lag_ns


@pytest.mark.parametrize("arm", ["piper", "arx_l5"])
def test_replay_follows_the_demo_with_calibrated_latency(live_arm, arm):
    calib = live_arm(arm)
    # Calibrate: a joint-space sweep, commanded vs measured joint 1.
    q0 = calib.arm.q_home
    calib.loop.submit(
        RobotCommand(header=Header(stamp_ns=0), kind="joints", joint_pos=q0 + [0.3, 0, 0, 0, 0, 0])
    )
    sent: list[tuple[int, float]] = []
    calib.loop.on_tick = lambda now, out: sent.append((now, float(out.q[0]))) if out.q is not None else None
    time.sleep(1.0)
    calib.loop.on_tick = None
    stamps, q, _ = calib.twin.truth()
    t_cmd = np.array([s[0] for s in sent])
    latency_ns = estimate_delay_ns(stamps, np.interp(stamps, t_cmd, [s[1] for s in sent])[:, None], q[:, :1])
    assert 15 * MS < latency_ns < 45 * MS  # the twin's 8 ms delay + 20 ms lag, as seen through CAN
    calib.close()

    settings = ControllerSettings(
        execution=ExecutionSettings(action_latency_ns=latency_ns, gripper_latency_ns=latency_ns)
    )
    live = live_arm(arm, settings)
    pos_err, rot_err, residual_ns = replay(live, latency_ns)
    print(
        f"\n{arm}: calibrated latency {latency_ns / MS:.1f} ms; TCP error max {pos_err.max() * 1000:.2f} mm "
        f"(p95 {np.percentile(pos_err, 95) * 1000:.2f}), {rot_err.max():.2f}°; residual lag "
        f"{residual_ns / MS:.1f} ms; rejected {dict(live.rejected)}"
    )
    assert pos_err.max() < MAX_POS_ERR_M and rot_err.max() < MAX_ROT_ERR_DEG
    assert abs(residual_ns) < 10 * MS
    assert live.controller.counts["chunks"] > 60 and live.controller.counts["over_budget"] == 0


def test_uncompensated_replay_lags_by_the_arm_latency(live_arm):
    live = live_arm(
        "piper", ControllerSettings(execution=ExecutionSettings(action_latency_ns=0, gripper_latency_ns=0))
    )
    pos_err, _, lag_ns = replay(live, 0)
    print(f"\npiper uncompensated: TCP error max {pos_err.max() * 1000:.2f} mm, lag {lag_ns / MS:.1f} ms")
    assert 15 * MS < lag_ns < 45 * MS
