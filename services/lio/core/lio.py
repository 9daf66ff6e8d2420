"""The LiDAR-inertial odometry pipeline: one `step()` per scan, in the order of the paper.

predict      IMU forward propagation to the scan end (or a constant-velocity guess without IMU)
preprocess   range gate + voxel-grid downsampling
deskew       backward propagation of every kept point to the scan-end pose
update       iterated ESKF against the voxel-plane map
assess       quality flags for the new pose
map          insert the scan with its posterior covariances
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from schemas import PoseQuality
from services.lio.core.covariance import sensor_covariance, world_covariance
from services.lio.core.deskew import constant_velocity_segment, deskew
from services.lio.core.drift import DriftCorrection
from services.lio.core.eskf import iterated_update
from services.lio.core.imu_buffer import ImuBuffer
from services.lio.core.imu_init import ImuInit, initialise
from services.lio.core.params import LioParams
from services.lio.core.preprocess import Scan, downsample
from services.lio.core.propagation import Segment, propagate
from services.lio.core.quality import assess
from services.lio.core.rows import rows
from services.lio.core.state import BA, BG, DIM, DIM_EXT, EXT_POS, EXT_ROT, GRAV, POS, ROT, VEL, State
from services.lio.core.trajectory import Trajectory
from services.lio.core.unobserved import UnobservedDirections
from services.lio.core.voxel_map import VoxelMap
from services.lio.core.zupt import PoseHistory, imu_still, zero_velocity_update
from umi3d.geometry import so3


@dataclass(frozen=True)
class Estimate:
    """The result of one scan: the state at the scan end, its covariance as reported (the filter's,
    grown along directions the LiDAR cannot see: unobserved.py) and quality, and the deskewed,
    downsampled scan in the world frame (the map snippet for the viewer)."""

    stamp_ns: int
    state: State | None
    P: np.ndarray | None
    quality: PoseQuality
    points_world: np.ndarray


def initial_covariance(dim: int) -> np.ndarray:
    """P0 at the end of the static window. The world frame is defined by that pose, so pose and
    velocity are nearly exact; the gyro bias was measured; the acc bias is unknown (≈ 3 cm/s²)."""
    P = np.zeros((dim, dim))
    for block, var in ((ROT, 1e-6), (POS, 1e-8), (VEL, 1e-6), (BG, 1e-6), (BA, 1e-3), (GRAV, 1e-6)):
        P[block, block] = np.eye(3) * var
    if dim == DIM_EXT:  # a factory extrinsic: ~0.5° and ~1 cm
        P[EXT_ROT, EXT_ROT], P[EXT_POS, EXT_POS] = np.eye(3) * 1e-4, np.eye(3) * 1e-4
    return P


@dataclass(frozen=True)
class PoseAt:
    """The answer to `Lio.query`: a status, and for `ok`/`predicted` the pose (and for `predicted` its
    covariance; on the corrected trajectory that of the covering scan is the caller's to look up)."""

    status: str  # ok | predicted | not_yet | too_old | initialising
    T_world_imu: np.ndarray | None = None
    P: np.ndarray | None = None
    oldest_ns: int | None = None
    newest_ns: int | None = None


class Lio:
    """Scans and IMU samples in, poses with quality out. Without IMU (`use_imu=False`) it runs as
    LiDAR-only odometry with a constant-velocity prior."""

    def __init__(
        self,
        params: LioParams,
        T_imu_lidar: np.ndarray,
        use_imu: bool = True,
        keep_trajectory_s: float | None = None,
    ) -> None:
        """`keep_trajectory_s`: how much corrected trajectory to keep for queries (None: all, offline)."""
        self.params, self.use_imu = params, use_imu
        self.keep_trajectory_ns = None if keep_trajectory_s is None else int(keep_trajectory_s * 1e9)
        self.T_imu_lidar = np.asarray(T_imu_lidar, float)
        self.imu = ImuBuffer()
        self.map = VoxelMap(params)
        self.trajectory = Trajectory()
        self.x: State | None = None
        self.P: np.ndarray | None = None
        self.init_report: ImuInit | None = None
        self._prev: State | None = None  # LiDAR-only: the estimate before x, for the velocity
        self.dim = DIM_EXT if params.estimate_extrinsic else DIM
        self.history = PoseHistory()
        self.still = False  # whether the last scan got a zero-velocity update
        self.drift = DriftCorrection()  # offline: the axial drift the ZUPTs revealed (drift.py)
        self.unobserved = UnobservedDirections(params.degenerate_acc_std_m_s2)  # for the reported P

    # ---- inputs -----------------------------------------------------------------------------------
    def add_imu(self, t_ns: int, gyro, acc) -> bool:
        return self.imu.add(t_ns, gyro, acc)

    def ready_for(self, scan: Scan) -> bool:
        """True when the IMU covers the scan (always, in LiDAR-only mode)."""
        return not self.use_imu or (self.imu.last_ns is not None and self.imu.last_ns >= scan.end_ns)

    # ---- the pipeline -----------------------------------------------------------------------------
    def step(self, scan: Scan) -> Estimate:
        if self.x is None and not self._initialise(scan):
            return Estimate(
                scan.end_ns, None, None, PoseQuality(ok=False, flags=["initialising"]), np.empty((0, 3))
            )
        assert self.x is not None and self.P is not None
        x_prior, P_prior, segment = self._predict(scan.end_ns)
        points, t_ns = downsample(scan, self.params)
        points = deskew(points, t_ns, segment, x_prior.T_imu_lidar)
        cov = sensor_covariance(points, self.params.range_std_m, self.params.bearing_std_deg)
        if len(self.map) == 0:  # the first scan defines the map (and the pose it is seen from)
            x, P, quality = x_prior, P_prior, PoseQuality()
            self._insert(x, np.zeros_like(P), points, cov)
        else:
            result = iterated_update(x_prior, P_prior, points, cov, self.map, self.params)
            x, P = result.state, result.P
            if not self.use_imu:
                x = self._with_velocity(x)
            quality = assess(result, x_prior, self.params, float(np.linalg.norm(segment.omega[-1])))
            self.still = self.use_imu and self.params.zupt and self._is_still(x, result.weak)
            unseen_vel_cov = None
            if self.use_imu:
                self.drift.observe(x.stamp_ns, self.still, x.v, result.weak)
                # The velocity variance the stretch of motion built along what the LiDAR cannot see,
                # before this scan's rest (if it is one) ends the stretch.
                unseen_vel_cov = self.unobserved.velocity_covariance(x.stamp_ns)
                self.unobserved.update(x.stamp_ns, result.weak, self.still)
            if self.still:
                x, P = zero_velocity_update(x, P, self.params.zupt_vel_std_m_s, unseen_vel_cov)
            if not {"diverged", "jump", "lost"} & set(quality.flags):  # a bad pose never enters the map
                self._insert(x, P, points, cov)
        self._prev, self.x = self.x, x
        self.P = P if self.use_imu else P_prior
        self.trajectory.add_segment(segment, x_prior, x)
        self.history.add(x)
        self.imu.trim_before(x.stamp_ns)
        if self.keep_trajectory_ns is not None:
            self.trajectory.trim_before(x.stamp_ns - self.keep_trajectory_ns)
        return Estimate(
            x.stamp_ns,
            x,
            self.unobserved.reported(P, x.stamp_ns),
            quality,
            points @ x.T_world_lidar[:3, :3].T + x.T_world_lidar[:3, 3],
        )

    def _is_still(self, x: State, weak: np.ndarray) -> bool:
        """Both sensors agree the rig has been still over the last zupt_window_s (zupt.py)."""
        t0 = x.stamp_ns - int(self.params.zupt_window_s * 1e9)
        if self.imu.first_ns is None or self.imu.first_ns > t0:
            return False
        return self.history.still(x, weak, self.params) and imu_still(
            self.imu.samples().between(t0, x.stamp_ns), x, self.params
        )

    def _initialise(self, scan: Scan) -> bool:
        """Set the world frame: from the static IMU window, or at the first scan without IMU."""
        if not self.use_imu:
            # Without gravity the world is simply the IMU frame at the end of the first scan.
            self.x = State.at_rest(scan.end_ns, np.eye(3), np.zeros(3), np.zeros(3), self.T_imu_lidar)
            self.P = np.zeros((6, 6))
            self.trajectory.start(self.x)
            return True
        first = self.imu.first_ns
        t_init = None if first is None else first + int(self.params.init_duration_s * 1e9)
        if t_init is None or self.imu.last_ns is None or self.imu.last_ns < t_init or scan.stamp_ns < t_init:
            return False
        samples = self.imu.samples()
        static = samples.between(first, t_init)
        self.init_report = initialise(static, self.params)
        self.x = State.at_rest(
            t_init,
            self.init_report.R_world_imu,
            self.init_report.gravity_world,
            self.init_report.gyro_bias,
            self.T_imu_lidar,
        )
        self.P = initial_covariance(self.dim)
        self.trajectory.start(self.x)
        return True

    def _predict(self, end_ns: int) -> tuple[State, np.ndarray, Segment]:
        assert self.x is not None and self.P is not None
        if self.use_imu:
            return propagate(self.x, self.P, self.imu.samples().between(self.x.stamp_ns, end_ns), self.params)
        # Constant velocity: repeat the last inter-scan motion, scaled to this interval.
        T_prev, T_now = (self._prev or self.x).T_world_imu, self.x.T_world_imu
        dt_prev = max(self.x.stamp_ns - (self._prev or self.x).stamp_ns, 1)
        delta = so3.inv_T(T_prev) @ T_now
        ratio = (end_ns - self.x.stamp_ns) / dt_prev
        xi = np.concatenate([so3.log(delta[:3, :3]), delta[:3, 3]]) * ratio
        T_pred = T_now @ so3.make_T(so3.exp(xi[:3]), xi[3:])
        x_pred = replace(self.x, stamp_ns=end_ns, R=T_pred[:3, :3], p=T_pred[:3, 3])
        p = self.params
        P = np.diag(np.repeat([p.lidar_only_rot_std_rad**2, p.lidar_only_pos_std_m**2], 3))
        return x_pred, P, constant_velocity_segment(self.x.stamp_ns, end_ns, T_now, T_pred)

    def _with_velocity(self, x: State) -> State:
        dt = max((x.stamp_ns - self.x.stamp_ns) * 1e-9, 1e-9)  # type: ignore[union-attr]
        return replace(x, v=(x.p - self.x.p) / dt)  # type: ignore[union-attr]

    def _insert(self, x: State, P: np.ndarray, points_lidar: np.ndarray, cov_lidar: np.ndarray) -> None:
        p_imu = x.lidar_to_imu(points_lidar)
        p_world = p_imu @ x.R.T + x.p
        # The map is a window of map_radius_m around the rig: points beyond it are not inserted, and
        # voxels left behind are evicted once some lie 25 % beyond it (in batches, not every scan).
        radius = self.params.map_radius_m
        near = np.flatnonzero(np.max(np.abs(p_world - x.p), axis=1) <= radius)
        # World covariances only for the points a voxel still takes: most land in full ones.
        taken = near[self.map.accepts(rows(p_world, near))]
        cov_w = world_covariance(rows(p_imu, taken), rows(cov_lidar, taken), x.R @ x.R_il, x.R, P[:6, :6])
        self.map.insert(rows(p_world, taken), cov_w)
        if self.map.farthest(x.p) > 1.25 * radius:
            self.map.evict_far(x.p, radius)

    # ---- queries ----------------------------------------------------------------------------------
    def query(self, t_ns: int) -> PoseAt:
        """T_world_imu at any time: on the corrected trajectory within the processed span (`ok`), IMU-
        propagated from the last estimate up to the newest IMU sample (`predicted`, with its propagated
        covariance), else why not (`initialising`, `too_old`, `not_yet`)."""
        if self.x is None or self.P is None:
            return PoseAt("initialising")
        lo, _ = self.trajectory.span_ns
        newest = self.x.stamp_ns if not self.use_imu else max(self.x.stamp_ns, self.imu.last_ns or 0)
        if t_ns < lo:
            return PoseAt("too_old", oldest_ns=lo, newest_ns=newest)
        if t_ns <= self.x.stamp_ns:
            return PoseAt("ok", self.trajectory.T_world_imu(t_ns)[0], None, lo, newest)
        if t_ns > newest:
            return PoseAt("not_yet", oldest_ns=lo, newest_ns=newest)
        x, P, _ = propagate(self.x, self.P, self.imu.samples().between(self.x.stamp_ns, t_ns), self.params)
        return PoseAt("predicted", x.T_world_imu, self.unobserved.reported(P, t_ns), lo, newest)
