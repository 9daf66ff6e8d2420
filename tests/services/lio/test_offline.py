"""`umi3d lio run` on real MCAP episodes: outputs, determinism, sessions in parallel past failures."""

import csv
import json

import numpy as np
import pytest

from services.lio.core import LioParams
from services.lio.offline import main, run_episode
from services.lio.outputs import CAMERA_COLUMNS, read_tum
from tests.services.lio.episodes import write_episode
from tests.services.lio.synthetic import RIG, Motion, make_sequence
from umi3d.geometry import so3


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    seq = make_sequence(duration_s=3.0, points=4000, gyro_std=0.002, acc_std=0.02, seed=5)
    return seq, write_episode(seq, tmp_path_factory.mktemp("ep") / "episode_0000.mcap")


def test_episode_outputs_are_correct_and_deterministic(episode, tmp_path):
    seq, path = episode
    s1 = run_episode(path, tmp_path / "a", LioParams())
    run_episode(path, tmp_path / "b", LioParams())
    for name in (
        "trajectory.tum",
        "camera_trajectory.csv",
        "tcp_trajectory.tum",
        "quality.csv",
        "summary.json",
    ):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    assert s1["counts"]["scans"] == 30 and s1["counts"]["scans_unprocessed"] == 0
    assert s1["longest_unobserved_walk_s"] == 0.0  # a room: the LiDAR sees every direction
    assert abs(s1["imu_init"]["mean_acc_norm_m_s2"] - 9.81) < 0.05
    # The LiDAR trajectory follows the truth (origin-aligned).
    t, T = read_tum(tmp_path / "a" / "trajectory.tum")
    T_gt = seq.motion.lidar_pose((t - seq.clouds[0].stamp_ns) * 1e-9)
    T = (T_gt[0] @ so3.inv_T(T[0])) @ T
    assert np.sqrt(np.mean(np.sum((T[:, :3, 3] - T_gt[:, :3, 3]) ** 2, axis=1))) < 0.02
    # One camera row per image, UMI's columns; rows before initialisation are lost, the rest are not.
    rows = list(csv.reader((tmp_path / "a" / "camera_trajectory.csv").read_text().splitlines()))
    assert rows[0] == CAMERA_COLUMNS and len(rows) - 1 == 60
    lost = [r[3] == "true" for r in rows[1:]]
    first_ok = lost.index(False)
    assert first_ok == 10 and not any(lost[first_ok:])  # the world starts after the 0.5 s init window
    # Camera poses are the LiDAR poses moved through the rig calibration at the image's own time.
    stamp = float(rows[-1][1])
    T_cam = so3.T_from_pose(
        np.array([float(v) for v in rows[-1][5:8]]), np.array([float(v) for v in rows[-1][8:12]])
    )
    assert np.isfinite(T_cam).all() and stamp > 0
    t_tcp, T_tcp = read_tum(tmp_path / "a" / "tcp_trajectory.tum")
    assert len(t_tcp) == 60 - first_ok and t_tcp[-1] == int(round(stamp * 1e6)) * 1000
    T_cam_tcp = so3.inv_T(RIG.T_lidar_camera.matrix()) @ RIG.T_lidar_tcp.matrix()
    np.testing.assert_allclose(T_tcp[-1], T_cam @ T_cam_tcp, atol=1e-6)


def test_a_corridor_episode_reports_how_long_it_walked_unobserved(tmp_path):
    motion = Motion(static_s=1.0, walk_m_s=0.6)
    seq = make_sequence(duration_s=3.5, points=3000, scene="corridor", motion=motion, seed=4)
    summary = run_episode(write_episode(seq, tmp_path / "corridor.mcap"), tmp_path / "out", LioParams())
    assert summary["flags"].get("degenerate", 0) >= 20
    # The walk after the 1 s static start, without a rest: the last 2.5 s of the episode.
    assert 2.0 <= summary["longest_unobserved_walk_s"] <= 2.6


def test_session_runs_in_parallel_and_survives_a_bad_episode(episode, tmp_path, capsys):
    seq, path = episode
    session = tmp_path / "session"
    session.mkdir()
    (session / "episode_0000.mcap").write_bytes(path.read_bytes())
    (session / "episode_0001.mcap").write_bytes(b"not an mcap file")
    moving = make_sequence(
        duration_s=1.5, points=1000, motion=Motion(static_s=0.0, ramp_s=0.1, aggressive=3.0)
    )
    write_episode(moving, session / "episode_0002.mcap")
    code = main(["run", str(session), "--out", str(tmp_path / "out"), "--jobs", "2"])
    err = capsys.readouterr().err
    assert code == 1
    assert "episode_0001.mcap" in err and "static start" in err
    summary = json.loads((tmp_path / "out" / "episode_0000" / "summary.json").read_text())
    assert summary["counts"]["scans"] == 30
    assert not (tmp_path / "out" / "episode_0002" / "trajectory.tum").exists()


def test_lidar_only_episode(episode, tmp_path):
    seq, _ = episode
    path = write_episode(seq, tmp_path / "noimu.mcap", imu=False)
    s = run_episode(path, tmp_path / "o", LioParams())
    assert s["mode"] == "lidar_only" and s["imu_init"] is None
    t, T = read_tum(tmp_path / "o" / "trajectory.tum")
    assert len(t) == 30
