"""What defines a policy: observation/action layout, image encoder, U-Net and diffusion settings.

One pydantic model, saved as JSON in every checkpoint, read by training and by the policy server alike.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ObsLayout(_Strict):
    """UMI's horizons and spacing (task/umi.yaml), and the dataset's frame rate that gives them times."""

    obs_horizon: int = Field(2, ge=1, description="observation steps (images and low-dim)")
    action_horizon: int = Field(16, ge=1, description="predicted actions")
    down_sample_steps: int = Field(3, ge=1, description="frames between steps (UMI: 3 at 59.94 fps)")
    dataset_fps: float = Field(gt=0, description="frame rate of the dataset the policy was trained on, Hz")
    image_hw: tuple[int, int] = Field((224, 224), description="camera0_rgb size after the shared transform")
    rot_wrt_start: bool = Field(True, description="add robot0_eef_rot_axis_angle_wrt_start to the obs")

    @property
    def step_dt_ns(self) -> int:
        """Time between observation steps and between actions: down_sample_steps frames of the dataset."""
        return int(round(self.down_sample_steps * 1e9 / self.dataset_fps))


class EncoderConfig(_Strict):
    """The image encoder; names follow timm's (`resnet18`, `vit_base_patch16_clip_224.openai`, ...)."""

    name: str = "resnet18"
    pretrained: bool = Field(False, description="load weights (local file or HF cache; never downloaded)")
    weights: Path | None = Field(None, description="a model.safetensors file; None: the local HF cache")
    input_hw: tuple[int, int] = Field((224, 224), description="encoder input after crop and resize")
    crop_ratio: float = Field(0.95, gt=0, le=1, description="random crop in training, centred at inference")
    color_jitter: tuple[float, float, float, float] = Field(
        (0.3, 0.4, 0.5, 0.08), description="brightness, contrast, saturation, hue (training only)"
    )
    group_norm: bool = Field(True, description="ResNets: BatchNorm → GroupNorm, as UMI")
    frozen: bool = False


class UNetConfig(_Strict):
    down_dims: tuple[int, ...] = (256, 512, 1024)
    kernel_size: int = 5
    n_groups: int = 8
    step_embed_dim: int = 128


class DiffusionConfig(_Strict):
    """diffusers' DDIMScheduler with UMI's settings; `input_perturb` is DDPM-IP's noise perturbation.

    `prediction_type`: what the U-Net regresses, the noise (`epsilon`, UMI) or the clean chunk (`sample`,
    Diffusion Policy's other option).
    """

    train_steps: int = 50
    inference_steps: int = 16
    beta_start: float = 1e-4
    beta_end: float = 0.02
    beta_schedule: str = "squaredcos_cap_v2"
    clip_sample: bool = True
    input_perturb: float = 0.1
    prediction_type: Literal["epsilon", "sample"] = "epsilon"


class ModelConfig(_Strict):
    layout: ObsLayout
    encoder: EncoderConfig = Field(default_factory=EncoderConfig)
    unet: UNetConfig = Field(default_factory=UNetConfig)
    diffusion: DiffusionConfig = Field(default_factory=DiffusionConfig)
