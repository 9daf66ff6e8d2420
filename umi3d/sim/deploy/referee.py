"""The deploy run's referee: starts the policy when the rig is ready, watches, scores, writes the report.

A twin of the deploy graph (`umi3d up deploy --sim SCENARIO`): the person who presses "start policy" in
UMI's eval script and judges the result. It follows the arm twin's truth (`ArmFeed`) and applies the
prop's rules to it (`ArmProp`, the same as the camera's world), so it knows where the cup really is. It
sends `start` to the policy's control queryable once the robot reports its arm and camera frames flow,
and on SIGINT (the end of the run), or `--run-s` after the start (then it ends the run itself), writes

    SIM_DIR/deploy_report.json   stages (reach/grasp/place), robot modes and faults, latencies, counts
    SIM_DIR/arm_track.npz        the arm's true track (for `python -m umi3d.sim.deploy.score SIM_DIR`)
    SIM_DIR/frames.npz           a few camera frames as published, with their exposures (for tests)
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np

from schemas import ActionChunk, EpisodeEvent, Header, Health, Image, RobotState
from umi3d.runtime import keys
from umi3d.runtime.bus import Bus, BusConfig
from umi3d.sim.actor import actor_parser, start_actor
from umi3d.sim.clock import RigClockModel
from umi3d.sim.deploy.feed import ArmFeed, T_of
from umi3d.sim.deploy.placement import placement
from umi3d.sim.deploy.props import ArmProp
from umi3d.sim.deploy.score import as_dict, score

log = logging.getLogger("umi3d.sim.deploy.referee")
FRAME_EVERY_S = 2.0


def _pct(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


class Referee:
    def __init__(self, args: argparse.Namespace, clock: RigClockModel):
        self.args, self.clock = args, clock
        self.placement = placement(args.scenario, args.seed)
        rig = args.rig
        self.feed = ArmFeed([args.router], rig)
        self.prop = ArmProp(self.placement.task, self.placement.T_world_base, self.feed.track, 0)
        self.bus = Bus(BusConfig(connect=[args.router]))
        self.lock = threading.Lock()
        self.started_ns: int | None = None
        self.states: list[RobotState] = []
        self.modes: Counter[str] = Counter()
        self.faults: set[str] = set()
        self.fault_spans: list[list] = []  # [from_s, to_s or None, faults] since the policy's start
        self.health: dict[str, Health] = {}
        self.chunk_latency_ms: list[float] = []
        self.inference_ms: list[float] = []
        self.image_latency_ms: list[float] = []
        self.images = 0
        self.frames: list[tuple[int, int, np.ndarray]] = []
        b = self.bus
        b.subscribe(keys.stream(rig, args.robot, "state"), RobotState, self._on_state)
        b.subscribe(keys.stream(rig, args.policy, "actions"), ActionChunk, self._on_chunk)
        b.subscribe(keys.stream(rig, args.camera, "image"), Image, self._on_image)
        for node in (args.robot, args.policy, args.camera):
            b.subscribe(keys.health(rig, node), Health, self._on_health)

    def now_rig(self) -> int:
        return self.clock.rig_from_host(time.time_ns())

    # -- what it watches --------------------------------------------------------------------------------

    def _on_state(self, s: RobotState) -> None:
        with self.lock:
            if self.started_ns is not None:
                self.modes[s.mode] += 1
                self.faults.update(s.faults)
                if s.faults and (not self.states or not self.states[-1].faults):
                    self.fault_spans.append([(s.header.stamp_ns - self.started_ns) / 1e9, None, s.faults])
                elif not s.faults and self.states and self.states[-1].faults and self.fault_spans:
                    self.fault_spans[-1][1] = (s.header.stamp_ns - self.started_ns) / 1e9
            self.states.append(s)

    def _on_chunk(self, c: ActionChunk) -> None:
        with self.lock:
            self.chunk_latency_ms.append((self.now_rig() - c.obs_stamp_ns) / 1e6)
            self.inference_ms.append(c.inference_ms)

    def _on_image(self, img: Image) -> None:
        with self.lock:
            self.images += 1
            self.image_latency_ms.append((self.now_rig() - img.exposure_end_ns) / 1e6)
            due = not self.frames or img.exposure_start_ns - self.frames[-1][0] >= FRAME_EVERY_S * 1e9
            keep = due and len(self.frames) < self.args.frames
        if keep:
            from umi3d.dataset.image_transform import to_rgb

            self.frames.append((img.exposure_start_ns, img.exposure_end_ns, to_rgb(img)))

    def _on_health(self, h: Health) -> None:
        with self.lock:
            self.health[h.node] = h

    # -- what it does -----------------------------------------------------------------------------------

    def ready(self, frames: bool = True) -> bool:
        """The robot holds the arm on the rig clock (its state agrees with the truth's time), the arm's
        truth comes, and (unless not asked) camera frames flow."""
        with self.lock:
            if not self.states or self.states[-1].mode not in ("holding", "tracking"):
                return False
            on_rig_clock = abs(self.states[-1].header.stamp_ns - self.now_rig()) < 100_000_000
            return on_rig_clock and len(self.feed.track) > 0 and (self.images >= 3 or not frames)

    def start_policy(self) -> bool:
        event = EpisodeEvent(header=Header(stamp_ns=self.now_rig(), source="referee"), kind="start")
        try:
            reply = self.bus.request(
                keys.command(self.args.rig, self.args.policy, "control"), event, EpisodeEvent, timeout_s=5.0
            )
        except (TimeoutError, RuntimeError) as e:
            log.warning("policy did not take start: %s", e)
            return False
        self.started_ns = event.header.stamp_ns
        log.info("policy started (%s) at rig %d", reply.note, self.started_ns)
        return True

    def report(self) -> dict:
        self.prop.advance()
        t0 = self.started_ns if self.started_ns is not None else self.now_rig()
        stages = score(self.placement, self.feed.track, self.prop.events, t0)
        stamps, T, width = self.feed.track.arrays()
        running = stamps >= t0
        p_tcp, t_s = T[running, :3, 3], stamps[running] * 1e-9
        steps = np.linalg.norm(np.diff(p_tcp, axis=0), axis=1) if len(p_tcp) > 1 else np.zeros(0)
        speeds = steps / np.maximum(np.diff(t_s), 1e-3) if len(steps) else np.zeros(0)
        with self.lock:
            robot = self.health.get(self.args.robot)
            policy = self.health.get(self.args.policy)
            camera = self.health.get(self.args.camera)
            states = [s for s in self.states if s.header.stamp_ns >= t0]
            out = {
                "scenario": self.args.scenario,
                "seed": self.args.seed,
                "policy_started": self.started_ns is not None,
                "policy_run_s": (self.now_rig() - t0) / 1e9 if self.started_ns is not None else 0.0,
                "stages": as_dict(stages),
                "events": [
                    {
                        "kind": e.kind,
                        "t_s": (e.stamp_ns - t0) / 1e9,
                        "drop_m": e.drop_m,
                        "xyz_m": e.T_world_prop[:3, 3].tolist(),
                    }
                    for e in self.prop.events
                ],  # fmt: skip
                "robot": {
                    "modes": dict(self.modes),
                    "faults": sorted(self.faults),
                    "fault_spans_s": self.fault_spans,
                    "safety_fault": bool(self.faults) or any(m in self.modes for m in ("fault", "estop")),
                    "values": robot.values if robot else {},
                    "rejected": robot.rejected if robot else {},
                    "state_clock_offset_ms": self._state_offset_ms(states),
                },
                "policy": {
                    "chunks": len(self.chunk_latency_ms),
                    "obs_to_chunk_ms_p50": _pct(self.chunk_latency_ms, 50),
                    "obs_to_chunk_ms_p95": _pct(self.chunk_latency_ms, 95),
                    "inference_ms_p50": _pct(self.inference_ms, 50),
                    "values": policy.values if policy else {},
                    "rejected": policy.rejected if policy else {},
                },
                "camera": {
                    "images": self.images,
                    "exposure_to_arrival_ms_p50": _pct(self.image_latency_ms, 50),
                    "exposure_to_arrival_ms_p95": _pct(self.image_latency_ms, 95),
                    "values": camera.values if camera else {},
                },
                "arm": {
                    "path_m": float(steps.sum()),
                    "max_speed_m_s": float(speeds.max()) if len(speeds) else 0.0,
                    "truth_samples": int(running.sum()),
                },
            }
        return out

    def _state_offset_ms(self, states: list[RobotState]) -> dict | None:
        """How the robot service's state (its stamps: the sync service's rig time) lines up with the arm's
        truth (the exact rig clock): TCP error at the state's own stamps, and the best time shift."""
        from services.robot.core.latency import estimate_delay_ns

        track = self.feed.track
        states = [s for s in states if track.covers(s.header.stamp_ns)]
        if len(states) < 50:
            return None
        stamps = np.array([s.header.stamp_ns for s in states], np.int64)
        p_state = np.array([T_of(s)[:3, 3] for s in states])
        p_true = track.pose(stamps)[:, :3, 3]
        err = np.linalg.norm(p_state - p_true, axis=1)
        shift = estimate_delay_ns(stamps, p_true, p_state, max_delay_ns=300_000_000, step_ns=1_000_000)
        return {"tcp_error_mm_p95": float(np.percentile(err, 95) * 1000), "best_shift_ms": shift / 1e6}

    def save(self, out_dir: Path) -> dict:
        report = self.report()
        (out_dir / "deploy_report.json").write_text(json.dumps(report, indent=1))
        stamps, T, width = self.feed.track.arrays()
        t0 = self.started_ns if self.started_ns is not None else int(stamps[0]) if len(stamps) else 0
        np.savez(out_dir / "arm_track.npz", stamps_ns=stamps, T_base_tcp=T, width_m=width, t0_ns=t0,
                 scenario=self.args.scenario, seed=self.args.seed)  # fmt: skip
        frames = self.frames
        rgb = np.array([f[2] for f in frames]) if frames else np.zeros((0, 1, 1, 3), np.uint8)
        np.savez(out_dir / "frames.npz", exposure_start_ns=np.array([f[0] for f in frames], np.int64),
                 exposure_end_ns=np.array([f[1] for f in frames], np.int64), rgb=rgb)  # fmt: skip
        return report

    def close(self) -> None:
        self.bus.close()
        self.feed.close()


def summary(report: dict) -> str:
    stages = " ".join(f"{k}={'yes' if v['ok'] else 'no'}" for k, v in report["stages"].items())
    r, counts = (
        report["robot"],
        f"policy chunks {report['policy']['chunks']}, images {report['camera']['images']}",
    )
    faults = r["faults"] or "none"
    arm = f"arm path {report['arm']['path_m']:.2f} m"
    return f"stages: {stages}; {counts}, {arm}; modes {r['modes']}, faults {faults}"


def main(argv: list[str] | None = None) -> int:
    p = actor_parser("python -m umi3d.sim.deploy.referee", (__doc__ or "").split("\n")[0])
    p.add_argument("--robot", default="robot")
    p.add_argument("--policy", default="policy")
    p.add_argument("--camera", default="camera")
    p.add_argument(
        "--no-start", action="store_true", help="do not start the policy (a replay drives the arm)"
    )
    p.add_argument(
        "--run-s", type=float, default=0.0, help="end the run this long after the start (0: never)"
    )
    p.add_argument("--frames", type=int, default=8, help="camera frames kept for checks")
    args = p.parse_args(argv)
    os.nice(10)  # an observer: on a busy host the rig's own processes go first
    stop, clock = start_actor(args.run_dir)
    if clock is None:
        return 0 if stop.is_set() else 1
    ref = Referee(args, clock)
    finished = False
    try:
        while not stop.wait(0.2):
            ref.prop.advance()
            if ref.started_ns is None:
                if args.no_start:
                    ref.started_ns = ref.now_rig() if ref.ready(frames=False) else None
                elif ref.ready():
                    ref.start_policy()
            elif args.run_s and ref.now_rig() - ref.started_ns > args.run_s * 1e9:
                finished = True
                break
        report = ref.save(args.run_dir)
        log.info("%s", summary(report))
    finally:
        ref.close()
    return 0 if finished or stop.is_set() else 1


if __name__ == "__main__":
    raise SystemExit(main())
