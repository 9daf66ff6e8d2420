"""Entry point: scans and IMU from the LiDAR service in, poses (LiDAR, camera, TCP) and map snippets out.

Queryable `cmd/pose_at` (PoseRequest → PoseReply): the pose of a rig frame at any stamp of the last
`pose_history_s`, e.g. at an image's exposure time, or a clear "not yet" / "too old".
"""

from __future__ import annotations

import time

from schemas import Imu, PointCloud, Pose, PoseRequest
from services.lio.config import LioConfig
from services.lio.live import LiveLio
from umi3d.runtime import keys
from umi3d.runtime.service import Input, Node, Ports, run_service

PORTS = Ports(
    inputs={"cloud": Input(PointCloud, "lidar/cloud"), "imu": Input(Imu, "lidar/imu")},
    outputs={"pose": Pose, "camera_pose": Pose, "tcp_pose": Pose, "map": PointCloud},
)
OUTPUT_OF_FRAME = {"lidar": "pose", "camera": "camera_pose", "tcp": "tcp_pose"}


def run(node: Node[LioConfig]) -> None:
    live = LiveLio(node.config, node.config.load_rig(), source=node.id)
    pubs = {name: node.output(name) for name in PORTS.outputs}
    health = node.health
    health.watch_queue("pending_scans", lambda: len(live.pending))
    node.bus.queryable(
        keys.command(node.config.rig, node.id, "pose_at"), PoseRequest, live.pose_reply, name="pose_at"
    )
    for port, msg in node.receive():
        if port == "imu":
            if not live.add_imu(msg.stamp_ns, msg.gyro, msg.acc):
                health.reject("imu_out_of_order")
            continue
        if msg.n_points == 0:
            health.reject("empty_scan")
            continue
        live.add_scan(msg)
        t0 = time.process_time()
        outputs = live.process()
        if outputs:
            health.set("cpu_ms_per_scan", 1000 * (time.process_time() - t0) / len(outputs))
        if live.init_error:
            health.error(live.init_error)
            node.log.warning("%s", live.init_error)
            live.init_error = None
        for out in outputs:
            health.set("lag_ms", out.lag_ms)
            if out.skipped:
                for _ in range(out.skipped):
                    health.reject("lagging_skipped_scan")
                node.log.warning("behind by %.0f ms: skipped %d scan(s) to catch up", out.lag_ms, out.skipped)
            q = out.estimate.quality
            health.set("matched_points", q.matched_points)
            # Seconds walked along a direction the LiDAR cannot see since it last saw it or the rig last
            # rested: in a corridor, stop for a moment every few metres (services/lio/README.md).
            health.set("unobserved_walk_s", live.lio.unobserved.walked_s(out.estimate.stamp_ns))
            for flag in q.flags:
                health.stream(f"flag_{flag}").observe()
            for frame, pose in out.poses.items():
                pubs[OUTPUT_OF_FRAME[frame]].put(pose)
            if out.map is not None:
                pubs["map"].put(out.map)


def main(argv: list[str] | None = None) -> int:
    return run_service("lio", LioConfig, PORTS, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
