"""Real scans by others (referenced in ../shared/data, never copied: Newer College is BY-NC-SA).

Newer College (gtsam_points test data): raw Ouster scans with per-point times and a deskewed
reference. The reference motion is read off the data as one rigid fit per 5 ms of points (an IMU-rate
trajectory); our undistortion driven by that motion must reproduce the reference points.
small_gicp pair: a real scan pair with a reference transform, registered LiDAR-only from identity.
"""

from pathlib import Path

import numpy as np
import pytest

from services.lio.core.covariance import sensor_covariance, world_covariance
from services.lio.core.deskew import deskew
from services.lio.core.eskf import iterated_update
from services.lio.core.params import LioParams
from services.lio.core.preprocess import Scan, downsample
from services.lio.core.propagation import Segment
from services.lio.core.state import State
from services.lio.core.voxel_map import VoxelMap
from tests.fixtures.shared_data import SHARED_DATA
from umi3d.geometry import so3

NEWER = SHARED_DATA / "gtsam_points-testdata" / "newer_06"
PAIR = SHARED_DATA / "small_gicp-pair"


def need(path: Path) -> Path:
    assert path.exists(), f"{path} is missing: the real-data checks read ../shared/data beside the repo"
    return path


def rigid_fit(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares R, t with b ≈ R a + t (Umeyama, no scale)."""
    ma, mb = a.mean(0), b.mean(0)
    U, _, Vt = np.linalg.svd((a - ma).T @ (b - mb))
    R = Vt.T @ np.diag([1, 1, np.sign(np.linalg.det(Vt.T @ U.T))]) @ U.T
    return R, mb - R @ ma


def reference_motion(raw: np.ndarray, ref: np.ndarray, t_ns: np.ndarray, knots: int = 20) -> Segment:
    edges = np.linspace(t_ns.min(), t_ns.max() + 1, knots + 1).astype(np.int64)
    b = np.searchsorted(edges, t_ns, side="right") - 1
    Rs, ps, tk = [], [], []
    for j in range(knots):
        m = b == j
        if m.sum() < 50:
            continue
        R, p = rigid_fit(raw[m], ref[m])
        Rs.append(R), ps.append(p), tk.append(int(t_ns[m].mean()))
    R, p, tk = np.array(Rs), np.array(ps), np.array(tk, np.int64)
    dt = (np.diff(tk) * 1e-9)[:, None]
    omega = so3.log(np.einsum("kji,kjl->kil", R[:-1], R[1:])) / dt
    v = np.diff(p, axis=0) / dt
    return Segment(tk, R, p, np.vstack([v, v[-1:]]), omega, np.zeros_like(omega))


@pytest.mark.parametrize("k", [0, 1, 2])
def test_newer_college_undistortion_reproduces_reference(k):
    raw = np.fromfile(need(NEWER / f"raw_{k:02d}.bin"), np.float32).reshape(-1, 3).astype(float)
    ref = np.fromfile(NEWER / f"deskewed_{k:02d}.bin", np.float32).reshape(-1, 3).astype(float)
    t_ns = np.round(np.fromfile(NEWER / f"times_{k:02d}.bin", np.float32).astype(float) * 1e9).astype(
        np.int64
    )
    raw = raw * [-1.0, -1.0, 1.0]  # the reference frame is turned 180° about z (gtsam_points' test)
    seg = reference_motion(raw, ref, t_ns)
    out = deskew(raw, t_ns, seg, np.eye(4)) @ seg.R[-1].T + seg.p[-1]  # scan-end frame → reference frame
    err = np.linalg.norm(out - ref, axis=1)
    rigid = np.linalg.norm(raw @ seg.R[-1].T + seg.p[-1] - ref, axis=1)  # no undistortion
    # Measured: median 2.5 / 3.4 / 13.5 mm against 187 / 193 / 857 mm without undistortion; what is
    # left is the reference motion's own content between 5 ms knots (it falls with denser knots).
    assert np.median(err) < 0.03 * np.median(rigid)
    assert np.median(err) < (0.005 if k < 2 else 0.02)


def read_ply(path: Path) -> np.ndarray:
    data = need(path).read_bytes()
    head = data.index(b"end_header\n") + len(b"end_header\n")
    n = int(
        next(ln for ln in data[:head].decode().splitlines() if ln.startswith("element vertex")).split()[-1]
    )
    return np.frombuffer(data[head : head + 16 * n], np.float32).reshape(n, 4)[:, :3].astype(float)


def test_small_gicp_pair_lidar_only_registration():
    target, source = read_ply(PAIR / "target.ply"), read_ply(PAIR / "source.ply")
    T_ref = np.loadtxt(PAIR / "T_target_source.txt")
    params = LioParams(
        voxel_size_m=1.0,
        downsample_m=0.25,
        max_points=5000,
        max_range_m=100.0,
        plane_max_eigen_m2=0.01,
        max_iterations=20,
    )

    def points(xyz):
        return downsample(Scan(0, 0, xyz, np.zeros(len(xyz), np.int64)), params)[0]

    vmap = VoxelMap(params)
    tgt = points(target)
    vmap.insert(
        tgt, world_covariance(tgt, sensor_covariance(tgt, 0.02, 0.15), np.eye(3), np.eye(3), np.zeros((6, 6)))
    )
    src = points(source)
    x = State.at_rest(0, np.eye(3), np.zeros(3), np.zeros(3), np.eye(4))
    P = np.diag([0.1**2] * 3 + [1.0**2] * 3)  # from identity: the pair is ~0.5 m apart
    for _ in range(3):  # re-centre the prior like a LiDAR-only odometry step would
        x = iterated_update(x, P, src, sensor_covariance(src, 0.02, 0.15), vmap, params).state
    E = so3.inv_T(T_ref) @ x.T_world_lidar
    # Measured: 19.6 mm, 0.36° (small_gicp's own GICP / VGICP land 7 / 19 mm, 0.33 / 0.38° from it).
    assert np.linalg.norm(E[:3, 3]) < 0.03
    assert np.degrees(np.linalg.norm(so3.log(E[:3, :3]))) < 0.5
