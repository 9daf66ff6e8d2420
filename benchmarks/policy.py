"""Policy benchmark: one JSON object per line.

1. Inference latency (p50/p99 of one observation → ActionChunk through the server's PolicyRunner: features,
   encoder, 16 DDIM steps, back to absolute poses) for the small CPU preset and for UMI's CLIP ViT-B/16
   preset (random weights: the same arithmetic). Peer: the same model denoising with all 50 training
   steps (what DDPM sampling would cost), as a ratio.
2. Training throughput (samples/s, data loading included) of the small preset on a synthetic twin
   dataset. Peer: the same optimiser steps on one batch held in memory (no data pipeline), as a ratio.
Each line says the device; with no GPU lent to this machine, GPU lines say so instead of a number.

    python benchmarks/policy.py [--runs 20] [--vit-runs 5] [--train-steps 30] [--threads 0]

3. `--train-twin DATASET` (instead of 1 and 2): the acceptance run. Trains the small preset from scratch
   on a twin dataset (`umi3d sim export` → `umi3d package`) for `--steps` (default: the preset's;
   small_cpu: 3000, 7 min on one core), then reports the validation loss (first and last evaluation)
   and, for the training split, its first episode and the validation split, the action error of the
   policy's denoised chunks beside the recorded motion and the trivial baselines (zero motion, the mean
   chunk; and constant velocity), with the ratios policy / baseline (`umi3d.train.evaluate`).

    taskset -c 1 python benchmarks/policy.py --train-twin twin.zarr.zip --threads 1
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from schemas import Header, PolicyObservation  # noqa: E402
from services.policy.core.normalizer import Normalizer
from services.policy.core.runner import PolicyRunner
from services.policy.model.config import ModelConfig, ObsLayout
from services.policy.model.policy import DiffusionPolicy
from umi3d.train.config import TrainConfig
from umi3d.train.dataset import UmiSequenceDataset
from umi3d.train.synthetic import make_episodes, write_dataset
from umi3d.train.trainer import to_device


def device_name() -> str:
    if torch.cuda.is_available():
        return torch.cuda.get_device_name(0)
    return f"cpu ({platform.processor() or platform.machine()}, {torch.get_num_threads()} torch threads)"


def emit(**fields) -> None:  # type: ignore[no-untyped-def]
    print(json.dumps(fields), flush=True)


def model_config(preset: str, fps: float) -> ModelConfig:
    cfg = TrainConfig.load(preset)
    enc = cfg.encoder.model_copy(update={"pretrained": False})
    hw = cfg.layout.image_hw or (224, 224)
    layout = ObsLayout(**{**cfg.layout.model_dump(), "dataset_fps": fps, "image_hw": hw})
    return ModelConfig(layout=layout, encoder=enc, unet=cfg.unet, diffusion=cfg.diffusion)


def fitted(cfg: ModelConfig) -> Normalizer:
    rng = np.random.default_rng(0)
    keys = {"action": 10, "robot0_eef_pos": 3, "robot0_eef_rot_axis_angle": 6, "robot0_gripper_width": 1,
            "robot0_eef_rot_axis_angle_wrt_start": 6}  # fmt: skip
    return Normalizer.fit({k: rng.normal(0, 0.05, (64, 2, d)) for k, d in keys.items()})


def observation(cfg: ModelConfig) -> PolicyObservation:
    h, (H, W), dt, t = cfg.layout.obs_horizon, cfg.layout.image_hw, cfg.layout.step_dt_ns, 10**12
    rng = np.random.default_rng(1)
    return PolicyObservation(
        header=Header(stamp_ns=t), stamps_ns=t - dt * np.arange(h - 1, -1, -1, dtype=np.int64),
        camera0_rgb=rng.integers(0, 255, (h, H, W, 3), dtype=np.uint8), eef_pos=rng.normal(0, 0.1, (h, 3)),
        eef_rot_axis_angle=rng.normal(0, 0.5, (h, 3)), gripper_width=np.full(h, 0.05),
        start_pose=np.zeros(6),
    )  # fmt: skip


def latency(preset: str, runs: int) -> None:
    cfg = model_config(preset, 20.0)
    policy = DiffusionPolicy(cfg, fitted(cfg)).eval()
    runner, o = PolicyRunner(policy), observation(cfg)
    result, ddim_steps = {}, cfg.diffusion.inference_steps
    for steps in (ddim_steps, cfg.diffusion.train_steps):
        policy.cfg.diffusion.inference_steps = steps
        runner(o)  # warm-up
        ms = [runner(o).inference_ms for _ in range(runs)]
        result[steps] = (float(np.percentile(ms, 50)), float(np.percentile(ms, 99)))
    ddim, full = result[ddim_steps], result[cfg.diffusion.train_steps]
    emit(
        bench="inference_latency", preset=preset, encoder=cfg.encoder.name, device=device_name(), runs=runs,
        ddim_steps=ddim_steps, p50_ms=round(ddim[0], 2), p99_ms=round(ddim[1], 2),
        peer=f"same model, {cfg.diffusion.train_steps} denoising steps", peer_p50_ms=round(full[0], 2),
        speedup_vs_peer=round(full[0] / ddim[0], 2),
        parameters_m=round(sum(p.numel() for p in policy.parameters()) / 1e6, 2),
    )  # fmt: skip


def training(steps: int, workdir: Path) -> None:
    path = workdir / "twin.zarr.zip"
    from schemas import RigCalibration

    camera = RigCalibration().camera.model_copy(
        update={"width": 320, "height": 256, "cx": 167.1, "cy": 119.4}
    )
    write_dataset(path, make_episodes(6, 4.0, 20.0, seed=2), camera, (224, 224))
    tc = TrainConfig.load("small_cpu")
    cfg = model_config("small_cpu", 20.0)
    data = UmiSequenceDataset(path, cfg.layout, cache_images=True)
    policy = DiffusionPolicy(cfg, Normalizer.fit(data.lowdim_samples())).train()
    opt = torch.optim.AdamW(policy.parameters(), lr=tc.lr)
    loader = torch.utils.data.DataLoader(data, batch_size=tc.batch_size, shuffle=True, drop_last=True)

    def step(batch: dict) -> None:
        loss = policy(to_device(batch, "cpu"))
        opt.zero_grad()
        loss.backward()
        opt.step()

    it = iter(loader)
    step(next(it))  # warm-up
    t0, done = time.perf_counter(), 0
    while done < steps:
        try:
            batch = next(it)
        except StopIteration:
            it = iter(loader)
            batch = next(it)
        step(batch)
        done += 1
    rate = steps * tc.batch_size / (time.perf_counter() - t0)
    fixed = next(iter(loader))
    t0 = time.perf_counter()
    for _ in range(steps):
        step(fixed)
    peer = steps * tc.batch_size / (time.perf_counter() - t0)
    emit(
        bench="training_throughput", preset="small_cpu", device=device_name(), steps=steps,
        batch_size=tc.batch_size, samples_per_s=round(rate, 1), peer="same steps on one in-memory batch",
        peer_samples_per_s=round(peer, 1), ratio_vs_peer=round(rate / peer, 3),
    )  # fmt: skip


def train_twin(dataset: Path, preset: str, steps: int | None, out: Path, samples: int, threads: int) -> None:
    from umi3d.train.evaluate import evaluate_checkpoint
    from umi3d.train.trainer import train

    cfg = TrainConfig.load(preset)
    update = {"max_steps": steps or cfg.max_steps, "threads": threads or cfg.threads, "device": "cpu"}
    cfg = cfg.model_copy(update=update)
    summary = train(dataset, cfg, out, progress=False)
    val, wall_s = summary["val"], summary["wall_s"]
    emit(
        bench="twin_training", dataset=str(dataset), preset=preset, device=device_name(),
        steps=summary["steps"], wall_s=wall_s,
        samples_per_s=round(summary["steps"] * cfg.batch_size / wall_s, 1),
        val_loss_first=round(val[0]["val/loss"], 5), val_loss_first_step=val[0]["step"],
        val_loss_last=round(val[-1]["val/loss"], 5), val_loss_last_step=val[-1]["step"],
        val_loss_ratio_last_vs_first=round(val[-1]["val/loss"] / val[0]["val/loss"], 4),
    )  # fmt: skip
    report = evaluate_checkpoint(dataset, out / "checkpoints" / "latest", samples)
    for split in ("train_episode", "train", "val"):
        if split not in report:
            continue
        r = report[split]
        ratios = {f"policy_vs_{b}_pos": round(r["policy"]["pos_mm_mean"] / r[b]["pos_mm_mean"], 3)
                  for b in ("zero_motion", "mean_chunk", "constant_velocity")}  # fmt: skip
        ratios |= {f"policy_vs_{b}_rot": round(r["policy"]["rot_deg_mean"] / r[b]["rot_deg_mean"], 3)
                   for b in ("zero_motion", "mean_chunk", "constant_velocity")}  # fmt: skip
        emit(bench="twin_action_error", split=split, step=report["step"], **r, **ratios)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=20, help="inferences per small-preset measurement")
    p.add_argument("--vit-runs", type=int, default=5, help="inferences per ViT-B/16 measurement")
    p.add_argument("--train-steps", type=int, default=30)
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: torch's default)")
    p.add_argument("--train-twin", type=Path, metavar="DATASET", help="the acceptance run on a twin dataset")
    p.add_argument("--preset", default="small_cpu", help="with --train-twin: the training preset or YAML")
    p.add_argument("--steps", type=int, help="with --train-twin: optimiser steps (default: the preset's)")
    p.add_argument("--samples", type=int, default=64, help="with --train-twin: chunks denoised per split")
    p.add_argument("--out", type=Path, help="with --train-twin: run folder (default: a temporary one)")
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.train_twin is not None:
        with tempfile.TemporaryDirectory() as tmp:
            out = args.out or Path(tmp) / "run"
            train_twin(args.train_twin, args.preset, args.steps, out, args.samples, args.threads)
        return 0
    torch.manual_seed(0)
    with torch.no_grad():
        latency("small_cpu", args.runs)
        latency("umi_clip_vit_b16", args.vit_runs)
    with tempfile.TemporaryDirectory() as tmp:
        training(args.train_steps, Path(tmp))
    if not torch.cuda.is_available():
        emit(bench="gpu", device="none", note="no GPU is lent to this task: no GPU numbers were measured")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
