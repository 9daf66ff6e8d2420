"""Replay a recorded demonstration through the deploy path: action chunks in, the arm twin's truth out.

The demonstration is a `umi3d sim export` session's TCP trajectory and gripper width (`truth/tcp.tum`,
`truth/gripper_width.csv`, one episode of `truth/episodes.json`), in the world of the same scenario and
seed. Put in the robot's base frame by the deploy placement, the part the arm can reach (the person
starts farther back than the arm's base) is cut out (`reachable_window`) and sent as a policy would send
it: every `replan_s` a chunk of `horizon` absolute TCP targets `action_dt` apart, stamped on the rig clock
from an observation `obs_latency` in the past, on `umi3d/<rig>/policy/actions`.

    python -m umi3d.sim.deploy.replay --scenario cup_saucer --run-dir SIM_DIR --router R --truth EXPORT/truth

A twin of a replay graph (the deploy graph with this in place of the policy and the camera); it first
measures the arm's action latency as UMI's calibration script does (a joint-1 sweep: commanded joints in
the robot's state against the arm's true joints), then drives the arm to the window's first pose, replays
it, scores the tracking against the demonstration and ends the run, leaving `SIM_DIR/replay.json`.
"""

from __future__ import annotations

import argparse
import json
import logging
import threading
import time
from pathlib import Path

import numpy as np

from schemas import ActionChunk, Header, RobotCommand, RobotState
from services.robot.replay import Demo, demo_chunk
from umi3d.geometry.so3 import rotation_angle_deg
from umi3d.sim.actor import actor_parser, start_actor
from umi3d.sim.deploy.placement import DEFAULT_ARM, Placement, placement
from umi3d.sim.deploy.track import ArmTrack
from umi3d.sim.truth import read_tum

log = logging.getLogger("umi3d.sim.deploy.replay")
MS = 1_000_000


def load_demo(truth_dir: Path, episode: int, p: Placement) -> Demo:
    """Episode `episode` of an exported session's truth, in the placement's robot base frame."""
    world = json.loads((truth_dir / "world.json").read_text())
    if (world["scenario"], world["seed"]) != (p.scenario, p.seed):
        raise ValueError(f"{truth_dir} is {world['scenario']} seed {world['seed']}, the run {p.scenario} "
                         f"seed {p.seed}: the cup would not be where the demonstration found it")  # fmt: skip
    bounds = json.loads((truth_dir / "episodes.json").read_text())[episode]
    stamps, T_world_tcp = read_tum(truth_dir / "tcp.tum")
    widths = np.loadtxt(truth_dir / "gripper_width.csv", delimiter=",", skiprows=1, ndmin=2)
    keep = (stamps >= bounds["start_ns"]) & (stamps <= bounds["end_ns"])
    width = np.interp(stamps[keep], widths[:, 0].astype(np.int64), widths[:, 1])
    return Demo(stamps[keep], p.T_base_world @ T_world_tcp[keep], width)


def reachable_window(demo: Demo, arm: str, step_ns: int = 50 * MS, margin_ns: int = 200 * MS) -> Demo:
    """The longest stretch of the demo whose poses the arm reaches, followed by IK from pose to pose."""
    from services.robot.core.arms import arm_spec
    from services.robot.core.ik import IkSolver

    spec = arm_spec(arm)
    ik = IkSolver(spec)
    t = np.arange(demo.stamps_ns[0], demo.stamps_ns[-1], step_ns)
    T, _ = demo.at(t)
    ok, q = np.zeros(len(t), bool), spec.q_home
    for i, Ti in enumerate(T):
        r = ik.solve(Ti, q)
        if not r.ok:
            r = ik.solve_global(Ti, q, restarts=8)
        ok[i] = r.ok
        q = r.q if r.ok else q
    edges = np.flatnonzero(np.diff(np.r_[0, ok.astype(int), 0]))
    if not len(edges):
        raise ValueError(f"the {arm} reaches no part of the demonstration")
    starts, ends = edges[::2], edges[1::2]
    best = int(np.argmax(ends - starts))
    return demo.window(int(t[starts[best]]) + margin_ns, int(t[ends[best] - 1]) - margin_ns)


def chunk(demo: Demo, t_start_ns: int, obs_ns: int, seq: int, horizon: int, dt_ns: int) -> ActionChunk:
    """The chunk a perfect policy sends for an observation at obs_ns; demo time 0 plays at t_start_ns."""
    stamps = obs_ns + np.arange(horizon, dtype=np.int64) * dt_ns
    return demo_chunk(demo, obs_ns, seq, stamps, stamps - t_start_ns + demo.stamps_ns[0])


def tracking(demo: Demo, t_start_ns: int, track: ArmTrack, settle_ns: int = 300 * MS) -> dict:
    """The arm's true TCP against the demonstration it replayed: error in mm and degrees, residual lag."""
    from services.robot.core.latency import estimate_delay_ns

    stamps, T_true, _ = track.arrays()
    sel = (stamps >= t_start_ns + settle_ns) & (stamps <= t_start_ns + demo.duration_ns)
    if sel.sum() < 10:
        raise ValueError("the arm's truth does not cover the replay")
    T_demo, _ = demo.at(stamps[sel] - t_start_ns + demo.stamps_ns[0])
    pos = np.linalg.norm(T_true[sel, :3, 3] - T_demo[:, :3, 3], axis=1)
    rot = rotation_angle_deg(T_true[sel, :3, :3], T_demo[:, :3, :3])
    lag = estimate_delay_ns(stamps[sel], T_demo[:, :3, 3], T_true[sel, :3, 3])
    return {
        "pos_err_mm_max": float(pos.max() * 1000),
        "pos_err_mm_p95": float(np.percentile(pos, 95) * 1000),
        "rot_err_deg_max": float(rot.max()),
        "residual_lag_ms": lag / MS,
        "scored_s": float(sel.sum() * 0.005),
    }


def calibrate_latency(robot_states: list[RobotState], track: ArmTrack, t0_ns: int, t1_ns: int) -> float:
    """The arm's action latency, ms: the shift aligning the true joint 1 with the commanded one."""
    from services.robot.core.latency import estimate_delay_ns

    states = [s for s in robot_states if t0_ns <= s.header.stamp_ns <= t1_ns and s.joint_cmd is not None]
    stamps, _, _ = track.arrays()
    # The true joints are not in the track (TCP only): the latency of the TCP is that of the joints.
    grid = stamps[(stamps >= t0_ns) & (stamps <= t1_ns)]
    t_cmd = np.array([s.header.stamp_ns for s in states], np.int64)
    T_cmd = np.array([_fk_cmd(s) for s in states])
    commanded = np.stack([np.interp(grid, t_cmd, T_cmd[:, k]) for k in range(3)], axis=1)
    measured = track.pose(grid)[:, :3, 3]
    return estimate_delay_ns(grid, commanded, measured) / MS


def _fk_cmd(s: RobotState) -> np.ndarray:
    return np.asarray(s.tcp_cmd_position if s.tcp_cmd_position is not None else s.tcp_position)


class Replayer:
    def __init__(self, args: argparse.Namespace, clock) -> None:  # type: ignore[no-untyped-def]
        from umi3d.runtime import keys
        from umi3d.runtime.bus import Bus, BusConfig
        from umi3d.sim.deploy.feed import ArmFeed

        self.args, self.clock = args, clock
        self.placement = placement(args.scenario, args.seed)
        demo = load_demo(args.truth, args.episode, self.placement)
        self.demo = reachable_window(demo, args.arm)
        log.info("replaying %.1f s of episode %d (reachable by the %s)", self.demo.duration_ns / 1e9,
                 args.episode, args.arm)  # fmt: skip
        self.feed = ArmFeed([args.router], args.rig)
        self.bus = Bus(BusConfig(connect=[args.router]))
        self.actions = self.bus.publisher(keys.stream(args.rig, "policy", "actions"), ActionChunk, drop=False)
        self.commands = self.bus.publisher(keys.stream(args.rig, "replay", "robot_command"), RobotCommand)
        self.states: list[RobotState] = []
        self.bus.subscribe(keys.stream(args.rig, args.robot, "state"), RobotState, self.states.append)
        self.seq = 0

    def now(self) -> int:
        return self.clock.rig_from_host(time.time_ns())

    def wait_armed(self, stop: threading.Event, timeout_s: float = 60.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while not stop.wait(0.1):
            if self.states and self.states[-1].mode == "holding" and len(self.feed.track):
                return True
            if time.monotonic() > deadline:
                raise TimeoutError("the robot service never reported a holding arm")
        return False

    def sweep(self, stop: threading.Event) -> float:
        """UMI's latency calibration: joint 1 out by 0.3 rad and back, commanded vs true TCP."""
        q0 = np.array(self.states[-1].joint_pos)
        t0 = self.now()
        for dq in (0.3, 0.0):
            target = q0 + np.array([dq, 0, 0, 0, 0, 0])
            self.commands.put(RobotCommand(header=Header(stamp_ns=self.now(), source="replay"), kind="joints",
                                           joint_pos=target, reason="latency calibration"))  # fmt: skip
            if stop.wait(1.2):
                return float("nan")
        return calibrate_latency(self.states, self.feed.track, t0, self.now())

    def play(self, demo: Demo, t_start_ns: int, stop: threading.Event) -> None:
        a = self.args
        period_ns, dt_ns = int(a.replan_s * 1e9), int(a.action_dt_s * 1e9)
        t_end = t_start_ns + demo.duration_ns + 500 * MS
        while self.now() < t_end and not stop.is_set():
            obs_ns = self.now() - int(a.obs_latency_s * 1e9)
            self.actions.put(chunk(demo, t_start_ns, obs_ns, self.seq, a.horizon, dt_ns))
            self.seq += 1
            stop.wait(period_ns / 1e9)

    def close(self) -> None:
        self.bus.close()
        self.feed.close()


def main(argv: list[str] | None = None) -> int:
    p = actor_parser("python -m umi3d.sim.deploy.replay", (__doc__ or "").split("\n")[0])
    p.add_argument("--robot", default="robot")
    p.add_argument("--arm", default=DEFAULT_ARM)
    p.add_argument("--truth", type=Path, required=True, help="the truth/ folder of a `umi3d sim export`")
    p.add_argument("--episode", type=int, default=0)
    p.add_argument("--replan-s", type=float, default=0.4, help="a chunk this often (UMI: 8 steps at 20 Hz)")
    p.add_argument("--horizon", type=int, default=16)
    p.add_argument("--action-dt-s", type=float, default=0.05, help="the dataset's step")
    p.add_argument("--obs-latency-s", type=float, default=0.08, help="chunks are this much behind the rig")
    args = p.parse_args(argv)
    stop, clock = start_actor(args.run_dir)
    if clock is None:
        return 0 if stop.is_set() else 1
    r = Replayer(args, clock)
    try:
        if not r.wait_armed(stop):
            return 0
        latency_ms = r.sweep(stop)
        log.info("action latency (commanded -> true TCP): %.1f ms", latency_ms)
        # To the window's first pose: a demo of one pose, held for 3 s.
        first = Demo(r.demo.stamps_ns[:1].repeat(2) + [0, 3_000 * MS], r.demo.T[:1].repeat(2, 0),
                     r.demo.width_m[:1].repeat(2))  # fmt: skip
        r.play(first, r.now(), stop)
        t_start = r.now() + 1_000 * MS
        r.play(r.demo, t_start, stop)
        if stop.is_set():
            return 0
        result = {"t_start_ns": t_start, "demo_t0_ns": int(r.demo.stamps_ns[0]),
                  "demo_t1_ns": int(r.demo.stamps_ns[-1]), "episode": args.episode, "truth": str(args.truth),
                  "calibrated_latency_ms": latency_ms, "chunks": r.seq,
                  "tracking": tracking(r.demo, t_start, r.feed.track)}  # fmt: skip
        (args.run_dir / "replay.json").write_text(json.dumps(result, indent=1))
        log.info("tracking: %s", result["tracking"])
    finally:
        r.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
