"""A small MID-360-like world for the LIO tests (lio.md Appendix A style, test-only).

Boxes in an axis-aligned room (or a featureless corridor), LiDAR rays cast from the pose at each
point's own time (so motion distortion is real), and a 200 Hz IMU from finite differences of the same
trajectory, in SI units. The motion starts after a static window so the IMU can initialise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from schemas import Header, PointCloud, RigCalibration
from umi3d.geometry import so3

G = 9.81
RIG = RigCalibration()
T_LIDAR_IMU = RIG.T_lidar_imu.matrix()
T_IMU_LIDAR = so3.inv_T(T_LIDAR_IMU)

SCENES = {
    "room": (
        np.array([-3.0, -2.5, 0.0]),
        np.array([3.0, 2.5, 3.0]),
        [
            (np.array([0.5, -1.5, 0.0]), np.array([1.7, -0.7, 0.75])),
            (np.array([-1.8, 1.0, 0.0]), np.array([-1.4, 1.4, 3.0])),
            (np.array([2.2, 0.5, 0.0]), np.array([3.0, 2.0, 1.8])),
            (np.array([-3.0, -2.5, 0.0]), np.array([-2.6, -1.0, 2.2])),
        ],
    ),
    "corridor": (np.array([-100.0, -1.0, 0.0]), np.array([100.0, 1.0, 2.5]), []),
}


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10 - 15 * x + 6 * x * x)  # C² so the IMU stays smooth


@dataclass
class Motion:
    """T_world_imu(t): a hand-like wobble (scaled by `aggressive`) plus a walk, after `static_s`."""

    aggressive: float = 1.0
    walk_m_s: float = 0.0
    static_s: float = 1.0
    ramp_s: float = 1.0

    def imu_pose(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, float))
        e = _smoothstep((t - self.static_s) / self.ramp_s)[:, None]
        s = t - self.static_s
        a = self.aggressive
        p = np.stack(
            [
                0.8 * np.sin(0.4 * s) + self.walk_m_s * s,
                0.5 * (np.sin(0.55 * s + 0.3) - np.sin(0.3)),
                0.15 * np.sin(0.9 * s),
            ],
            -1,
        )
        eul = np.stack(
            [
                a * 0.15 * np.sin(0.5 * s),
                a * 0.25 * (np.sin(0.7 * s + 0.2) - np.sin(0.2)),
                a * 0.6 * np.sin(0.3 * s) + 0.2 * s,
            ],
            -1,
        )
        p = np.array([0.0, 0.0, 1.2]) + e * p
        R = Rotation.from_euler("xyz", e * eul).as_matrix()
        return R, p

    def lidar_pose(self, t: np.ndarray) -> np.ndarray:
        R, p = self.imu_pose(t)
        return so3.make_T(R, p) @ T_IMU_LIDAR


def raycast(o: np.ndarray, d: np.ndarray, scene: str) -> np.ndarray:
    lo_r, hi_r, boxes = SCENES[scene]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t = np.where(d > 0, (hi_r - o) * inv, np.where(d < 0, (lo_r - o) * inv, np.inf)).min(1)
        for lo, hi in boxes:
            t1, t2 = (lo - o) * inv, (hi - o) * inv
            tn, tf = np.nanmax(np.minimum(t1, t2), 1), np.nanmin(np.maximum(t1, t2), 1)
            t = np.where((tn <= tf) & (tn > 1e-6) & (tn < t), tn, t)
    return t


@dataclass
class Sequence:
    clouds: list[PointCloud]
    imu_t_ns: np.ndarray
    gyro: np.ndarray
    acc: np.ndarray
    motion: Motion
    scan_ns: int


def make_sequence(
    duration_s: float = 4.0,
    points: int = 6000,
    scene: str = "room",
    motion: Motion | None = None,
    range_std: float = 0.01,
    imu_rate: float = 200.0,
    gyro_std: float = 0.0,
    acc_std: float = 0.0,
    t0_ns: int = 1_000_000_000_000,
    seed: int = 0,
) -> Sequence:
    motion = motion or Motion()
    rng = np.random.default_rng(seed)
    scan_ns = 100_000_000
    el_lo, el_hi = np.radians(-7.0), np.radians(52.0)
    clouds = []
    for k in range(int(round(duration_s / 0.1))):
        off = np.sort(rng.integers(0, scan_ns, points)).astype(np.int64)
        t = k * 0.1 + off * 1e-9
        az = rng.uniform(0, 2 * np.pi, points)
        el = np.arcsin(rng.uniform(np.sin(el_lo), np.sin(el_hi), points))
        dirs = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], -1)
        T = motion.lidar_pose(t)
        r = raycast(T[:, :3, 3], np.einsum("nij,nj->ni", T[:, :3, :3], dirs), scene)
        r = r + rng.normal(0, range_std, points)
        ok = (r > 0.1) & (r < 40)
        clouds.append(
            PointCloud.from_arrays(
                Header(stamp_ns=t0_ns + k * scan_ns, seq=k, frame_id="lidar"),
                dirs[ok] * r[ok, None],
                off[ok],
                period_ns=scan_ns,
            )
        )
    ti = np.arange(0, duration_s + 1e-9, 1 / imu_rate)
    h = 1e-4
    (_, pm), (R0, p0), (Rp, pp) = (motion.imu_pose(ti + s) for s in (-h, 0, h))
    f = np.einsum("nji,nj->ni", R0, (pp - 2 * p0 + pm) / h**2 - np.array([0, 0, -G]))
    gyro = Rotation.from_matrix(np.einsum("nji,njk->nik", R0, Rp)).as_rotvec() / h
    gyro = gyro + rng.normal(0, gyro_std, gyro.shape)
    f = f + rng.normal(0, acc_std, f.shape)
    return Sequence(clouds, t0_ns + np.round(ti * 1e9).astype(np.int64), gyro, f, motion, scan_ns)


def scans_with_imu(lio, seq: Sequence, use_imu: bool = True):  # type: ignore[no-untyped-def]
    """Feed `lio` each scan's IMU samples (to 5 ms past its end), then yield the scan for the caller to
    step: the order the live service guarantees."""
    from services.lio.core import Scan

    j = 0
    for cloud in seq.clouds:
        scan = Scan.from_cloud(cloud)
        while use_imu and j < len(seq.imu_t_ns) and seq.imu_t_ns[j] <= scan.end_ns + 5_000_000:
            lio.add_imu(int(seq.imu_t_ns[j]), seq.gyro[j], seq.acc[j])
            j += 1
        yield scan
