"""A free-running camera (OpenCV backend on a video file) as a real process on loopback zenoh: without
the STM32's clock its frames have no rig time, so each is counted and dropped, and the service keeps
running."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
import yaml

from schemas import Health, Image
from tests.services.sync.helpers import Rig

FRAMES = 25


def test_frames_before_the_first_time_sync_are_counted_and_dropped(rig: Rig, tmp_path: Path) -> None:
    video = tmp_path / "frames.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 20.0, (320, 240))
    for i in range(FRAMES):
        writer.write(np.full((240, 320, 3), 8 * i, np.uint8))
    writer.release()
    config = {"backend": "opencv", "encoding": "jpeg", "opencv": {"device": str(video)}}
    (tmp_path / "camera.yaml").write_text(yaml.safe_dump(config))
    images, health = rig.collect("camera", "image", Image), rig.collect("camera", "health", Health)
    rig.start_service("camera", "--config", str(tmp_path / "camera.yaml"))
    rig.wait_alive("camera")

    done = health.wait_for(lambda m: m.rejected.get("no_rig_clock", 0) >= FRAMES, timeout=20)
    assert done, [m.rejected for m in health.items[-2:]] or rig.log("camera")
    assert done[-1].rejected == {"no_rig_clock": FRAMES}  # each frame once, nothing else went wrong
    assert "before the first TimeSync" in (done[-1].last_error or "")
    time.sleep(1.0)  # a service that stays up after its file ran out, with nothing published
    assert rig.alive("camera"), rig.log("camera")
    assert images.items == []
