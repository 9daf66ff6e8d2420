"""Camera service latency and bandwidth: `python benchmarks/camera.py [--seconds 12]`.

Runs the real chain as processes: STM32 twin (pty) -> sync service -> camera service (twin backend,
1280×1024 Bayer at 20 Hz, the service pinned to one core that nothing else here uses: the twins, the
sync service and this subscriber run on the other cores) -> a subscriber here. Prints one JSON line per
configuration: JPEG q90, raw Bayer, and the official stack's way (raw RGB8), then one comparing them.

    trigger_to_published_ms  trigger edge (its true host time) -> the service's put (zenoh's timestamp of it)
    trigger_to_received_ms   trigger edge (its true host time) -> Image received here
    frame_to_received_ms     frame handed to the service by the camera -> Image received here (our cost)
    bytes_per_s              image data published; ratio_vs_raw_rgb against 1280×1024×3 at 20 Hz (78.6 MB/s)

The twin camera exposes 2 ms and needs 3 ms to read a frame out (about a USB3 transfer of 1.3 MB), so
trigger_to_received includes 5 ms of simulated camera time.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from schemas import Image  # noqa: E402
from umi3d.runtime import keys  # noqa: E402
from umi3d.runtime.bus import Bus, BusConfig, decode_sample, published_ns  # noqa: E402
from umi3d.runtime.launcher import free_port  # noqa: E402
from umi3d.sim.clock import RigClockModel  # noqa: E402

RAW_RGB_BYTES_PER_S = 1280 * 1024 * 3 * 20
EXPOSURE_US, READOUT_MS = 2000, 3.0
CONFIGS = {
    "jpeg_q90": {"encoding": "jpeg", "jpeg_quality": 90, "pixel_format": "bayer_rggb8"},
    "raw_bayer": {"encoding": "raw", "pixel_format": "bayer_rggb8"},
    "raw_rgb8_official_style": {"encoding": "raw", "pixel_format": "rgb8"},
}


def spawn(args: list[str], log: Path, cores: set[int] | None = None) -> subprocess.Popen[bytes]:
    pin = (lambda: os.sched_setaffinity(0, cores)) if cores else None
    return subprocess.Popen(
        [sys.executable, *args], stdout=log.open("w"), stderr=subprocess.STDOUT, cwd=ROOT, preexec_fn=pin
    )


def run_config(name: str, settings: dict, seconds: float, core: int) -> dict:
    # The service gets its core to itself: everything else here (the twins, the sync service, this
    # subscriber) runs on the other cores, as on a rig where the camera has a core of its own.
    others = (os.sched_getaffinity(0) - {core}) or None
    if others:
        os.sched_setaffinity(0, others)
    run_dir = Path(tempfile.mkdtemp(prefix=f"bench-camera-{name}-"))
    port = free_port()
    bus = Bus(BusConfig(listen=[f"tcp/127.0.0.1:{port}"]))
    received: list[tuple[int, Image]] = []
    published: dict[int, int | None] = {}  # trigger index -> the service's put time (host ns)
    lock = threading.Lock()

    def on_image(sample) -> None:  # type: ignore[no-untyped-def]
        now = time.time_ns()
        img = decode_sample(sample, Image)
        with lock:
            received.append((now, img))
            published[img.trigger_index] = published_ns(sample)  # our sessions stamp every put

    bus.subscribe_raw(keys.stream("bench", "camera", "image"), on_image)
    t0 = time.time_ns() + 2_000_000_000
    common = ["--rig", "bench", "--bus.connect", json.dumps([f"tcp/127.0.0.1:{port}"])]
    config = {
        "backend": "twin",
        "width": 1280,
        "height": 1024,
        "exposure_us": EXPOSURE_US,
        **settings,
        "twin": {"readout_ms": READOUT_MS},
        "sim": {"scenario": "none", "seed": 0, "t0_ns": t0, "run_dir": str(run_dir)},
    }
    (run_dir / "camera.yaml").write_text(yaml.safe_dump(config))
    procs = [
        spawn(
            ["-m", "services.sync.twin", "--run-dir", str(run_dir), "--t0-ns", str(t0)],
            run_dir / "twin.log",
            others,
        ),
        spawn(
            ["-m", "services.sync", *common, "--node", "sync", "--port", str(run_dir / "stm32")],
            run_dir / "sync.log",
            others,
        ),
        spawn(
            ["-m", "services.camera", *common, "--node", "camera", "--config", str(run_dir / "camera.yaml")],
            run_dir / "camera.log",
            {core},
        ),
    ]
    try:
        deadline = time.monotonic() + 60
        while not received and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(1.0)  # settle: the first images queue behind the lock
        with lock:
            received.clear()
        time.sleep(seconds)
        with lock:
            got = list(received)
    finally:
        for p in reversed(procs):
            p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        bus.close()
    if not got:
        raise SystemExit(f"{name}: no images (logs in {run_dir})")
    model = RigClockModel.load(run_dir)
    trigger_host = [model.host_from_rig(model.trigger_ns(img.trigger_index)) for _, img in got]
    trig = np.array([(t - h) / 1e6 for (t, _), h in zip(got, trigger_host)])
    put_ns = [published[img.trigger_index] for _, img in got]
    if None in put_ns:
        raise SystemExit(f"{name}: images without a put timestamp (zenoh timestamping is off?)")
    pub = (np.array(put_ns, dtype=np.int64) - np.array(trigger_host, dtype=np.int64)) / 1e6
    frame_at_host = [model.host_from_rig(img.exposure_end_ns) + READOUT_MS * 1e6 for _, img in got]
    frame = np.array([(t - f) / 1e6 for (t, _), f in zip(got, frame_at_host)])
    span_s = (got[-1][0] - got[0][0]) / 1e9
    data_bytes = sum(img.data.nbytes for _, img in got[1:])
    rate = data_bytes / span_s
    return {
        "benchmark": "camera",
        "config": name,
        "width": 1280,
        "height": 1024,
        "rate_hz": 20,
        "core": core,
        "images": len(got),
        "fps": round((len(got) - 1) / span_s, 2),
        "trigger_to_published_ms_p50": round(float(np.percentile(pub, 50)), 2),
        "trigger_to_published_ms_p99": round(float(np.percentile(pub, 99)), 2),
        "trigger_to_received_ms_p50": round(float(np.percentile(trig, 50)), 2),
        "trigger_to_received_ms_p99": round(float(np.percentile(trig, 99)), 2),
        "frame_to_received_ms_p50": round(float(np.percentile(frame, 50)), 2),
        "frame_to_received_ms_p99": round(float(np.percentile(frame, 99)), 2),
        "bytes_per_s": round(rate),
        "ratio_vs_raw_rgb": round(rate / RAW_RGB_BYTES_PER_S, 4),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seconds", type=float, default=12.0)
    p.add_argument("--core", type=int, default=min(os.sched_getaffinity(0)))
    p.add_argument("--only", choices=sorted(CONFIGS), action="append")
    args = p.parse_args()
    results = {}
    for name in args.only or CONFIGS:
        results[name] = run_config(name, CONFIGS[name], args.seconds, args.core)
        print(json.dumps(results[name]), flush=True)
    if "jpeg_q90" in results and "raw_rgb8_official_style" in results:
        jpeg, peer = results["jpeg_q90"], results["raw_rgb8_official_style"]
        print(
            json.dumps(
                {
                    "benchmark": "camera",
                    "config": "jpeg_q90_vs_raw_rgb8",
                    "bytes_ratio": round(jpeg["bytes_per_s"] / peer["bytes_per_s"], 4),
                    "trigger_to_received_p99_ratio": round(
                        jpeg["trigger_to_received_ms_p99"] / peer["trigger_to_received_ms_p99"], 3
                    ),
                    "target_p99_ms": 15.0,
                    "jpeg_published_p99_within_target": jpeg["trigger_to_published_ms_p99"] <= 15.0,
                    "jpeg_received_p99_within_target": jpeg["trigger_to_received_ms_p99"] <= 15.0,
                }
            ),
            flush=True,
        )


if __name__ == "__main__":
    main()
