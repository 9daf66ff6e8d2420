"""Camera backends behind one interface (`base.CameraBackend`): twin, GenICam (harvesters), OpenCV."""

from __future__ import annotations

import time
from pathlib import Path

from services.camera.backends.base import CameraBackend, Frame
from services.camera.config import CameraConfig

__all__ = ["CameraBackend", "Frame", "make_backend"]


def make_backend(cfg: CameraConfig) -> CameraBackend:
    if cfg.backend == "genicam":
        from services.camera.backends.genicam import GenicamCamera

        g = cfg.genicam
        return GenicamCamera(g.cti_path, g.serial, g.pixel_format, g.trigger_line, cfg.exposure_us)
    if cfg.backend == "opencv":
        from services.camera.backends.opencv import OpenCvCamera

        return OpenCvCamera(cfg.opencv.device, cfg.width, cfg.height, cfg.opencv.fps)
    return _make_twin(cfg)


def _make_twin(cfg: CameraConfig) -> CameraBackend:
    from services.camera.backends.sources import PatternSource
    from services.camera.backends.twin import TwinCamera
    from umi3d.sim.clock import FILE_NAME, RigClockModel

    if cfg.sim is None:
        raise RuntimeError("the twin camera runs only in a simulated run (umi3d up GRAPH --sim SCENARIO)")
    run_dir = Path(cfg.sim.run_dir)
    deadline = time.monotonic() + 30
    while not (run_dir / FILE_NAME).exists():  # written by the STM32 twin, which starts with us
        if time.monotonic() > deadline:
            raise RuntimeError(f"no {run_dir / FILE_NAME}: is the STM32 twin (services.sync.twin) running?")
        time.sleep(0.1)
    model = RigClockModel.load(run_dir)
    t = cfg.twin
    if t.source == "world":
        from services.camera.backends.world import ArmPoseSource, WorldSource

        arm = None
        if t.pose == "arm":
            arm = ArmPoseSource(tuple(cfg.bus.connect), cfg.rig, t.arm_node, t.arm_wait_s)
        source = WorldSource(cfg.sim.scenario, cfg.sim.seed, model.rig_t0_ns, cfg.width, cfg.height,
                             t.render_scale, t.blur_samples, arm, t.render_workers)  # fmt: skip
    else:
        source = PatternSource(cfg.width, cfg.height, cfg.sim.seed)  # type: ignore[assignment]
    return TwinCamera(
        model,
        source,
        cfg.pixel_format,
        round(cfg.exposure_us * 1000),
        round(t.delay_us * 1000),
        round(t.readout_ms * 1e6),
        set(t.miss_triggers),
        set(t.lose_frames),
        run_dir / "camera_truth.jsonl",
        t.max_fps or None,
    )
