"""The training loop of `umi3d train`: UMI's recipe on our dataset reader, one process or many.

    fit the normaliser → AdamW (encoder at 0.1× lr when pretrained), warm-up + cosine → per step:
    diffusion loss, optimiser step, EMA update → every `val_every_steps`: validation loss and the
    action error of denoised chunks (EMA weights) → checkpoints `latest/` (resumable) and `best/`.

Under `torchrun` (WORLD_SIZE > 1) each process takes its slice of every epoch's permutation, gradients
are averaged by DistributedDataParallel (NCCL on GPUs, gloo on CPUs), and only rank 0 logs and saves.
Every random draw comes from seeded generators, so a run and its resumed copy take identical steps.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from services.policy.core.normalizer import Normalizer
from services.policy.model.checkpoint import save_policy
from services.policy.model.config import ModelConfig, ObsLayout
from services.policy.model.ema import EMA
from services.policy.model.policy import DiffusionPolicy
from umi3d.train.config import TrainConfig
from umi3d.train.dataset import UmiSequenceDataset, describe, val_mask
from umi3d.train.metrics import RunLog, action_errors
from umi3d.train.state import load_train_state, save_train_state


@dataclass
class Dist:
    rank: int = 0
    world: int = 1
    local_rank: int = 0

    @property
    def main(self) -> bool:
        return self.rank == 0


def init_distributed(device: str) -> Dist:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Dist()
    import torch.distributed as tdist

    tdist.init_process_group(backend="nccl" if device == "cuda" else "gloo")
    return Dist(tdist.get_rank(), world, int(os.environ.get("LOCAL_RANK", "0")))


def pick_device(choice: str) -> str:
    if choice == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if choice == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("device: cuda requested, but torch sees no GPU")
    return choice


def resolve_layout(cfg: TrainConfig, attrs: dict, image_hw: tuple[int, int]) -> ObsLayout:
    """The layout with the dataset's image size and frame rate. `umi3d package` records the rate in the
    zip's root attributes (umi3d.image_rate_hz); `layout.dataset_fps` (`--dataset-fps`) is for datasets
    that do not (UMI's own) and must agree with a recorded rate: a wrong rate times every action wrongly."""
    if cfg.layout.image_hw is not None and tuple(cfg.layout.image_hw) != tuple(image_hw):
        raise ValueError(
            f"the dataset's images are {tuple(image_hw)}, layout.image_hw says {cfg.layout.image_hw}"
        )
    recorded = attrs.get("umi3d", {}).get("image_rate_hz")
    given = cfg.layout.dataset_fps
    if recorded and given and abs(given - recorded) > 0.01 * recorded:
        raise ValueError(
            f"the dataset was recorded at {recorded} Hz (attrs umi3d.image_rate_hz), but layout.dataset_fps "
            f"(--dataset-fps) says {given} Hz"
        )
    fps = recorded or given
    if not fps:
        raise ValueError(
            "the dataset does not say its frame rate (attrs umi3d.image_rate_hz): set layout.dataset_fps "
            "or --dataset-fps (UMI's GoPro datasets: 59.94)"
        )
    return ObsLayout(**{**cfg.layout.model_dump(), "dataset_fps": float(fps), "image_hw": tuple(image_hw)})


def epoch_batches(n: int, batch: int, seed: int, epoch: int, dist: Dist) -> list[list[int]]:
    """This rank's batches of epoch `epoch`: a seeded permutation, split across ranks, full batches."""
    perm = torch.randperm(n, generator=torch.Generator().manual_seed(seed * 100_003 + epoch)).tolist()
    # Every rank gets the same number of batches (a rank with one batch more would hang the all-reduce).
    per_rank = n // (batch * dist.world)
    batches = [perm[i * batch : (i + 1) * batch] for i in range(per_rank * dist.world)]
    return batches[dist.rank :: dist.world]


def lr_lambda(warmup: int, total: int):  # type: ignore[no-untyped-def]
    def f(step: int) -> float:
        if step < warmup:
            return (step + 1) / warmup
        progress = (step - warmup) / max(1, total - warmup)
        return 0.5 * (1 + math.cos(math.pi * min(progress, 1.0)))

    return f


def train(
    dataset: Path,
    cfg: TrainConfig,
    out: Path,
    resume: bool = False,
    progress: bool = True,
    stop_after: int | None = None,
) -> dict:
    """Train (or resume) a run in `out`; `stop_after` checkpoints and stops early at that step, keeping the
    run's schedule, so a later `resume` continues exactly where it left off."""
    device = pick_device(cfg.device)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    dist = init_distributed(device)
    if device == "cuda":
        torch.cuda.set_device(dist.local_rank)
        device = f"cuda:{dist.local_rank}"
    torch.manual_seed(cfg.seed + dist.rank)
    np.random.seed(cfg.seed + dist.rank)
    out = Path(out)
    attrs, image_hw, n_episodes = describe(dataset)
    layout = resolve_layout(cfg, attrs, image_hw)
    mask = val_mask(n_episodes, cfg.val_ratio, cfg.seed)
    common = {"cache_images": cfg.cache_images, "seed": cfg.seed, "start_pose_noise": cfg.start_pose_noise,
              "val_ratio": cfg.val_ratio}  # fmt: skip
    train_set = UmiSequenceDataset(dataset, layout, ~mask, train=True, **common)
    val_set = UmiSequenceDataset(dataset, layout, mask, train=False, **common) if mask.any() else None
    if len(train_set) < cfg.batch_size * dist.world:
        raise ValueError(f"{dataset}: {len(train_set)} training samples, fewer than one batch")
    normalizer = Normalizer.fit(train_set.lowdim_samples(), cfg.rotation_normalizer)
    model_cfg = ModelConfig(layout=layout, encoder=cfg.encoder, unet=cfg.unet, diffusion=cfg.diffusion)
    policy = DiffusionPolicy(model_cfg, normalizer).to(device)
    ema = EMA(policy, cfg.ema.power, cfg.ema.inv_gamma, 0.0, cfg.ema.max_value)
    encoder_params = [p for p in policy.encoder.parameters() if p.requires_grad]
    ids = {id(p) for p in encoder_params}
    other = [p for p in policy.parameters() if p.requires_grad and id(p) not in ids]
    enc_lr = cfg.lr * (cfg.encoder_lr_scale if cfg.encoder.pretrained else 1.0)
    optimizer = torch.optim.AdamW(
        [{"params": other, "lr": cfg.lr}, {"params": encoder_params, "lr": enc_lr}],
        lr=cfg.lr, betas=cfg.betas, eps=cfg.eps, weight_decay=cfg.weight_decay,
    )  # fmt: skip
    per_epoch = len(train_set) // (cfg.batch_size * dist.world)
    total = min(cfg.max_steps or 1 << 62, cfg.epochs * per_epoch)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lr_lambda(cfg.warmup_steps, total))
    step, epoch, skip = 0, 0, 0
    latest = out / "checkpoints" / "latest"
    if resume and latest.is_dir():
        from safetensors.torch import load_file

        policy.load_state_dict(load_file(str(latest / "model.safetensors")))
        ema.model.load_state_dict(load_file(str(latest / "ema.safetensors")))
        meta = load_train_state(latest, optimizer, scheduler)
        step, epoch, skip = meta["step"], meta["epoch"], meta["batch_in_epoch"]
        ema.step = step
    model: torch.nn.Module = policy
    if dist.world > 1:
        model = torch.nn.parallel.DistributedDataParallel(
            policy, device_ids=[dist.local_rank] if device.startswith("cuda") else None
        )
    log = RunLog(out, enabled=dist.main, console=progress)
    if dist.main:
        log.text(
            f"{dataset}: {len(train_set)} train / {len(val_set) if val_set else 0} val samples, "
            f"{per_epoch} steps per epoch, {total} steps, device {device}, {dist.world} process(es), "
            f"{sum(p.numel() for p in policy.parameters()) / 1e6:.2f} M parameters"
        )
    t_start, best = time.monotonic(), math.inf
    samples_done, t_rate = 0, time.monotonic()
    summary: dict = {"val": []}
    stop = step >= total
    while not stop:
        train_set.epoch = epoch
        batches = epoch_batches(len(train_set), cfg.batch_size, cfg.seed, epoch, dist)[skip:]
        # Its own generator: creating the loader must not draw from the global RNG (exact resume).
        loader = torch.utils.data.DataLoader(
            train_set, batch_sampler=batches, num_workers=cfg.num_workers,
            generator=torch.Generator().manual_seed(cfg.seed + epoch),
        )  # fmt: skip
        for i, batch in enumerate(loader, start=skip):
            policy.train()
            batch = to_device(batch, device)
            loss = model(batch)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            scheduler.step()
            ema.update(policy)
            step += 1
            samples_done += len(batch["action"]) * dist.world
            if dist.main and step % cfg.log_every_steps == 0:
                rate = samples_done / max(time.monotonic() - t_rate, 1e-9)
                samples_done, t_rate = 0, time.monotonic()
                log.scalars(step, {"train/loss": loss.item(), "train/lr": scheduler.get_last_lr()[0],
                                   "train/samples_per_s": rate}, epoch)  # fmt: skip
            out_of_time = cfg.max_minutes is not None and time.monotonic() - t_start > cfg.max_minutes * 60
            stop = step >= total or out_of_time or (stop_after is not None and step >= stop_after)
            if dist.main and (step % cfg.val_every_steps == 0 or stop) and val_set is not None:
                metrics = evaluate(ema.model, val_set, cfg, device)
                log.scalars(step, metrics, epoch)
                summary["val"].append({"step": step, **metrics})
                if metrics["val/loss"] < best:
                    best = metrics["val/loss"]
                    save_policy(
                        out / "checkpoints" / "best",
                        policy,
                        ema.model,
                        _meta(step, epoch, train_set, metrics),
                    )
            if dist.main and (step % cfg.checkpoint_every_steps == 0 or stop):
                save_checkpoint(latest, policy, ema, optimizer, scheduler, step, epoch, i + 1, train_set)
            if stop:
                break
        else:
            epoch, skip = epoch + 1, 0
    log.close()
    if dist.world > 1:
        torch.distributed.destroy_process_group()
    summary |= {"steps": step, "epoch": epoch, "wall_s": round(time.monotonic() - t_start, 1)}
    return summary


def _meta(step: int, epoch: int, ds: UmiSequenceDataset, metrics: dict | None = None) -> dict:
    return {"step": step, "epoch": epoch, "dataset": str(ds.path), "dataset_attrs": ds.attrs,
            "val_ratio": ds.val_ratio, "seed": ds.seed, "metrics": metrics or {}}  # fmt: skip


def save_checkpoint(folder, policy, ema, optimizer, scheduler, step, epoch, batch_in_epoch, ds) -> None:  # type: ignore[no-untyped-def]
    save_policy(folder, policy, ema.model, _meta(step, epoch, ds))
    save_train_state(folder, optimizer, scheduler, step, epoch, batch_in_epoch)


def to_device(batch: dict, device: str) -> dict:
    return {
        "obs": {k: v.to(device, non_blocking=True) for k, v in batch["obs"].items()},
        "action": batch["action"].to(device, non_blocking=True),
    }


@torch.no_grad()
def evaluate(policy: DiffusionPolicy, val_set: UmiSequenceDataset, cfg: TrainConfig, device: str) -> dict:
    """Validation diffusion loss (fixed noise) and the error of denoised chunks, on the EMA weights."""
    policy.eval()
    n = len(val_set)
    step = max(1, n // (cfg.val_batches * cfg.batch_size))
    order = list(range(0, n, step))[: cfg.val_batches * cfg.batch_size]
    batches = [order[i : i + cfg.batch_size] for i in range(0, len(order), cfg.batch_size)]
    loader = torch.utils.data.DataLoader(val_set, batch_sampler=batches, num_workers=0)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        losses = [policy.loss(to_device(b, device)).item() for b in loader]
        metrics = {"val/loss": float(np.mean(losses))}
        if cfg.val_action_samples:
            pick = np.linspace(0, n - 1, min(cfg.val_action_samples, n)).astype(int).tolist()
            metrics |= action_errors(policy, val_set, pick, device)
    return metrics
