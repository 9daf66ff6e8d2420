"""`python -m services.robot.twin`: a twin arm in its own process, reachable as an SLCAN adapter on a pty.

    python -m services.robot.twin --arm arx_l5 --link RUN_DIR/robot-can [--scenario S --seed N]
                                  [--run-dir RUN_DIR --truth-connect ENDPOINT]

The robot service then runs with `--can.interface slcan --can.channel RUN_DIR/robot-can` (or, with
`--socket PATH`, `--can.channel unix:PATH`). Prints
`ready <pty>` once the link exists; stops on SIGINT/SIGTERM. With a `--scenario` that has a deploy
placement (`umi3d.sim.deploy`) the arm starts at the placement's start joints and gripper width, else at
home, gripper closed.

With `--truth-connect ENDPOINT` it publishes what the arm really did, every other feedback period
(100 Hz; TRUTH_EVERY), stamped on the rig clock of the run (`RUN_DIR/rig_clock.json`, written by the
STM32 twin; the twin waits for it):

    umi3d/<rig>/robot_twin/truth       RobotState: true joints, T_base_tcp, gripper width
    umi3d/<rig>/robot_twin/tcp_truth   Pose: T_base_tcp (robot_base -> tcp), for viewers (50 Hz)

The simulated wrist camera renders from the first (`services.camera.backends.world`).
"""

from __future__ import annotations

import argparse
import logging
import queue
import signal
import threading
from pathlib import Path

log = logging.getLogger("services.robot.twin")
NODE = "robot_twin"  # the node name its truth streams are published under
# Of the twin's 200 Hz truth rows, every 2nd is published (100 Hz: the camera and the referee interpolate
# between samples; smooth arm motion moves well under a millimetre from a straight line in 10 ms) and every
# 4th as a Pose for viewers (50 Hz). Every message wakes each subscriber's process: on a two-core host the
# 200 Hz streams kept the wrist camera's renderer from keeping up (frames at 10 Hz, the policy starved).
TRUTH_EVERY, POSE_EVERY = 2, 4


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m services.robot.twin",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--arm", choices=["piper", "arx_l5"], default="piper")
    p.add_argument("--link", type=Path, help="symlink to the pty (default: RUN_DIR/robot-can)")
    p.add_argument("--socket", type=Path, help="listen on a Unix socket instead (host: unix:PATH)")
    p.add_argument("--run-dir", type=Path, default=Path("."))
    p.add_argument("--scenario", default="", help="start at this scenario's deploy placement, if it has one")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--t0-ns", type=int, default=0, help="unused: the rig clock comes from the run dir")
    p.add_argument("--truth-connect", help="zenoh endpoint (router) for the truth streams")
    p.add_argument("--rig", default="wrist")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname).1s %(name)s: %(message)s")

    from services.robot.twin.slcan import PtyLink, SlcanDevice, SocketLink

    # The link first: the robot service opens it as soon as it starts, and the placement takes a moment
    # (what the host sends meanwhile waits in the link, as in a USB adapter's buffer).
    link = SocketLink(args.socket) if args.socket else PtyLink(args.link or args.run_dir / "robot-can")
    twin_bus = SlcanDevice(link)
    print(f"ready {twin_bus.path}", flush=True)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())

    from services.robot.twin.damiao import DamiaoArmTwin
    from services.robot.twin.piper import PiperTwin

    q0, gripper0 = start_pose(args.scenario, args.seed, args.arm)
    twin_cls = PiperTwin if args.arm == "piper" else DamiaoArmTwin
    twin = twin_cls(twin_bus, q0=q0, gripper0_m=gripper0)
    publish = TruthPublisher(args, twin, stop) if args.truth_connect else None
    twin.start()
    try:
        if publish is not None:
            publish.run()
        else:
            stop.wait()
    finally:
        twin.stop()  # and its bus: the link closes
        if publish is not None:
            publish.close()
    return 0


def start_pose(scenario: str, seed: int, arm: str):  # type: ignore[no-untyped-def]
    """(joints, gripper width) of the scenario's deploy placement; (None, 0) = home, closed."""
    if not scenario:
        return None, 0.0
    from services.robot.core.arms import arm_spec
    from umi3d.sim.deploy.placement import PLACEMENTS, placement, start_joints

    if scenario not in PLACEMENTS:
        log.info("scenario %s has no deploy placement: the arm starts at home", scenario)
        return None, 0.0
    p = placement(scenario, seed)
    return start_joints(p, arm), min(p.gripper0_m, arm_spec(arm).gripper_max_m)


class TruthPublisher:
    """The twin's truth rows, stamped on the rig clock, onto the bus (from this thread, not the twin's)."""

    def __init__(self, args: argparse.Namespace, twin, stop: threading.Event):  # type: ignore[no-untyped-def]
        from schemas import Pose, RobotState
        from umi3d.runtime import keys
        from umi3d.runtime.bus import Bus, BusConfig

        self.twin, self.stop, self.run_dir = twin, stop, args.run_dir
        self.rows: queue.SimpleQueue = queue.SimpleQueue()
        self.bus = Bus(BusConfig(connect=[args.truth_connect]))
        self.state_pub = self.bus.publisher(keys.stream(args.rig, NODE, "truth"), RobotState, drop=False)
        self.pose_pub = self.bus.publisher(keys.stream(args.rig, NODE, "tcp_truth"), Pose, drop=False)
        twin.on_truth = self._on_truth
        self._row = 0

    def _on_truth(self, *row) -> None:  # type: ignore[no-untyped-def]
        """From the twin's thread: only the rows to publish wake this one."""
        self._row += 1
        if self._row % TRUTH_EVERY == 0:
            self.rows.put((self._row, *row))

    def run(self) -> None:
        from umi3d.sim.clock import RigClockModel

        model = None
        while not self.stop.is_set():
            try:
                row, host_ns, q, width = self.rows.get(timeout=0.1)
            except queue.Empty:
                continue
            if model is None:
                try:
                    model = RigClockModel.load(self.run_dir)
                except (FileNotFoundError, ValueError):
                    continue  # the STM32 twin has not written the run's clock yet: nothing to stamp with
                log.info("truth stamped on the rig clock of %s", self.run_dir)
            stamp_ns = model.rig_from_host(host_ns)
            self._publish(stamp_ns, row // TRUTH_EVERY, q, width, with_pose=row % POSE_EVERY == 0)

    def _publish(self, stamp_ns: int, seq: int, q, width: float, with_pose: bool) -> None:  # type: ignore[no-untyped-def]
        import numpy as np

        from schemas import Header, Pose, RobotState
        from umi3d.geometry import so3

        T = self.twin.arm.fk(q)
        position = tuple(float(v) for v in T[:3, 3])
        quat = so3.quat_from_R(T[:3, :3])
        header = Header(stamp_ns=stamp_ns, seq=seq, frame_id="robot_base", source=NODE)
        zeros = np.zeros(len(q))
        self.state_pub.put(
            RobotState(header=header, joint_pos=np.asarray(q, "<f8"), joint_vel=zeros, joint_effort=zeros,
                       tcp_position=position, tcp_orientation_xyzw=quat, gripper_width_m=width)
        )  # fmt: skip
        if with_pose:
            pose = Pose(header=header, child_frame_id="tcp", position=position, orientation_xyzw=quat)
            self.pose_pub.put(pose)

    def close(self) -> None:
        self.bus.close()


if __name__ == "__main__":
    raise SystemExit(main())
