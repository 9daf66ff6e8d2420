"""End to end over real UDP and real zenoh: twin process → lidar service process → this test's bus session.

The test is the subscriber: it checks every published scan against what the twin says it sent, the IMU
count and rate, the health report when the twin goes quiet, and — with the test itself playing the LiDAR
from the LiDAR's address and ports — that hostile datagrams are counted by kind and never stop the service.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import pytest

from schemas import Health, Imu, PointCloud
from services.lidar.core import control as c
from services.lidar.core import packet as p
from services.lidar.twin_truth import Truth
from tests.fixtures.processes import interrupt
from umi3d.runtime import keys
from umi3d.runtime.bus import Bus, BusConfig
from umi3d.runtime.launcher import free_port

from .compare import assert_clouds_match_truth
from .loopback import free_lidar_ip

pytestmark = (
    pytest.mark.slow
)  # 10 s of simulated LiDAR, ray-cast by umi3d.sim: up to a minute on 2 busy cores

RIG = "test"
SCENARIO = "cup_saucer"  # the simulated rig's hand-held pick-and-place task
STREAM_S = 10.0


@dataclass
class Received:
    clouds: list[PointCloud] = field(default_factory=list)
    imu: list[Imu] = field(default_factory=list)
    health: list[Health] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def add(self, what: str):  # type: ignore[no-untyped-def]
        def handler(msg) -> None:  # type: ignore[no-untyped-def]
            with self.lock:
                getattr(self, what).append(msg)

        return handler


def start_service(lidar_ip: str, port: int, *extra: str) -> subprocess.Popen[str]:
    cmd = [
        sys.executable, "-m", "services.lidar", "--rig", RIG, "--lidar-ip", lidar_ip,
        "--point-port", "0", "--imu-port", "0", "--cmd-port", "0", "--health-period-s", "0.2",
        "--bus.connect", json.dumps([f"tcp/127.0.0.1:{port}"]), *extra,
    ]  # fmt: skip
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def listen(port: int, got: Received) -> Bus:
    """The test's session, subscribed before the service exists, so it misses nothing the service sends."""
    bus = Bus(BusConfig(listen=[f"tcp/127.0.0.1:{port}"]))
    bus.subscribe(keys.stream(RIG, "lidar", "cloud"), PointCloud, got.add("clouds"))
    bus.subscribe(keys.stream(RIG, "lidar", "imu"), Imu, got.add("imu"))
    bus.subscribe(keys.health(RIG, "lidar"), Health, got.add("health"))
    return bus


def wait_alive(bus: Bus, proc: subprocess.Popen[str]) -> None:
    deadline = time.monotonic() + 30
    while keys.alive(RIG, "lidar") not in bus.alive(keys.all_alive(RIG)):
        assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
        assert time.monotonic() < deadline, "lidar service never came up"
        time.sleep(0.1)


@dataclass
class Run:
    got: Received
    truth: dict[str, np.ndarray]
    service_rc: int
    service_log: str


@pytest.fixture(scope="module")
def e2e(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Run]:
    lidar_ip, port = free_lidar_ip(), free_port()
    truth_path = tmp_path_factory.mktemp("lidar") / "truth.npz"
    twin = subprocess.Popen(
        [sys.executable, "-m", "services.lidar.twin", "--scenario", SCENARIO, "--seed", "3",
         "--lidar-ip", lidar_ip, "--host-ip", "127.0.0.1", "--point-port", "0", "--imu-port", "0",
         "--duration-s", str(STREAM_S + 1), "--truth", str(truth_path)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    assert twin.stdout is not None and "twin ready" in twin.stdout.readline()
    got = Received()
    bus = listen(port, got)
    service = start_service(lidar_ip, port)
    wait_alive(bus, service)
    try:
        twin.wait(STREAM_S * 8 + 60)  # the world may sample slower than real time on a busy machine
        time.sleep(0.5)
        rc_log = interrupt(service)
        yield Run(got, Truth.load(truth_path), service.returncode, rc_log)
    finally:
        interrupt(twin)
        interrupt(service)
        bus.close()


# The e2e tests stream at the device's rate for 10 s and demand no lost packet and a stale report within a
# second: the service must keep up in real time, so they run in the serial real-time phase.
@pytest.mark.realtime
def test_every_scan_matches_the_twins_points(e2e: Run) -> None:
    clouds = e2e.got.clouds
    sent_s = (e2e.truth["t_ns"][-1] - e2e.truth["t_ns"][0]) / 1e9
    assert sent_s > STREAM_S
    # all but the first (partial, dropped) and the last (never closed) scan of what was sent
    assert len(clouds) >= int(sent_s * 10) - 2
    assert [c.header.seq for c in clouds] == list(range(1, len(clouds) + 1))
    assert assert_clouds_match_truth(clouds, e2e.truth) == sum(c.n_points for c in clouds)
    assert all(c.n_points == 20_000 for c in clouds)
    assert np.all(np.diff([c.header.stamp_ns for c in clouds]) == 100_000_000)


@pytest.mark.realtime
def test_imu_arrives_complete_at_200_hz_in_si_units(e2e: Run) -> None:
    imu, truth = e2e.got.imu, e2e.truth
    assert [m.header.seq for m in imu] == list(range(1, len(imu) + 1)), "gaps in the IMU stream"
    assert len(imu) == len(truth["imu_t_ns"])
    span_s = (truth["imu_t_ns"][-1] - truth["imu_t_ns"][0]) / 1e9
    assert len(imu) == round(span_s * 200) + 1 and span_s > STREAM_S
    np.testing.assert_array_equal([m.stamp_ns for m in imu], truth["imu_t_ns"])
    np.testing.assert_allclose([m.acc for m in imu], truth["imu_acc_g"] * 9.80665, rtol=1e-6)


@pytest.mark.realtime
def test_health_is_clean_and_reports_the_silence_within_a_second(e2e: Run) -> None:
    assert e2e.service_rc == 0, e2e.service_log
    last_send_ns = int(e2e.truth["last_send_host_ns"])  # health stamps are host time too
    health = e2e.got.health
    streaming = [h for h in health if h.stamp_ns < last_send_ns and h.values.get("scans", 0) > 0]
    assert streaming and not any(h.rejected for h in streaming), [h.rejected for h in streaming]
    assert streaming[-1].values["lost_packets"] == 0 and streaming[-1].values["crc_mismatches"] == 0
    stale = [h for h in health if h.stamp_ns > last_send_ns and h.values.get("points_stale") == 1.0]
    assert stale, "no health message reported the point stream stale"
    assert stale[0].stamp_ns - last_send_ns < 1_000_000_000
    assert stale[0].state == "degraded" and "stale" in (stale[0].last_error or "")


# -- hostile input -----------------------------------------------------------------------------------------


def test_hostile_datagrams_are_counted_by_kind_and_the_service_keeps_publishing() -> None:
    lidar_ip, port = free_lidar_ip(), free_port()
    got = Received()
    bus = listen(port, got)
    service = start_service(lidar_ip, port, "--configure-device", "false")
    wait_alive(bus, service)
    # The test plays the LiDAR: the service only accepts data from the LiDAR's address and ports.
    points = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    points.bind((lidar_ip, c.LIDAR_POINT_PORT))
    intruder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    intruder.bind(("127.0.0.1", 0))
    try:
        dest = discover_point_port(got)
        good = [valid_packet(i) for i in range(500)]  # 240 ms of points: 2 boundaries
        head = good[0]
        rng = np.random.default_rng(0)
        hostile = {
            "truncated": [head[:20], head[:700]],
            "oversized": [bytes(1600), head + bytes(200)],
            "wrong_version": [b"\x05" + head[1:]],
            "wrong_length": [head + b"\x00\x00"],
            "wrong_source": [head],
        }
        random_bufs = [rng.bytes(int(n)) for n in rng.integers(1, 1400, 20)]
        for i, buf in enumerate(good):
            points.sendto(buf, dest)
            if i % 50 == 10:
                for kind, bufs in hostile.items():
                    for b in bufs:
                        (intruder if kind == "wrong_source" else points).sendto(b, dest)
                for b in random_bufs[:2]:
                    points.sendto(b, dest)
                random_bufs = random_bufs[2:]
            if i % 4 == 0:
                # About the MID-360's own rate (a packet per 0.48 ms): a faster burst would overrun the
                # socket buffer where the kernel caps SO_RCVBUF at its 208 KiB default (CI machines).
                time.sleep(0.002)
        h = wait_for_health(got, lambda h: h.streams.get("point_packets", None) is not None
                            and h.streams["point_packets"].count >= 500)  # fmt: skip
        assert service.poll() is None, "the service died"
        for kind, bufs in hostile.items():
            assert h.rejected.get(kind, 0) >= 10 * len(bufs), (kind, h.rejected)
        assert sum(h.rejected.values()) == 10 * sum(len(b) for b in hostile.values()) + 20
        assert h.streams["point_packets"].count == 500
        with got.lock:
            clouds = list(got.clouds)
        assert len(clouds) == 1 and clouds[0].n_points == 20_000  # [100, 200) ms; [0, 100) is partial
    finally:
        points.close()
        intruder.close()
        bus.close()
        interrupt(service)


def valid_packet(i: int) -> bytes:
    t0 = 1_700_000_000_000_000_000 + 50_000_000  # start mid-period
    xyz = np.full((96, 3), 1.5)
    return p.encode_packet(p.point_records(xyz, np.zeros(96), np.zeros(96)), data_type=1,
                           timestamp_ns=t0 + i * 480_000, time_interval=4800, udp_cnt=i)  # fmt: skip


def discover_point_port(got: Received) -> tuple[str, int]:
    """The service bound an OS-chosen port and says which in its health."""
    h = wait_for_health(got, lambda h: "point_port" in h.values)
    return "127.0.0.1", int(h.values["point_port"])


def wait_for_health(got: Received, pred, timeout_s: float = 20.0) -> Health:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with got.lock:
            found = [h for h in got.health if pred(h)]
        if found:
            return found[-1]
        time.sleep(0.05)
    raise AssertionError("no matching health message")
