"""Poses anywhere in time: the corrected IMU-rate trajectory and the rig's frames on it.

Each scan adds its propagated segment (IMU knots from the previous estimate to the scan end). The
update corrects the scan-end pose; that correction is spread linearly over the segment so the stored
trajectory is continuous and passes through every estimate. Queries between knots (≤ one IMU period
apart) are SE(3)-interpolated, so an image gets the pose at its own exposure time.
"""

from __future__ import annotations

import numpy as np

from schemas import RigCalibration
from services.lio.core.propagation import Segment
from services.lio.core.state import State
from umi3d.geometry import so3

FRAMES = ("imu", "lidar", "camera", "tcp")


def imu_to_frames(rig: RigCalibration) -> dict[str, np.ndarray]:
    """T_imu_<frame> for every named frame, from the one rig calibration."""
    T_imu_lidar = so3.inv_T(rig.T_lidar_imu.matrix())
    return {
        "imu": np.eye(4),
        "lidar": T_imu_lidar,
        "camera": T_imu_lidar @ rig.T_lidar_camera.matrix(),
        "tcp": T_imu_lidar @ rig.T_lidar_tcp.matrix(),
    }


class Trajectory:
    """T_world_imu knots in time order, with the scan-end estimates and their quality."""

    def __init__(self) -> None:
        self._t: list[np.ndarray] = []
        self._R: list[np.ndarray] = []
        self._p: list[np.ndarray] = []
        self._packed: tuple[np.ndarray, np.ndarray] | None = None

    def start(self, x: State) -> None:
        self._add(np.array([x.stamp_ns]), x.R[None], x.p[None])

    def _add(self, t: np.ndarray, R: np.ndarray, p: np.ndarray) -> None:
        if self._t and len(t) and t[0] <= self._t[-1][-1]:
            keep = t > self._t[-1][-1]
            t, R, p = t[keep], R[keep], p[keep]
        if len(t):
            self._t.append(t.astype(np.int64)), self._R.append(R), self._p.append(p)
            self._packed = None

    def add_segment(self, segment: Segment, prior: State, posterior: State) -> None:
        """Store `segment` bent so that its end moves from the prior to the posterior pose."""
        t = segment.t_ns
        alpha = ((t - t[0]) / max(t[-1] - t[0], 1))[:, None]
        dtheta = so3.log(prior.R.T @ posterior.R)
        R = segment.R @ so3.exp(alpha * dtheta)
        p = segment.p + alpha * (posterior.p - prior.p)
        self._add(t[1:], R[1:], p[1:])

    def trim_before(self, t_ns: int) -> None:
        """Forget the knots older than t_ns, keeping the stored segment that holds t_ns (live sessions
        keep a bounded history; offline runs keep everything)."""
        keep = 0
        while keep + 1 < len(self._t) and self._t[keep + 1][0] <= t_ns:
            keep += 1
        if keep:
            del self._t[:keep], self._R[:keep], self._p[:keep]
            self._packed = None

    @property
    def span_ns(self) -> tuple[int, int]:
        t = self.stamps_ns()
        return int(t[0]), int(t[-1])

    def stamps_ns(self) -> np.ndarray:
        return self._pack()[0]

    def _pack(self) -> tuple[np.ndarray, np.ndarray]:
        if self._packed is None:
            t = np.concatenate(self._t)
            T = so3.make_T(np.concatenate(self._R), np.concatenate(self._p))
            self._packed = (t, T)
        return self._packed

    def covers(self, t_ns) -> np.ndarray:
        lo, hi = self.span_ns
        t_ns = np.asarray(t_ns, np.int64)
        return (t_ns >= lo) & (t_ns <= hi)

    def T_world_imu(self, t_ns) -> np.ndarray:
        """Interpolated poses at the query stamps (clamped at the ends: check `covers` first)."""
        t, T = self._pack()
        if len(t) == 1:
            return np.repeat(T, len(np.atleast_1d(t_ns)), 0)
        return so3.interpolate_poses(t, T, np.atleast_1d(np.asarray(t_ns, np.int64)))

    def T_world(self, frame_T_imu: np.ndarray, t_ns) -> np.ndarray:
        """Poses of a rig frame, given T_imu_<frame> (see `imu_to_frames`)."""
        return self.T_world_imu(t_ns) @ frame_T_imu
