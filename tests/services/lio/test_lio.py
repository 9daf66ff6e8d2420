"""The whole pipeline on a short synthetic room run: accuracy, determinism, LiDAR-only mode, flags."""

import numpy as np
import pytest

from services.lio.core.imu_init import ImuInitError
from services.lio.core.lio import Lio
from services.lio.core.params import LioParams
from tests.services.lio.synthetic import T_IMU_LIDAR, Motion, make_sequence, scans_with_imu
from umi3d.geometry import so3


@pytest.fixture(scope="module")
def room():
    return make_sequence(duration_s=4.0, points=5000, gyro_std=0.002, acc_std=0.02, seed=3)


# These synthetic scans are 4–5 k points, a quarter of the MID-360's: bigger voxels fill their planes.
SPARSE = LioParams(voxel_size_m=0.5)


def run(seq, use_imu=True, params=None):
    lio = Lio(params or SPARSE, T_IMU_LIDAR, use_imu=use_imu)
    out = []
    for scan in scans_with_imu(lio, seq, use_imu):
        assert lio.ready_for(scan)
        out.append(lio.step(scan))
    return lio, out


def origin_aligned_error(seq, estimates):
    est = [e for e in estimates if e.state is not None]
    t = np.array([e.stamp_ns for e in est])
    T_est = np.array([e.state.T_world_lidar for e in est])
    T_gt = seq.motion.lidar_pose((t - seq.clouds[0].stamp_ns) * 1e-9)
    align = T_gt[0] @ so3.inv_T(T_est[0])
    T = align @ T_est
    return np.linalg.norm(T[:, :3, 3] - T_gt[:, :3, 3], axis=1), so3.rotation_angle_deg(
        T[:, :3, :3], T_gt[:, :3, :3]
    )


def test_lio_tracks_the_room(room):
    lio, est = run(room)
    assert est[0].quality.flags == ["initialising"]  # the static second
    pos, rot = origin_aligned_error(room, est)
    assert np.sqrt(np.mean(pos**2)) < 0.02 and rot.max() < 0.5
    tracked = [e for e in est if e.state is not None][1:]
    assert all(e.quality.ok for e in tracked), [e.quality.flags for e in tracked if not e.quality.ok]
    assert min(e.quality.matched_points for e in tracked) > 500
    assert abs(lio.init_report.mean_acc_norm_m_s2 - 9.81) < 0.05


def test_lio_is_deterministic(room):
    _, a = run(room)
    _, b = run(room)
    for ea, eb in zip(a, b):
        if ea.state is None:
            continue
        assert ea.state.T_world_lidar.tobytes() == eb.state.T_world_lidar.tobytes()
        assert ea.P.tobytes() == eb.P.tobytes()


def test_lidar_only_mode_tracks_without_imu(room):
    _, est = run(room, use_imu=False)
    assert all(e.state is not None for e in est)
    pos, rot = origin_aligned_error(room, est)
    assert np.sqrt(np.mean(pos**2)) < 0.05 and rot.max() < 2.0


def test_moving_start_is_refused():
    seq = make_sequence(duration_s=1.0, points=500, motion=Motion(static_s=0.0, ramp_s=0.1, aggressive=3.0))
    with pytest.raises(ImuInitError, match="static start"):
        run(seq)


@pytest.fixture(scope="module")
def corridor():
    motion = Motion(aggressive=0.3, walk_m_s=0.6)
    return make_sequence(
        duration_s=5.0, points=4000, scene="corridor", motion=motion, gyro_std=0.001, acc_std=0.01, seed=4
    )


def test_corridor_is_flagged_degenerate_along_its_axis_and_held_by_the_imu(corridor):
    _, est = run(corridor)
    tracked = [e for e in est if e.state is not None][1:]
    degenerate = [e for e in tracked if "degenerate" in e.quality.flags]
    assert len(degenerate) >= 0.9 * len(tracked)
    axis = np.array([e.quality.degenerate_direction for e in degenerate])
    assert np.all(np.abs(axis[:, 0]) > 0.95)  # world x is the corridor (the start faces along it)
    pos, _ = origin_aligned_error(corridor, est)
    # Measured 24 mm over these 5 s (seeds 0-5 of this synthetic corridor: 10-30 mm, the same spread with
    # the bearing noise modelled at 0.15° instead of 0.05°); without the remapping, 0.36 m (below).
    assert pos.max() < 0.04


def test_reported_covariance_along_the_corridor_grows_while_the_filter_stays(corridor):
    lio, est = run(corridor)
    tracked = [e for e in est if e.state is not None and "degenerate" in e.quality.flags]
    first, last = tracked[0], tracked[-1]
    # Dead reckoning since the rig left its static start (the last ZUPT, within 0.5 s of the first
    # degenerate scan): σ = ½ · 0.01 m/s² · τ², measured 0.081 m after 4.0 s.
    tau = (last.stamp_ns - first.stamp_ns) * 1e-9 - 0.5
    assert np.sqrt(last.P[3, 3]) > 0.5 * 0.01 * tau**2 > 0.06
    assert np.sqrt(lio.P[3, 3]) < 0.02  # the filter's own P claims millimetres (the reason for this)
    across_up = np.abs(np.diag(last.P)[4:6] - np.diag(lio.P)[4:6])
    assert np.all(across_up < 1e-4 * last.P[3, 3])  # grown along the axis only


def test_corridor_without_solution_remapping_drifts_more(corridor):
    # Without remapping the LiDAR's spurious axial information (plane-fit noise) steers the estimate
    # along the axis: measured 36 cm over these 5 s against 24 mm with it (ZUPT changes neither: the
    # walk never pauses).
    _, with_remap = run(corridor)
    _, without = run(corridor, params=LioParams(voxel_size_m=0.5, project_degenerate=False))
    pos_with, _ = origin_aligned_error(corridor, with_remap)
    pos_without, _ = origin_aligned_error(corridor, without)
    assert pos_without.max() > 0.2
    assert pos_without.max() > 10 * pos_with.max()


def test_online_extrinsic_estimation_corrects_a_wrong_rotation():
    seq = make_sequence(
        duration_s=6.0, points=4000, motion=Motion(aggressive=2.0), gyro_std=0.002, acc_std=0.02, seed=3
    )
    wrong = T_IMU_LIDAR @ so3.make_T(so3.exp([0.0, 0.0, np.radians(0.5)]), [0.01, -0.005, 0.0])

    def final_error(estimate: bool) -> tuple[float, float]:
        lio = Lio(SPARSE.model_copy(update={"estimate_extrinsic": estimate}), wrong)
        for scan in scans_with_imu(lio, seq):
            lio.step(scan)
        E = so3.inv_T(T_IMU_LIDAR) @ lio.x.T_imu_lidar
        return float(np.degrees(np.linalg.norm(so3.log(E[:3, :3])))), float(np.linalg.norm(E[:3, 3]))

    rot_fixed, pos_fixed = final_error(False)
    rot_est, pos_est = final_error(True)
    assert rot_fixed == pytest.approx(0.5, abs=1e-9)
    assert rot_est < 0.25  # measured 0.10° after 6 s; the lever arm converges slower (needs rotation)
    assert pos_est <= pos_fixed + 1e-3
