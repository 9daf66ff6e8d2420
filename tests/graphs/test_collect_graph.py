"""The README's main job, live: `umi3d up collect --sim cup_saucer` — STM32, MID-360 and camera twins, the
sync, lidar, camera, LIO, recorder and viewer services, and the simulated operator pressing record for
each scripted episode — ends on its own with every episode recorded, complete and decodable, and every
recorded image stamped with its own trigger's true exposure (the camera twin's truth)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from services.recorder import check_episode, load_manifest, read_episode

MAX_STAMP_ERROR_NS = 100_000  # 0.1 ms: every image stamped with its own trigger's true exposure


@pytest.mark.realtime
def test_collect_graph_records_every_scripted_episode(tmp_path: Path) -> None:
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "umi3d", "up", "collect", "--sim", "cup_saucer", "--duration", "240"]
    result = subprocess.run([*cmd, "--out", str(run)], capture_output=True, text=True, timeout=400)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]
    assert "operator-twin" in result.stdout and "session complete" in result.stdout, result.stdout[-3000:]

    (session,) = (run / "recordings").iterdir()
    manifest = load_manifest(session)
    tags = [e.tags for e in manifest.episodes]
    assert len(tags) == 4 and "gripper_calibration" in tags[0], tags  # the scenario's script
    for episode in manifest.episodes:
        report = check_episode(session / episode.file)
        assert report.complete and report.decode_errors == 0, report
        # Includes: no message stamped outside the episode's interval (the recorder's hold decides the
        # samples stamped past a stop that overtook the operator's command).
        assert not report.problems, report.problems
        counts, seconds = report.recorded_counts, report.duration_s
        # Rates of the rig: 10 Hz scans, 200 Hz IMU, 20 Hz triggers; LIO poses for the scans it kept up
        # with; images as fast as the twin renders full frames on this machine (a few per second).
        assert counts["lidar/cloud"] >= 9 * seconds and counts["lidar/imu"] >= 190 * seconds, counts
        assert counts["sync/trigger"] >= 19 * seconds, counts
        assert counts["lio/camera_pose"] >= 0.5 * counts["lidar/cloud"], counts
        assert counts.get("camera/image", 0) >= seconds, counts
    assert (run / "live.rrd").stat().st_size > 100_000

    # The camera twin's truth: each trigger's real exposure, and whether the camera took it.
    truth_lines = (run / "sim" / "camera_truth.jsonl").read_text().splitlines()
    truth = {t["trigger_index"]: t for t in map(json.loads, truth_lines)}
    images = [
        m for e in manifest.episodes for _, m in read_episode(session / e.file, streams=["camera/image"])
    ]
    assert len(images) >= 4 * len(manifest.episodes), len(images)
    for img in images:
        t = truth[img.trigger_index]
        assert t["status"] == "ok", t
        assert abs(img.exposure_start_ns - t["exposure_start_ns"]) <= MAX_STAMP_ERROR_NS, (img.header, t)
        assert abs(img.exposure_end_ns - t["exposure_end_ns"]) <= MAX_STAMP_ERROR_NS, (img.header, t)
