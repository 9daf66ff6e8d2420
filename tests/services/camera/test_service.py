"""STM32 twin -> sync service -> camera service (twin backend) as real processes over a pty and zenoh:
exposure stamps equal the twin's truth, drops are reported and never shift later pairings."""

from __future__ import annotations

import json
import time

import yaml

from schemas import Health, Image
from services.camera.backends.sources import read_index
from tests.services.sync.helpers import Rig

MAX_STAMP_ERROR_NS = 100_000  # 0.1 ms


def test_images_carry_their_own_trigger_and_true_exposure(rig: Rig) -> None:
    t0 = time.time_ns() + 3_000_000_000
    model = rig.start_twin(
        "--drift-ppm", "50", "--trigger-phase-us", "2500", "--fault", "corrupt@6", t0_ns=t0
    )
    config = {
        "backend": "twin",
        "width": 1280,
        "height": 1024,
        "exposure_us": 4000,
        "exposure_delay_us": 20,
        "encoding": "jpeg",
        "jpeg_quality": 90,
        "twin": {"delay_us": 20, "readout_ms": 6, "miss_triggers": [200], "lose_frames": [230, 231]},
        "sim": {"scenario": "none", "seed": 0, "t0_ns": t0, "run_dir": str(rig.run_dir)},
    }
    (rig.run_dir / "camera.yaml").write_text(yaml.safe_dump(config))
    images, health = rig.collect("camera", "image", Image), rig.collect("camera", "health", Health)
    rig.start_service("sync", "--port", str(rig.run_dir / "stm32"))
    rig.start_service("camera", "--config", str(rig.run_dir / "camera.yaml"))
    rig.wait_alive("camera")
    assert images.wait_for(lambda m: True, timeout=40), rig.log("camera")
    first_truth = json.loads((rig.run_dir / "camera_truth.jsonl").open().readline())["trigger_index"]
    assert images.items[0].trigger_index < first_truth + 200, "images began after the injected drops"
    images.wait_for(lambda m: m.trigger_index >= first_truth + 300, timeout=60)
    assert rig.alive("camera") and rig.alive("sync"), rig.log("camera") + rig.log("sync")

    truth = {t["trigger_index"]: t for t in map(json.loads, (rig.run_dir / "camera_truth.jsonl").open())}
    got = [m for m in images.items if isinstance(m, Image)]
    assert len(got) >= 150
    for img in got:
        t = truth[img.trigger_index]
        assert t["status"] == "ok"
        assert abs(img.exposure_start_ns - t["exposure_start_ns"]) <= MAX_STAMP_ERROR_NS
        assert abs(img.exposure_end_ns - t["exposure_end_ns"]) <= MAX_STAMP_ERROR_NS
        assert img.exposure_start_ns == model.trigger_ns(img.trigger_index) + 20_000
        assert read_index(img.pixels()) == img.trigger_index  # the picture is the one that trigger took
    dropped = {k for k, t in truth.items() if t["status"] != "ok"}
    assert len(dropped) == 3
    indices = [img.trigger_index for img in got]
    assert indices == sorted(set(indices))
    assert not dropped & set(indices)
    between = [k for k in range(indices[0], indices[-1] + 1) if k not in indices]
    assert dropped <= set(between)  # the dropped ones are missing, and (per image, above) nothing shifted
    # Images travel with DROP congestion control (a sensor never waits for a slow bus). Under the parallel
    # suite's load on a 2-core VM, zenoh's TX queue has now and then dropped an image on its way to this
    # subscriber (one, and once seven in a row, in about one run in four). The service itself paired and
    # published them: it counts exactly the 3 injected triggers without a frame (below), and a frame it
    # lost would be a fourth.
    bus_lost = set(between) - dropped
    assert len(bus_lost) <= 0.05 * (indices[-1] - indices[0]), sorted(bus_lost)

    h = health.wait_for(lambda m: m.values.get("trigger_without_frame", 0) >= 3, timeout=10)
    assert h, [m.values for m in health.items[-2:]]
    values = h[-1].values
    assert values["trigger_without_frame"] == 3 and values.get("counter_mismatch") == 1
    assert values.get("frame_without_trigger", 0) == 0
