"""The twin camera on a real clock, the OpenCV backend on a real video file, the GenICam error path."""

from __future__ import annotations

import json
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from services.camera.backends.genicam import GenicamCamera
from services.camera.backends.opencv import OpenCvCamera
from services.camera.backends.sources import PatternSource, read_index
from services.camera.backends.twin import TwinCamera
from services.camera.backends.world import WorldSource
from services.camera.core import TriggerPairer
from umi3d.sim import load_scenario
from umi3d.sim.clock import RigClockModel
from umi3d.sim.worker import TWIN_SESSION_S


def test_twin_frames_arrive_after_their_exposure_with_truth(tmp_path: Path) -> None:
    model = RigClockModel.for_sim(time.time_ns(), drift_ppm=50)
    cam = TwinCamera(
        model,
        PatternSource(1280, 1024),
        "bayer_rggb8",
        4_000_000,
        20_000,
        6_000_000,
        miss_triggers={3},
        lose_frames={5},
        truth_path=tmp_path / "truth.jsonl",
    )
    cam.open()
    frames = []
    try:
        while len(frames) < 10:
            f = cam.read(2.0)
            assert f is not None
            frames.append(f)
    finally:
        cam.close()
    truth = [json.loads(line) for line in (tmp_path / "truth.jsonl").read_text().splitlines()]
    ok = [t for t in truth if t["status"] == "ok"]
    assert [t["status"] for t in truth[:6]] == ["ok", "ok", "ok", "missed", "ok", "lost"]
    for f, t in zip(frames, ok):
        assert read_index(f.pixels) == t["trigger_index"] and f.frame_counter == t["frame_counter"]
        end_host = model.host_from_rig(t["exposure_end_ns"])
        assert f.host_ns - end_host >= 6_000_000  # never before the exposure ended and was read out
    counters = [f.frame_counter for f in frames]
    assert counters[:6] == [0, 1, 2, 3, 5, 6]  # missed: no count; lost: a gap


def read_truth(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def collect(cam: TwinCamera, n: int) -> list:
    cam.open()
    frames = []
    try:
        while len(frames) < n:
            f = cam.read(5.0)
            assert f is not None
            frames.append(f)
    finally:
        cam.close()
    return frames


@pytest.mark.parametrize("workers", [1, 2])
def test_world_frames_show_the_world_during_their_own_exposure(tmp_path: Path, workers: int) -> None:
    """Each frame equals an offline render of its own trigger's exposure, not of an earlier one, and comes
    in trigger order also when two renderers work side by side."""
    rig_t0_ns = 1_790_000_000_000_000_000
    world = load_scenario("cup_saucer", seed=2, duration_s=TWIN_SESSION_S, start_ns=rig_t0_ns)
    exposure_ns = 4_000_000
    source = WorldSource("cup_saucer", 2, rig_t0_ns, 320, 256, scale=0.25, workers=workers)
    # Once the renderer runs, the clocks are set so that the frames fall in the first demo's first reach,
    # where the rig moves.
    t_now_s = world.truth.episodes[1].start_s + 3.6
    model = RigClockModel(rig_t0_ns, time.time_ns() - round(t_now_s * 1e9), rig_t0_ns // 10**9 - 10)
    cam = TwinCamera(model, source, "rgb8", exposure_ns, truth_path=tmp_path / "truth.jsonl")
    assert cam.workers == workers
    frames = collect(cam, 6)
    truth = read_truth(tmp_path / "truth.jsonl")
    ok = [t for t in truth if t["status"] == "ok"]
    assert {t["status"] for t in truth} <= {"ok", "busy"} and len(ok) >= len(frames)
    assert [f.frame_counter for f in frames] == sorted(f.frame_counter for f in frames)
    camera, clean = world.camera(scale=0.25), world.camera(scale=0.25, noise_dn=0.0)
    changed = 0
    for f, t in zip(frames, ok):
        start = t["exposure_start_ns"]
        assert f.frame_counter == t["frame_counter"] and f.exposure_ns == exposure_ns
        np.testing.assert_array_equal(f.pixels, world.render(camera, start, exposure_ns))
        # The check has teeth: one trigger period earlier the world looked different.
        now, before = (world.render(clean, s, exposure_ns).astype(int) for s in (start, start - 50_000_000))
        changed += np.abs(now - before).mean() > 0.3  # at rest: < 0.01
    assert changed >= len(frames) // 2


def test_a_camera_slower_than_its_trigger_skips_triggers_without_shifting_pairs(tmp_path: Path) -> None:
    model = RigClockModel.for_sim(time.time_ns())
    exposure_ns, delay_ns = 4_000_000, 20_000
    cam = TwinCamera(model, PatternSource(1280, 1024), "mono8", exposure_ns, delay_ns, 6_000_000,
                     truth_path=tmp_path / "truth.jsonl", max_fps=7.0)  # fmt: skip
    frames = collect(cam, 6)
    truth = read_truth(tmp_path / "truth.jsonl")
    statuses = [t["status"] for t in truth]
    # 7 fps: every third trigger (150 ms apart) is taken, the two between come while the camera is busy.
    first = statuses.index("ok")
    assert statuses[first : first + 16] == (["ok", "busy", "busy"] * 6)[:16]
    ok = [t for t in truth if t["status"] == "ok"]
    assert [read_index(f.pixels) for f in frames] == [t["trigger_index"] for t in ok[:6]]
    assert [f.frame_counter for f in frames] == list(range(6))  # busy triggers do not count
    assert cam.busy == statuses.count("busy")

    # The service's pairing: every frame gets the trigger it was exposed for, the skipped ones are counted.
    pairer = TriggerPairer(delay_ns + exposure_ns, max_latency_ns=40_000_000, timeout_ns=500_000_000)
    k_first, k_last = ok[0]["trigger_index"], ok[5]["trigger_index"]
    events = [
        (model.host_from_rig(model.trigger_ns(k)) + 1_000_000, "t", k) for k in range(k_first - 2, k_last + 1)
    ]
    events += [(f.host_ns, "f", f) for f in frames]
    paired = []
    for host, kind, item in sorted(events, key=lambda e: e[0]):
        if kind == "t":
            pairer.add_trigger(item, model.trigger_ns(item))
        else:
            pairer.add_frame(item)
        paired += pairer.poll(host, model.rig_from_host)
    assert [p.trigger_index for p in paired] == [t["trigger_index"] for t in ok[:6]]
    assert pairer.counts.get("trigger_without_frame") == 2 * 5


def test_opencv_backend_reads_a_video_file_frame_by_frame(tmp_path: Path) -> None:
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 20.0, (320, 240))
    for i in range(5):
        writer.write(np.full((240, 320, 3), 40 * i, np.uint8))
    writer.release()
    cam = OpenCvCamera(str(path))
    cam.open()
    frames = [cam.read(1.0) for _ in range(6)]
    cam.close()
    got = [f for f in frames if f is not None]
    assert [f.frame_counter for f in got] == [0, 1, 2, 3, 4] and got[0].encoding == "bgr8"
    assert [int(f.pixels.mean() + 20) // 40 for f in got] == [0, 1, 2, 3, 4]


def test_opencv_backend_says_what_is_wrong_with_a_missing_camera(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError, match="cannot open camera"):
        OpenCvCamera(str(tmp_path / "nothing.avi")).open()


def test_genicam_backend_explains_what_it_needs(tmp_path: Path) -> None:
    cam = GenicamCamera(tmp_path / "missing.cti")
    with pytest.raises(RuntimeError, match="harvesters|GenTL producer"):
        cam.open()
    with pytest.raises(ValueError, match="pixel format"):
        GenicamCamera(tmp_path / "x.cti", pixel_format="YUV422")
