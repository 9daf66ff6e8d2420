"""The live service as a real process on loopback zenoh: scans and IMU in at sensor rate, poses out."""

import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from schemas import Header, Health, Imu, PointCloud, Pose, PoseReply, PoseRequest
from tests.services.lio.synthetic import make_sequence
from umi3d.runtime import keys
from umi3d.runtime.bus import Bus, BusConfig
from umi3d.runtime.launcher import free_port

RIG = "wrist"


@pytest.fixture
def service(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cfg = tmp_path / "lio.yaml"
    cfg.write_text(
        yaml.safe_dump(
            {"rig": RIG, "health_period_s": 0.2, "bus": {"listen": [endpoint]}, "lio": {"max_points": 1500}}
        )
    )
    log = tmp_path / "lio.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "services.lio", "--config", str(cfg)], stdout=out, stderr=subprocess.STDOUT
        )
    bus = Bus(BusConfig(connect=[endpoint], listen=[]))
    deadline = time.monotonic() + 30
    while keys.alive(RIG, "lio") not in bus.alive(keys.all_alive(RIG)):
        assert proc.poll() is None, log.read_text()
        assert time.monotonic() < deadline, log.read_text()
        time.sleep(0.1)
    yield bus, proc, log
    bus.close()
    proc.terminate()
    assert proc.wait(20) == 0, log.read_text()


def test_service_publishes_poses_at_scan_end_stamps(service):
    bus, proc, log = service
    seq = make_sequence(duration_s=2.5, points=2500, seed=2)
    poses: list[Pose] = []
    healths: list[Health] = []
    maps: list[PointCloud] = []
    bus.subscribe(keys.stream(RIG, "lio", "pose"), Pose, poses.append)
    bus.subscribe(keys.stream(RIG, "lio", "map"), PointCloud, maps.append)
    bus.subscribe(keys.health(RIG, "lio"), Health, healths.append)
    cloud_pub = bus.publisher(keys.stream(RIG, "lidar", "cloud"), PointCloud, drop=False)
    imu_pub = bus.publisher(keys.stream(RIG, "lidar", "imu"), Imu, drop=False)
    time.sleep(0.5)  # let the subscriptions meet
    # Sensor-rate playback: IMU at 200 Hz, each scan published once its last point is measured.
    start = time.monotonic()
    t0 = seq.imu_t_ns[0]
    events = [(int(t), "imu", i) for i, t in enumerate(seq.imu_t_ns)]
    events += [(c.stamp_ns + c.period_ns, "cloud", k) for k, c in enumerate(seq.clouds)]
    events.append((events[-1][0], "empty", 0))
    for t, kind, i in sorted(events):
        delay = (t - t0) * 1e-9 - (time.monotonic() - start)
        if delay > 0:
            time.sleep(delay)
        if kind == "imu":
            imu_pub.put(Imu(header=Header(stamp_ns=t, seq=i), gyro=tuple(seq.gyro[i]), acc=tuple(seq.acc[i])))
        elif kind == "cloud":
            cloud_pub.put(seq.clouds[i])
        else:
            cloud_pub.put(PointCloud.from_arrays(Header(stamp_ns=t), np.zeros((0, 3)), np.zeros(0)))
    deadline = time.monotonic() + 10
    while len(poses) < 15 and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)
    assert len(poses) >= 15, log.read_text()
    ends = {c.stamp_ns + c.period_ns for c in seq.clouds}
    assert all(p.header.stamp_ns in ends for p in poses)  # each pose carries its own scan's time
    assert [p.header.stamp_ns for p in poses] == sorted(p.header.stamp_ns for p in poses)
    truth = seq.motion.lidar_pose(
        (np.array([p.header.stamp_ns for p in poses]) - seq.clouds[0].stamp_ns) * 1e-9
    )
    est = np.array([p.matrix() for p in poses])
    align = truth[0] @ np.linalg.inv(est[0])
    err = np.linalg.norm((align @ est)[:, :3, 3] - truth[:, :3, 3], axis=1)
    assert err.max() < 0.05
    assert poses[-1].covariance is not None and poses[-1].child_frame_id == "lidar"
    assert maps and maps[-1].header.frame_id == "world"
    assert any(h.rejected.get("empty_scan") for h in healths)
    assert "lag_ms" in healths[-1].values
    assert healths[-1].values["unobserved_walk_s"] == 0.0  # a room: every direction observed
    # Poses at any stamp through the queryable: a published stamp gives the published pose, a stamp
    # between two scans a pose between them, the future a clear "not yet"; bad requests are refused.
    key = keys.command(RIG, "lio", "pose_at")
    a, b = poses[-3], poses[-2]
    at_a = bus.request(key, PoseRequest(header=Header(stamp_ns=a.header.stamp_ns), frame="lidar"), PoseReply)
    assert at_a.status == "ok"
    np.testing.assert_allclose(at_a.position, a.position, atol=1e-6)
    mid = (a.header.stamp_ns + b.header.stamp_ns) // 2
    between = bus.request(key, PoseRequest(header=Header(stamp_ns=mid), frame="lidar"), PoseReply)
    assert between.status == "ok" and between.header.stamp_ns == mid
    d_ab = np.linalg.norm(np.subtract(b.position, a.position))
    assert np.linalg.norm(np.subtract(between.position, a.position)) <= d_ab + 1e-6
    imu = bus.request(key, PoseRequest(header=Header(stamp_ns=mid), frame="imu"), PoseReply)
    lever = np.linalg.norm(np.subtract(imu.position, between.position))  # the MID-360's IMU offset
    assert imu.child_frame_id == "imu" and lever == pytest.approx(0.0511, abs=1e-3)
    future = bus.request(key, PoseRequest(header=Header(stamp_ns=b.header.stamp_ns + 10**10)), PoseReply)
    assert future.status == "not_yet" and future.newest_ns >= b.header.stamp_ns
    with pytest.raises(RuntimeError):
        bus.request(key, Imu(header=Header(stamp_ns=mid), gyro=(0, 0, 0), acc=(0, 0, 0)), PoseReply)
    assert proc.poll() is None
