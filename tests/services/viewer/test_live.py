"""The live viewer as a process on the bus: it shows the rig's streams, saves an .rrd, and its web
viewer listens on loopback only."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

from tests.services.recorder.helpers import RIG, publish, publisher_result
from tests.services.viewer.test_replay_rrd import entities
from umi3d.runtime import keys
from umi3d.runtime.bus import Bus, BusConfig
from umi3d.runtime.launcher import free_port


def descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = {pid}, [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in out:
                out.add(child)
                todo.append(child)
    return out


def listening_addresses(pid: int) -> set[str]:
    """Local addresses of the TCP sockets a process and its descendants listen on, from `ss`."""
    out = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True, check=True).stdout
    pids = descendants(pid)
    return {line.split()[3] for line in out.splitlines() if any(f"pid={p}," in line for p in pids)}


def test_live_viewer_shows_the_streams_and_serves_on_loopback_only(tmp_path: Path) -> None:
    port, grpc_port, web_port = free_port(), free_port(), free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    rrd = tmp_path / "live.rrd"
    cfg = {
        "rig": RIG,
        "bus": {"listen": [endpoint]},
        "serve": True,
        "grpc_port": grpc_port,
        "web_port": web_port,
        "save_rrd": str(rrd),
        "rate_hz": 20.0,
        "health_period_s": 0.5,
        "inputs": {"gripper": "gripper/width", "clock": "sync/time", "camera_pose": "sync/camera_pose"},
    }
    (tmp_path / "viewer.yaml").write_text(yaml.safe_dump(cfg))
    log = open(tmp_path / "viewer.log", "w")  # noqa: SIM115
    proc = subprocess.Popen(
        [sys.executable, "-m", "services.viewer", "--config", str(tmp_path / "viewer.yaml")],
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        with Bus(BusConfig(connect=[endpoint], listen=[])) as bus:
            deadline = time.monotonic() + 60
            while keys.alive(RIG, "viewer") not in bus.alive(keys.all_alive(RIG)):
                assert proc.poll() is None, (tmp_path / "viewer.log").read_text()
                assert time.monotonic() < deadline, "viewer never came up"
                time.sleep(0.2)
        wanted = {f"127.0.0.1:{grpc_port}", f"127.0.0.1:{web_port}"}
        while not wanted <= (addresses := listening_addresses(proc.pid)):  # the web viewer starts in run()
            assert time.monotonic() < deadline, f"rerun server never listened: {addresses}"
            time.sleep(0.2)
        assert f"127.0.0.1:{grpc_port}" in addresses and f"127.0.0.1:{web_port}" in addresses, addresses
        assert all(a.startswith(("127.0.0.1:", "[::1]:")) for a in addresses), addresses
        publisher_result(publish(endpoint, 4.0, 6, "--wait", "any"), timeout=90)
        time.sleep(0.5)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(30)
        log.close()
    assert proc.returncode == 0, (tmp_path / "viewer.log").read_text()
    # The rerun server (a native binary under a Python wrapper) went with the viewer.
    out = subprocess.run(["ss", "-ltnH"], capture_output=True, text=True, check=True).stdout
    assert not any(a in out.split() for a in wanted), out
    got = entities(rrd)
    for entity, column in {
        "/world/lidar": "Transform3D:translation",
        "/world/camera": "Transform3D:translation",
        "/world/lidar/scan": "Points3D:positions",
        "/world/map": "Points3D:positions",
        "/camera/image": "EncodedImage:blob",
        "/gripper/width_mm": "Scalars:scalars",
        "/sync/host_offset_ms": "Scalars:scalars",
        "/health/lio": "TextDocument:text",
        "/world/trajectory/lidar": "LineStrips3D:strips",
    }.items():
        assert column in got.get(entity, {}), f"{entity} missing; have {sorted(got)}"
    # Latest-value buffers: at most one image per viewer tick, never a backlog of them.
    assert 10 <= len(got["/camera/image"]["EncodedImage:blob"]) <= 4.0 * 20 + 5
