"""`python -m services.policy`: the diffusion policy as a node.

Inputs: `image` (Image from the wrist camera) and `state` (RobotState, 100 Hz), kept in bounded
histories. While running, every `replan_steps` action steps it assembles the observation at the newest
image's capture time, publishes it on `observation`, denoises a chunk and publishes it on `actions`
(what the robot node executes). Queryables under `umi3d/<rig>/<node>/cmd/`:
  infer    PolicyObservation → ActionChunk (a malformed observation is answered with the reason)
  control  EpisodeEvent start | stop | status → EpisodeEvent status (start also resets the start pose)
Health values: inference_ms (last), inference_ms_p50/p99, chunks.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np

from schemas import ActionChunk, EpisodeEvent, Header, Image, PolicyObservation, RobotState
from services.policy.config import PolicyConfig
from umi3d.runtime import keys
from umi3d.runtime.service import Input, Node, Ports, run_service

CONFIG = PolicyConfig
PORTS = Ports(
    inputs={"image": Input(Image, "camera/image"), "state": Input(RobotState, "robot/state")},
    outputs={"actions": ActionChunk, "observation": PolicyObservation},
)


def image_transform(cfg: PolicyConfig, meta: dict, image_hw: tuple[int, int]):  # type: ignore[no-untyped-def]
    """The shared transform with the dataset's settings (crop, mask) unless the config overrides them."""
    import cv2

    from umi3d.dataset.image_transform import ImageTransform

    packaged = meta.get("dataset_attrs", {}).get("umi3d", {}).get("config", {}).get("image", {})
    crop = cfg.crop_ratio or packaged.get("crop_ratio", 1.0)
    mask_path = cfg.mask or (Path(packaged["mask"]) if packaged.get("mask") else None)
    mask = None
    if mask_path is not None:
        if not mask_path.is_file():
            raise FileNotFoundError(f"the policy was trained with gripper mask {mask_path}: set mask to it")
        mask = cv2.imread(str(mask_path), cv2.IMREAD_GRAYSCALE) > 0
    return ImageTransform.from_intrinsics(cfg.load_rig().camera, image_hw, crop), mask


def run(node: Node[PolicyConfig]) -> None:
    import torch

    from services.policy.core.assemble import NotReadyError, ObservationAssembler, Tolerances
    from services.policy.core.runner import BadObservationError, PolicyRunner
    from services.policy.model.checkpoint import load_policy
    from umi3d.dataset.episode import to_rgb
    from umi3d.geometry import so3

    cfg = node.config
    # OpenMP threads spinning against busy cores cost tens of ms per op: leave cores to the other services.
    torch.set_num_threads(cfg.threads or max(1, (os.cpu_count() or 2) // 2))
    if cfg.checkpoint is None:
        raise ValueError("no checkpoint: set --checkpoint to a folder written by umi3d train")
    device = (
        "cuda" if cfg.device == "auto" and torch.cuda.is_available() else cfg.device.replace("auto", "cpu")
    )
    policy, meta = load_policy(cfg.checkpoint, cfg.use_ema, device)
    if cfg.inference_steps:
        policy.cfg.diffusion.inference_steps = cfg.inference_steps
    layout = policy.cfg.layout
    transform, mask = image_transform(cfg, meta, tuple(layout.image_hw))
    runner = PolicyRunner(policy, device, cfg.seed)
    tol = Tolerances(layout.step_dt_ns // 2, int(cfg.state_hold_ms * 1e6), int(cfg.state_wait_ms * 1e6))
    assembler = ObservationAssembler(layout, cfg.history_s, tol)
    actions, observations = node.output("actions", drop=False), node.output("observation")
    running = threading.Event()
    if cfg.autostart:
        running.set()
    h = node.health
    chunks = 0

    def on_image(msg: Image) -> None:
        # Decoded and transformed only if an observation takes it (a few of the 20 a second).
        try:
            assembler.add_image(msg.header.stamp_ns, lambda: transform(to_rgb(msg), mask))
        except ValueError as e:
            h.reject("bad_image", str(e))

    def on_state(msg: RobotState) -> None:
        T = so3.T_from_pose(msg.tcp_position, msg.tcp_orientation_xyzw)
        try:
            assembler.add_state(msg.header.stamp_ns, T, msg.gripper_width_m)
        except ValueError as e:
            h.reject("bad_state", str(e))

    def report() -> None:
        lat = np.asarray(runner.latencies_ms)
        if len(lat):
            h.set("inference_ms", lat[-1])
            h.set("inference_ms_p50", float(np.percentile(lat, 50)))
            h.set("inference_ms_p99", float(np.percentile(lat, 99)))
        h.set("chunks", chunks)
        h.set("running", float(running.is_set()))

    def on_infer(request: PolicyObservation) -> ActionChunk:
        try:
            chunk = runner(request, source=node.id)
        except BadObservationError as e:
            h.reject(e.reason, str(e))
            raise
        report()
        return chunk

    def on_control(event: EpisodeEvent) -> EpisodeEvent:
        if event.kind == "start":
            assembler.reset()
            running.set()
        elif event.kind == "stop":
            running.clear()
        state = "running" if running.is_set() else "stopped"
        return EpisodeEvent(
            header=Header(stamp_ns=event.header.stamp_ns, source=node.id), kind="status", note=state
        )

    node.subscribe("image", on_image)
    node.subscribe("state", on_state)
    node.bus.queryable(keys.command(cfg.rig, node.id, "infer"), PolicyObservation, on_infer, name="infer")
    node.bus.queryable(keys.command(cfg.rig, node.id, "control"), EpisodeEvent, on_control, name="control")
    node.log.info(
        "policy %s: %s, step %.1f ms", cfg.checkpoint, policy.cfg.encoder.name, layout.step_dt_ns / 1e6
    )
    period_s = cfg.replan_steps * layout.step_dt_ns / 1e9
    last_image = None
    while not node.stop.is_set():
        if not running.is_set() or assembler.newest_image_ns in (None, last_image):
            node.wait(0.005)
            continue
        try:
            observation = assembler.assemble(seq=chunks, source=node.id)
        except NotReadyError as e:
            if e.reason != "state_pending":
                h.reject(e.reason, str(e))
            node.wait(0.002 if e.reason == "state_pending" else 0.02)
            continue
        last_image = observation.header.stamp_ns
        observations.put(observation)
        try:
            chunk = runner(observation, seq=chunks, source=node.id)
        except BadObservationError as e:  # e.g. a non-finite pose from the robot: counted, never fatal
            h.reject(e.reason, str(e))
            continue
        actions.put(chunk)
        chunks += 1
        report()
        node.wait(max(0.0, period_s - chunk.inference_ms / 1e3))


def main(argv: list[str] | None = None) -> int:
    return run_service("policy", PolicyConfig, PORTS, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
