"""Camera service: frames from a backend, each paired with its STM32 trigger, stamped, published."""

from __future__ import annotations

import threading
import time

from schemas import CameraTrigger, Image, TimeSync
from services.camera.backends import make_backend
from services.camera.config import CameraConfig
from services.camera.core import EncodedFrame, TriggerPairer, encode_frame, make_image
from umi3d.runtime.rigclock import RigClock
from umi3d.runtime.service import Input, Node, Ports, run_service

PORTS = Ports(
    inputs={"trigger": Input(CameraTrigger, "sync/trigger"), "clock": Input(TimeSync, "sync/clock")},
    outputs={"image": Image},
)


def run(node: Node[CameraConfig]) -> None:
    cfg = node.config
    exposure_ns, delay_ns = round(cfg.exposure_us * 1000), round(cfg.exposure_delay_us * 1000)
    quality = cfg.jpeg_quality if cfg.encoding == "jpeg" else None
    clock = RigClock()
    pairer: TriggerPairer[EncodedFrame] = TriggerPairer(
        delay_ns + exposure_ns,
        max_latency_ns=round(cfg.max_frame_latency_ms * 1e6),
        timeout_ns=round(cfg.pair_timeout_ms * 1e6),
        event_wait_ns=round(cfg.event_wait_ms * 1e6),
    )
    lock = threading.Lock()  # triggers arrive in zenoh's thread, frames in this one

    def on_trigger(t: CameraTrigger) -> None:
        with lock:
            pairer.period_ns = round(1e9 / t.rate_hz)
            pairer.add_trigger(t.index, t.header.stamp_ns)

    node.subscribe("clock", clock.update)
    node.subscribe("trigger", on_trigger)
    images = node.output("image")
    backend = make_backend(cfg)
    backend.open()
    node.log.info("camera backend %s, %s", cfg.backend, f"JPEG q{quality}" if quality else "raw")

    def publish(frame: EncodedFrame, start_ns: int, trigger_index: int) -> None:
        images.put(make_image(frame, start_ns, frame.exposure_ns or exposure_ns, trigger_index, node.id))
        node.health.set("frame_to_publish_ms", (time.time_ns() - frame.host_ns) / 1e6)

    try:
        while not node.stop.is_set():
            # A frame held for its trigger event is looked at again in 1 ms, not at the next frame.
            raw = backend.read(0.001 if pairer.waiting else 0.05)
            if not backend.triggered:
                if raw is not None:
                    free_run(node, clock, raw, quality, publish, exposure_ns, cfg.opencv.latency_ms)
                continue
            # Encoded on arrival, before pairing: a frame whose trigger event is late waits while it is
            # compressed, not after.
            frame = encode_frame(raw, quality) if raw is not None else None
            with lock:
                if frame is not None:
                    pairer.add_frame(frame)
                paired = pairer.poll(time.time_ns(), clock.to_rig)
                counts = dict(pairer.counts)
            for p in paired:
                publish(p.frame, p.trigger_rig_ns + delay_ns, p.trigger_index)
            for name, n in counts.items():
                node.health.set(name, n)
    finally:
        backend.close()


def free_run(node, clock, raw, quality, publish, exposure_ns, latency_ms) -> None:  # type: ignore[no-untyped-def]
    """No trigger: the exposure ended `latency_ms` before the frame arrived, converted to rig time. A
    frame from before the first TimeSync has no rig time: it is dropped before it is encoded."""
    end = clock.to_rig(raw.host_ns - round(latency_ms * 1e6))
    if end is None:
        node.health.reject("no_rig_clock", "free-running frame before the first TimeSync")
        return
    frame = encode_frame(raw, quality)
    publish(frame, end - (frame.exposure_ns or exposure_ns), -1)


def main(argv: list[str] | None = None) -> int:
    return run_service("camera", CameraConfig, PORTS, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
