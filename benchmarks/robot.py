"""Robot controller benchmark: one JSON object per line.

1. Control-loop period jitter at 200 Hz, the real loop (controller + IK + Piper driver + twin over
   python-can virtual) against a peer loop doing the same work with relative `time.sleep(period)`.
2. Observation-to-command latency: chunks published on a real zenoh session, received, executed; time
   from publish to the first CAN joint command computed from the chunk, and from the observation's
   capture stamp. Peer: UMI's one-waypoint-per-tick ingestion (each waypoint a separate command),
   where a 16-step chunk is complete only after 16 ticks.
3. Feedback age while the policy asks for a pose out of reach: the ARX twin in its own process over SLCAN
   on a Unix socket (as `umi3d up deploy --sim` runs it), our loop (IK budget per tick, a yield after
   every tick) against a peer loop that solves IK to 50 iterations and sleeps only when early. The peer's
   control thread keeps the GIL from the CAN reader and the arm looks lost (`arm_loss_s` is 60 ms).

    python benchmarks/robot.py [--seconds 5] [--chunks 30]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import can
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from schemas import ActionChunk  # noqa: E402
from services.robot.clock import RigClock
from services.robot.core.arms import arm_spec
from services.robot.core.controller import Controller, ControllerSettings
from services.robot.drivers.canbus import make_driver
from services.robot.loop import ControlLoop, PeriodStats
from services.robot.replay import pick_and_place, policy_chunks
from services.robot.twin.piper import PiperTwin
from umi3d.runtime import keys
from umi3d.runtime.bus import Bus, BusConfig
from umi3d.runtime.launcher import free_port

PERIOD_NS = 5_000_000


def rig(channel: str):  # type: ignore[no-untyped-def]
    arm, clock = arm_spec("piper"), RigClock()
    twin = PiperTwin(can.Bus(interface="virtual", channel=channel), clock_ns=clock.now_ns).start()
    driver = make_driver(arm, can.Bus(interface="virtual", channel=channel)).start()
    controller = Controller(arm, ControllerSettings(watchdog_ns=10**9))
    return arm, clock, twin, driver, controller


def jitter(seconds: float) -> list[dict]:
    out = []
    arm, clock, twin, driver, controller = rig(f"bench_loop_{time.monotonic_ns()}")
    loop = ControlLoop(controller, driver, clock).start()
    demo = pick_and_place(arm)
    t0 = clock.now_ns() + 200_000_000
    for publish_ns, chunk in policy_chunks(demo, t0)[: int(seconds * 10)]:  # keep the IK busy
        time.sleep(max(0.0, (publish_ns - clock.now_ns()) / 1e9))
        loop.submit(chunk)
    loop.stop()
    ours = loop.periods.summary()

    # Peer: the same tick body, paced by relative sleeps (what a naive loop does).
    peer = PeriodStats(PERIOD_NS)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        t = time.monotonic_ns()
        peer.add(t)
        now = clock.from_mono(t)
        driver.apply(controller.tick(now, t, driver.feedback()))
        time.sleep(PERIOD_NS / 1e9)
    theirs = peer.summary()
    driver.close()
    twin.stop()
    for name, s in (("deadline_loop", ours), ("sleep_loop_peer", theirs)):
        out.append({"metric": "control_loop_period", "loop": name, "rate_hz": 200, **s})
    out.append(
        {
            "metric": "control_loop_period_ratio",
            "jitter_p99_ratio": ours["jitter_p99_us"] / theirs["jitter_p99_us"],
            "mean_period_error_us": {
                "ours": ours["period_mean_us"] - 5000,
                "peer": theirs["period_mean_us"] - 5000,
            },
        }
    )
    return out


def latency(n_chunks: int) -> list[dict]:
    arm, clock, twin, driver, controller = rig(f"bench_lat_{time.monotonic_ns()}")
    first_cmd: dict[int, int] = {}
    pending: dict[int, int] = {}

    def on_tick(now: int, out) -> None:  # type: ignore[no-untyped-def]
        if controller.obs_to_command_ns is not None and pending:
            for seq in list(pending):
                first_cmd[seq] = time.monotonic_ns()
                del pending[seq]

    loop = ControlLoop(controller, driver, clock, on_tick=on_tick).start()
    port = free_port()
    sub_bus = Bus(BusConfig(listen=[f"tcp/127.0.0.1:{port}"]))
    pub_bus = Bus(BusConfig(connect=[f"tcp/127.0.0.1:{port}"]))
    key = keys.stream("bench", "policy", "actions")

    def on_chunk(chunk: ActionChunk) -> None:
        pending[chunk.header.seq] = time.monotonic_ns()
        loop.submit(chunk)

    sub_bus.subscribe(key, ActionChunk, on_chunk)
    pub = pub_bus.publisher(key, ActionChunk)
    while not pub.has_subscribers:
        time.sleep(0.01)
    demo = pick_and_place(arm)
    published: dict[int, int] = {}
    obs_to_cmd = []
    t0 = clock.now_ns() + 200_000_000
    for publish_ns, chunk in policy_chunks(demo, t0)[:n_chunks]:
        time.sleep(max(0.0, (publish_ns - clock.now_ns()) / 1e9))
        controller.obs_to_command_ns = None
        published[chunk.header.seq] = time.monotonic_ns()
        pub.put(chunk)
        deadline = time.monotonic() + 0.5
        while chunk.header.seq not in first_cmd and time.monotonic() < deadline:
            time.sleep(0.0005)
        if controller.obs_to_command_ns is not None:
            obs_to_cmd.append(controller.obs_to_command_ns / 1e6)
    loop.stop()
    ours = np.array([(first_cmd[s] - published[s]) / 1e6 for s in published if s in first_cmd])
    # Peer (UMI): one waypoint per 5 ms tick; the chunk is in the controller after K ticks.
    k = len(policy_chunks(demo, t0)[0][1].stamps_ns)
    peer = ours + (k - 1) * PERIOD_NS / 1e6
    driver.close()
    twin.stop()
    pub_bus.close()
    sub_bus.close()
    return [
        {
            "metric": "chunk_publish_to_command_ms",
            "path": "ours: whole chunk in one message",
            "n": len(ours),
            "p50": float(np.median(ours)),
            "p99": float(np.percentile(ours, 99)),
        },
        {
            "metric": "chunk_publish_to_command_ms",
            "path": f"peer: UMI one waypoint per tick (K={k})",
            "modelled": "ours + (K-1) ticks: the last waypoint enters K-1 ticks after the first",
            "p50": float(np.median(peer)),
            "p99": float(np.percentile(peer, 99)),
        },
        {"metric": "chunk_publish_to_command_ratio", "p50_ratio": float(np.median(ours) / np.median(peer))},
        {
            "metric": "obs_to_command_ms",
            "note": "includes the replayed 80 ms camera + inference delay",
            "p50": float(np.median(obs_to_cmd)),
            "p99": float(np.percentile(obs_to_cmd, 99)),
        },
    ]


def starvation(seconds: float) -> list[dict]:
    import subprocess
    import tempfile

    from services.robot.drivers.canbus import CanConfig, open_bus

    out = []
    arm = arm_spec("arx_l5")
    for name, iterations, min_yield in (("ours", 10, None), ("peer", 50, 0.0)):
        with tempfile.TemporaryDirectory() as tmp:
            sock = Path(tmp) / "can.sock"
            twin = subprocess.Popen(
                [sys.executable, "-m", "services.robot.twin", "--arm", "arx_l5", "--socket", str(sock)],
                stdout=subprocess.PIPE, text=True, cwd=Path(__file__).resolve().parents[1],
            )  # fmt: skip
            assert twin.stdout is not None and twin.stdout.readline().startswith("ready")
            clock = RigClock()
            driver = make_driver(arm, open_bus(CanConfig(interface="slcan", channel=f"unix:{sock}"))).start()
            settings = ControllerSettings(watchdog_ns=10**10, servo_ik_iterations=iterations)
            refused: list[str] = []
            controller = Controller(arm, settings, lambda reason, _, refused=refused: refused.append(reason))
            ages: list[float] = []

            def on_tick(now: int, _out, driver=driver, ages=ages) -> None:  # type: ignore[no-untyped-def]
                fb = driver.feedback()
                if fb is not None:
                    ages.append((time.monotonic_ns() - fb.stamp_mono_ns) / 1e6)

            kw = {} if min_yield is None else {"min_yield_s": min_yield}
            loop = ControlLoop(controller, driver, clock, on_tick=on_tick, **kw).start()
            time.sleep(0.5)  # feedback flowing, arm held
            far = np.array([1.2, 0.0, 0.4])  # twice the L5's reach
            loop.submit(_hold_chunk(arm, clock.now_ns(), far, seconds))
            time.sleep(seconds)
            loop.stop()
            driver.close()
            twin.terminate()
            twin.wait(timeout=5)
            a = np.array(ages[len(ages) // 10 :])
            out.append(
                {
                    "metric": "feedback_age_ms_out_of_reach_target",
                    "loop": f"{name}: IK {iterations} iterations/tick"
                    + (", yield every tick" if min_yield is None else ", sleep only when early"),
                    "ticks": int(len(a)),
                    "p50": float(np.median(a)),
                    "p99": float(np.percentile(a, 99)),
                    "max": float(a.max()),
                    "over_arm_loss_60ms": int(np.sum(a > 60)),
                    "ik_failed": refused.count("ik_failed"),
                }
            )
    out.append({"metric": "feedback_age_max_ratio", "ours_over_peer": out[0]["max"] / out[1]["max"]})
    return out


def _hold_chunk(arm, now_ns: int, position: np.ndarray, seconds: float) -> ActionChunk:  # type: ignore[no-untyped-def]
    from scipy.spatial.transform import Rotation

    from schemas import Header

    k = int(seconds * 20) + 2
    R0 = Rotation.from_matrix(arm.fk(arm.q_home)[:3, :3]).as_rotvec()
    return ActionChunk(
        header=Header(stamp_ns=now_ns),
        obs_stamp_ns=now_ns,
        stamps_ns=now_ns + np.arange(k, dtype=np.int64) * 50_000_000,
        eef_pos=np.tile(position, (k, 1)),
        eef_rot_axis_angle=np.tile(R0, (k, 1)),
        gripper_width=np.full(k, 0.03),
    )


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--chunks", type=int, default=30)
    args = p.parse_args()
    import os

    print(json.dumps({"metric": "machine", "load_avg_1m": os.getloadavg()[0], "cpus": os.cpu_count()}))
    for row in jitter(args.seconds) + latency(args.chunks) + starvation(args.seconds):
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
