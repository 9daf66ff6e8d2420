"""The live wrapper: waiting for IMU cover, skipping honestly when behind, pose messages."""

import numpy as np
import pytest

from services.lio.config import LioConfig
from services.lio.core.lio import initial_covariance
from services.lio.core.state import DIM, State
from services.lio.live import LiveLio, frame_covariance
from tests.services.lio.synthetic import RIG, make_sequence
from umi3d.geometry import so3


@pytest.fixture(scope="module")
def seq():
    return make_sequence(duration_s=2.5, points=3000, seed=7)


def feed_imu(live, seq, until_ns):
    for t, g, a in zip(seq.imu_t_ns, seq.gyro, seq.acc):
        if t <= until_ns:
            live.add_imu(int(t), g, a)


def test_scans_wait_for_imu_and_poses_carry_scan_end_stamps(seq):
    live = LiveLio(LioConfig(), RIG)
    now = 0
    outputs = []
    for cloud in seq.clouds:
        end = cloud.stamp_ns + cloud.period_ns
        feed_imu(live, seq, end - 20_000_000)  # IMU not yet past the scan end
        live.add_scan(cloud, arrival_ns=now)
        assert live.process(now_ns=now + 1_000_000) == []  # waits
        feed_imu(live, seq, end + 5_000_000)
        outputs += live.process(now_ns=now + 2_000_000)
        now += 100_000_000
    assert len(outputs) == len(seq.clouds)
    tracked = [o for o in outputs if o.poses]
    assert len(tracked) >= 15
    for i, o in enumerate(tracked):
        pose = o.poses["lidar"]
        assert pose.header.stamp_ns == o.estimate.stamp_ns
        assert o.skipped == 0 and "lagging" not in pose.quality.flags
        assert pose.quality.ok or i < 5  # the map is still thin over the first scans
        assert set(o.poses) == {"lidar", "camera", "tcp"} and o.map is not None


def test_falling_behind_skips_old_scans_and_says_so(seq):
    live = LiveLio(LioConfig(max_lag_ms=250), RIG)
    feed_imu(live, seq, seq.imu_t_ns[-1])
    for cloud in seq.clouds[:12]:  # until tracking
        live.add_scan(cloud, arrival_ns=0)
        live.process(now_ns=0)
    # Eight scans arrive while the estimator was busy for 800 ms.
    for k, cloud in enumerate(seq.clouds[12:20]):
        live.add_scan(cloud, arrival_ns=k * 100_000_000)
    out = live.process(now_ns=800_000_000)
    first = out[0]
    assert first.skipped >= 4 and "lagging" in first.poses["lidar"].quality.flags
    assert not first.poses["lidar"].quality.ok
    # The pose is stamped with the scan it belongs to, the newest one still within the lag budget.
    assert first.estimate.stamp_ns == seq.clouds[12 + first.skipped].stamp_ns + seq.scan_ns
    assert live.skipped_total == sum(o.skipped for o in out)
    assert not live.pending


def test_frame_covariance_matches_sampling():
    """The published 6×6 covariance is that of T_world_frame, checked by sampling the state."""
    rng = np.random.default_rng(0)
    x = State(
        0,
        so3.exp([0.3, -0.2, 1.0]),
        np.array([1.0, 2.0, 0.5]),
        np.zeros(3),
        np.zeros(3),
        np.zeros(3),
        np.array([0, 0, -9.81]),
        np.eye(3),
        np.zeros(3),
    )
    P = initial_covariance(DIM)
    P[:6, :6] = np.diag([1e-4, 2e-4, 3e-4, 1e-4, 4e-4, 2e-4])
    T_if = so3.make_T(so3.exp([0.1, 0.5, 0.0]), [0.05, -0.1, 0.2])
    T0 = x.T_world_imu @ T_if
    samples = []
    for _ in range(4000):
        dx = np.zeros(DIM)
        dx[:6] = rng.multivariate_normal(np.zeros(6), P[:6, :6])
        T = x.boxplus(dx).T_world_imu @ T_if
        d = so3.inv_T(T0) @ T  # in the frame's own axes
        samples.append(np.r_[so3.log(d[:3, :3]), d[:3, 3]])
    np.testing.assert_allclose(np.cov(np.array(samples).T), frame_covariance(x, P, T_if), atol=3e-5)


def test_poses_can_be_asked_for_at_any_stamp_of_the_kept_history(seq):
    from schemas import Header, PoseRequest

    live = LiveLio(LioConfig(pose_history_s=1.0), RIG)

    def ask(t_ns, frame="camera"):
        return live.pose_reply(PoseRequest(header=Header(stamp_ns=int(t_ns)), frame=frame))

    assert ask(seq.imu_t_ns[0]).status == "initialising"
    last = seq.clouds[-1]
    feed_imu(live, seq, last.stamp_ns + 50_000_000)  # IMU half-way into the last scan
    for cloud in seq.clouds[:-1]:
        live.add_scan(cloud, arrival_ns=0)
        live.process(now_ns=0)
    done = live.lio.x.stamp_ns
    # Between two scan ends: the corrected trajectory at that very time, in the asked frame.
    t = done - 130_000_000
    reply = ask(t)
    assert reply.status == "ok" and reply.header.stamp_ns == t and reply.child_frame_id == "camera"
    T_cam = live.lio.trajectory.T_world(live.frames["camera"], [t])[0]
    np.testing.assert_allclose(reply.pose().matrix(), T_cam, atol=1e-9)
    truth = seq.motion.lidar_pose(np.array([(t - seq.clouds[0].stamp_ns) * 1e-9]))[0]
    T_lidar = ask(t, "lidar").pose().matrix()
    first = live.lio.trajectory.stamps_ns()[0]
    assert reply.quality.ok and reply.covariance.shape == (6, 6)
    # (the world frame differs from the test's by the start pose: compare motion since the history start)
    T0 = ask(first, "lidar").pose().matrix()
    truth0 = seq.motion.lidar_pose(np.array([(first - seq.clouds[0].stamp_ns) * 1e-9]))[0]
    rel_est, rel_true = so3.inv_T(T0) @ T_lidar, so3.inv_T(truth0) @ truth
    assert np.linalg.norm(rel_est[:3, 3] - rel_true[:3, 3]) < 0.01
    # Past the last scan but within the IMU: propagated, flagged, with a covariance of its own.
    predicted = ask(done + 30_000_000)
    assert predicted.status == "predicted" and "extrapolated" in predicted.quality.flags
    assert not predicted.quality.ok and predicted.covariance is not None
    # Beyond the IMU, and older than the kept second: no pose, and why.
    assert ask(seq.imu_t_ns[-1] + 10**9).status == "not_yet"
    old = ask(done - 2_000_000_000)
    assert old.status == "too_old" and old.pose() is None
    assert old.oldest_ns >= done - 1_200_000_000 and old.newest_ns >= done
    # The history is bounded: about pose_history_s of scans are remembered.
    assert len(live.recent) <= 12
