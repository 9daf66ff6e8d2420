"""Settings of `umi3d train`: the policy (ModelConfig minus what the dataset tells) and the optimisation.

Built-in presets live beside this file (`configs/*.yaml`): `umi3d train D --config small_cpu`.
Defaults are UMI's (train_diffusion_unet_timm_umi_workspace.yaml) where they exist.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field

from services.policy.model.config import DiffusionConfig, EncoderConfig, ObsLayout, UNetConfig

PRESETS = Path(__file__).with_name("configs")


class LayoutSettings(ObsLayout):
    """ObsLayout with what the dataset tells left open: its frame rate and image size."""

    dataset_fps: float | None = Field(  # type: ignore[assignment]
        None,
        gt=0,
        description="frame rate of the dataset, Hz; None: from its attributes (umi3d.image_rate_hz)",
    )
    image_hw: tuple[int, int] | None = Field(  # type: ignore[assignment]
        None, description="camera0_rgb size; None: the dataset's (set, it must match)"
    )


class EmaSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    power: float = 0.75
    inv_gamma: float = 1.0
    max_value: float = 0.9999


class TrainConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    layout: LayoutSettings = Field(default_factory=LayoutSettings)
    encoder: EncoderConfig = Field(default_factory=EncoderConfig)
    unet: UNetConfig = Field(default_factory=UNetConfig)
    diffusion: DiffusionConfig = Field(default_factory=DiffusionConfig)
    ema: EmaSettings = Field(default_factory=EmaSettings)

    batch_size: int = Field(64, ge=1, description="per process")
    epochs: int = Field(120, ge=1)
    max_steps: int | None = Field(None, ge=1, description="stop after this many optimiser steps")
    max_minutes: float | None = Field(None, gt=0, description="stop (and checkpoint) after this wall time")
    lr: float = Field(3e-4, gt=0)
    betas: tuple[float, float] = (0.95, 0.999)
    eps: float = 1e-8
    weight_decay: float = 1e-6
    encoder_lr_scale: float = Field(0.1, gt=0, description="encoder lr factor when it is pretrained")
    warmup_steps: int = Field(2000, ge=0)
    start_pose_noise: float = Field(0.05, ge=0, description="UMI's noise on the episode start pose")
    rotation_normalizer: Literal["identity", "range"] = Field(
        "identity", description="rotations: identity (UMI) or range-normalised like positions"
    )

    val_ratio: float = Field(0.05, ge=0, lt=1)
    seed: int = 42
    val_every_steps: int = Field(500, ge=1)
    val_batches: int = Field(8, ge=1, description="batches of validation loss per evaluation")
    val_action_samples: int = Field(16, ge=0, description="chunks denoised to measure the action error")
    log_every_steps: int = Field(20, ge=1)
    checkpoint_every_steps: int = Field(1000, ge=1)

    num_workers: int = Field(0, ge=0)
    cache_images: bool = Field(False, description="decode all images into memory once")
    device: Literal["auto", "cpu", "cuda"] = "auto"
    threads: int = Field(0, ge=0, description="CPU threads for torch; 0: torch's default (all cores)")

    @classmethod
    def load(cls, name_or_path: str | Path | None) -> TrainConfig:
        """A YAML file, or the name of a built-in preset (`small_cpu`, `umi_clip_vit_b16`, ...)."""
        if name_or_path is None:
            return cls()
        path = Path(name_or_path)
        if not path.exists() and (PRESETS / f"{name_or_path}.yaml").exists():
            path = PRESETS / f"{name_or_path}.yaml"
        if not path.exists():
            presets = sorted(p.stem for p in PRESETS.glob("*.yaml"))
            raise FileNotFoundError(
                f"no config {name_or_path!r} (a YAML file or a preset: {', '.join(presets)})"
            )
        return cls.model_validate(yaml.safe_load(path.read_text()) or {})
