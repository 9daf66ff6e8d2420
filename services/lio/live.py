"""The live side of the estimator: arrival-order input, honest lag handling, pose messages and queries.

Scans wait until the IMU covers their end. If scans pile up (the CPU fell behind), the oldest are
skipped (IMU propagation bridges the gap), the next pose is flagged `lagging`, and the skip is counted;
a pose is always stamped with its own scan-end time, never with the time it was computed.

A long session stays bounded: the map keeps the voxels near the rig (`map_radius_m`), the trajectory
and the per-scan quality the last `pose_history_s`. Within that history any stamp can be asked for
(`pose_reply`, served as a queryable by the service) and gets the pose at that very time.
"""

from __future__ import annotations

import bisect
import threading
import time
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from schemas import Header, PointCloud, Pose, PoseQuality, PoseReply, PoseRequest, RigCalibration
from services.lio.config import LioConfig
from services.lio.core import Estimate, Lio, Scan
from services.lio.core.imu_init import ImuInitError
from services.lio.core.state import POS, ROT, State
from services.lio.core.trajectory import imu_to_frames
from umi3d.geometry import so3


@dataclass
class Output:
    """What one processed scan publishes."""

    estimate: Estimate
    poses: dict[str, Pose]  # per frame (lidar, camera, tcp)
    map: PointCloud | None
    lag_ms: float
    skipped: int


def frame_covariance(x: State, P: np.ndarray, T_imu_frame: np.ndarray) -> np.ndarray:
    """The 6×6 (rotation, translation) covariance of T_world_frame, both in the frame's own axes."""
    R_if, p_if = T_imu_frame[:3, :3], T_imu_frame[:3, 3]
    R_wf = x.R @ R_if
    J = np.zeros((6, 6))
    J[0:3, 0:3] = R_if.T  # R_wf Exp(δ_f) = R Exp(δθ) R_if
    J[3:6, 0:3] = -R_wf.T @ x.R @ so3.hat(p_if)  # p_wf = p + R p_if
    J[3:6, 3:6] = R_wf.T
    Pp = np.zeros((6, 6))
    Pp[:3, :3], Pp[:3, 3:], Pp[3:, :3], Pp[3:, 3:] = P[ROT, ROT], P[ROT, POS], P[POS, ROT], P[POS, POS]
    return J @ Pp @ J.T


def pose_message(
    x: State, P: np.ndarray, T_imu_frame: np.ndarray, frame: str, quality: PoseQuality, seq: int, source: str
) -> Pose:
    T = x.T_world_imu @ T_imu_frame
    pos, quat = so3.pose_from_T(T)
    return Pose(
        header=Header(stamp_ns=x.stamp_ns, seq=seq, frame_id="world", source=source),
        child_frame_id=frame,
        position=tuple(float(v) for v in pos),
        orientation_xyzw=tuple(float(v) for v in quat),
        velocity=tuple(float(v) for v in x.v),
        covariance=frame_covariance(x, P, T_imu_frame),
        quality=quality,
    )


class LiveLio:
    """Feeds `Lio` from a live stream and decides when to process, skip or wait."""

    def __init__(self, config: LioConfig, rig: RigCalibration, source: str = "lio") -> None:
        self.config, self.source = config, source
        self.frames = imu_to_frames(rig)
        self.lio = self._new_lio()
        self.pending: deque[tuple[Scan, int]] = deque()  # (scan, arrival monotonic ns)
        self.seq = 0
        self.skipped_total = 0
        self.init_error: str | None = None
        # Scan-end stamps with the covariance and quality of each pose, for queries (bounded by time).
        self.recent: deque[tuple[int, np.ndarray, PoseQuality]] = deque()
        # Queries arrive on the bus's threads while scans are processed: one lock guards the estimator.
        self.lock = threading.Lock()

    def _new_lio(self) -> Lio:
        cfg = self.config
        return Lio(cfg.lio, self.frames["lidar"], use_imu=cfg.use_imu, keep_trajectory_s=cfg.pose_history_s)

    def add_imu(self, t_ns: int, gyro, acc) -> bool:
        with self.lock:
            return self.lio.add_imu(t_ns, gyro, acc)

    def add_scan(self, cloud: PointCloud, arrival_ns: int | None = None) -> None:
        self.pending.append(
            (Scan.from_cloud(cloud), time.monotonic_ns() if arrival_ns is None else arrival_ns)
        )

    def process(self, now_ns: int | None = None) -> list[Output]:
        """Run every scan that can run now; returns what to publish."""
        with self.lock:
            return self._process(now_ns)

    def _process(self, now_ns: int | None) -> list[Output]:
        out: list[Output] = []
        while self.pending:
            now = time.monotonic_ns() if now_ns is None else now_ns
            scan, arrived = self.pending[0]
            waited_ms = (now - arrived) / 1e6
            if not self.lio.ready_for(scan) and waited_ms < self.config.imu_wait_ms:
                break
            skipped = 0
            # Behind: drop the oldest scans that are ready while a newer ready one waits behind them.
            while (
                len(self.pending) > 1
                and (now - self.pending[0][1]) / 1e6 > self.config.max_lag_ms
                and self.lio.ready_for(self.pending[1][0])
                and self.lio.x is not None
            ):
                self.pending.popleft()
                skipped += 1
            scan, arrived = self.pending.popleft()
            lag_ms = (now - arrived) / 1e6
            extra = []
            if skipped or lag_ms > self.config.max_lag_ms:
                extra.append("lagging")
            if not self.lio.ready_for(scan):
                extra.append("extrapolated")
            try:
                est = self.lio.step(scan)
            except ImuInitError as e:  # a moving start: say why, and try again on later data
                self.init_error = str(e)
                self.lio = self._new_lio()
                continue
            self.skipped_total += skipped
            out.append(self._output(est, extra, lag_ms, skipped))
        return out

    def _output(self, est: Estimate, extra: list[str], lag_ms: float, skipped: int) -> Output:
        q = est.quality
        if extra:
            flags = sorted(set(q.flags) | set(extra))
            q = q.model_copy(update={"flags": flags, "ok": False})
        poses: dict[str, Pose] = {}
        snippet = None
        if est.state is not None and est.P is not None:
            self._remember(est.stamp_ns, est.P, q)
            self.seq += 1
            for frame in ("lidar", "camera", "tcp"):
                poses[frame] = pose_message(
                    est.state, est.P, self.frames[frame], frame, q, self.seq, self.source
                )
            if self.seq % self.config.map_every == 0 and len(est.points_world):
                snippet = PointCloud.from_arrays(
                    Header(stamp_ns=est.stamp_ns, seq=self.seq, frame_id="world", source=self.source),
                    est.points_world,
                    np.zeros(len(est.points_world), np.uint32),
                )
        return Output(est, poses, snippet, lag_ms, skipped)

    # ---- poses at any time --------------------------------------------------------------------------
    def _remember(self, stamp_ns: int, P: np.ndarray, quality: PoseQuality) -> None:
        self.recent.append((stamp_ns, P, quality))
        horizon = stamp_ns - int(self.config.pose_history_s * 1e9)
        while len(self.recent) > 1 and self.recent[1][0] <= horizon:
            self.recent.popleft()

    def pose_reply(self, request: PoseRequest) -> PoseReply:
        """The pose of `request.frame` at `request.stamp_ns`, or why there is none (schemas.PoseReply)."""
        t = request.stamp_ns
        header = Header(stamp_ns=t, frame_id="world", source=self.source)
        with self.lock:
            at = self.lio.query(t)
            state = self.lio.x
            if at.T_world_imu is None or state is None:
                detail = {
                    "initialising": "no pose yet: the estimator is initialising",
                    "too_old": "older than the kept history (pose_history_s)",
                    "not_yet": "newer than the newest IMU sample: ask again",
                }[at.status]
                return PoseReply(
                    header=header, status=at.status, oldest_ns=at.oldest_ns, newest_ns=at.newest_ns,  # type: ignore[arg-type]
                    detail=detail,
                )  # fmt: skip
            if at.status == "predicted":
                P, quality = at.P, self.recent[-1][2] if self.recent else PoseQuality()
                quality = quality.model_copy(
                    update={"ok": False, "flags": sorted({*quality.flags, "extrapolated"})}
                )
            else:  # the covariance and quality of the scan whose update holds this part of the trajectory
                stamps = [r[0] for r in self.recent]
                k = min(bisect.bisect_left(stamps, t), len(self.recent) - 1)
                _, P, quality = self.recent[k] if self.recent else (t, None, PoseQuality())
        T_imu_frame = self.frames[request.frame]
        T = at.T_world_imu @ T_imu_frame
        pos, quat = so3.pose_from_T(T)
        x = replace(state, R=at.T_world_imu[:3, :3], p=at.T_world_imu[:3, 3])
        return PoseReply(
            header=header,
            status=at.status,  # type: ignore[arg-type]
            child_frame_id=request.frame,
            position=tuple(float(v) for v in pos),
            orientation_xyzw=tuple(float(v) for v in quat),
            covariance=None if P is None else frame_covariance(x, P, T_imu_frame),
            quality=quality,
            oldest_ns=at.oldest_ns,
            newest_ns=at.newest_ns,
        )
