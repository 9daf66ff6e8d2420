"""The diffusion policy: image encoder + low-dim obs → global condition; a U-Net denoises action chunks.

Training noises the normalised action chunk at a random DDIM step (with DDPM-IP's input perturbation)
and regresses the noise (UMI) or the clean chunk (`prediction_type: sample`). Inference starts from
Gaussian noise and runs `inference_steps` DDIM steps of diffusers' `DDIMScheduler` (UMI's settings: 50
training steps, squared-cosine betas, clipped samples).
Batches are dicts of tensors: obs keys (B, T, ...) as `services.policy.core.obs` builds them, `action`
(B, H, 10) in physical units; normalisation happens here, with the normaliser fitted on the dataset.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F  # noqa: N812  (the usual torch spelling)
from torch import nn

from services.policy.core import obs
from services.policy.core.normalizer import Normalizer
from services.policy.model.config import ModelConfig
from services.policy.model.encoders import ImageEncoder
from services.policy.model.unet import ConditionalUnet1D

LOWDIM_DIMS = {obs.POS_KEY: 3, obs.ROT_KEY: 6, obs.WIDTH_KEY: 1, obs.ROT_START_KEY: 6}


def make_scheduler(cfg: ModelConfig):  # type: ignore[no-untyped-def]
    from diffusers.schedulers.scheduling_ddim import DDIMScheduler

    d = cfg.diffusion
    return DDIMScheduler(
        num_train_timesteps=d.train_steps,
        beta_start=d.beta_start,
        beta_end=d.beta_end,
        beta_schedule=d.beta_schedule,
        clip_sample=d.clip_sample,
        set_alpha_to_one=True,
        steps_offset=0,
        prediction_type=d.prediction_type,
    )


class DiffusionPolicy(nn.Module):
    def __init__(self, cfg: ModelConfig, normalizer: Normalizer):
        super().__init__()
        self.cfg, self.normalizer = cfg, normalizer
        layout = cfg.layout
        self.lowdim_keys = obs.lowdim_keys(layout.rot_wrt_start)
        self.encoder = ImageEncoder(cfg.encoder)
        lowdim_dim = layout.obs_horizon * sum(LOWDIM_DIMS[k] for k in self.lowdim_keys)
        self.cond_dim = layout.obs_horizon * self.encoder.feature_dim + lowdim_dim
        u = cfg.unet
        self.unet = ConditionalUnet1D(
            obs.ACTION_DIM, self.cond_dim, u.down_dims, u.kernel_size, u.n_groups, u.step_embed_dim
        )
        self.scheduler = make_scheduler(cfg)

    def condition(self, batch_obs: dict[str, torch.Tensor]) -> torch.Tensor:
        images = batch_obs[obs.IMAGE_KEY]
        parts = [self.encoder(images)]
        for key in self.lowdim_keys:
            x = self.normalizer.normalize(key, batch_obs[key])
            parts.append(x.reshape(len(x), -1))
        return torch.cat(parts, dim=-1)

    def forward(self, batch: dict) -> torch.Tensor:
        """The training loss (so DistributedDataParallel can wrap the policy)."""
        return self.loss(batch)

    def loss(self, batch: dict) -> torch.Tensor:
        cond = self.condition(batch["obs"])
        target = self.normalizer.normalize(obs.ACTION_KEY, batch["action"])
        noise = torch.randn_like(target)
        steps = torch.randint(0, self.cfg.diffusion.train_steps, (len(target),), device=target.device)
        perturbed = noise + self.cfg.diffusion.input_perturb * torch.randn_like(noise)
        noisy = self.scheduler.add_noise(target, perturbed, steps)
        truth = noise if self.cfg.diffusion.prediction_type == "epsilon" else target
        return F.mse_loss(self.unet(noisy, steps, cond), truth)

    @torch.no_grad()
    def predict(
        self, batch_obs: dict[str, torch.Tensor], generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """(B, H, 10) actions in physical units (relative pose, absolute width)."""
        cond = self.condition(batch_obs)
        shape = (len(cond), self.cfg.layout.action_horizon, obs.ACTION_DIM)
        device = generator.device if generator is not None else cond.device
        x = torch.randn(shape, generator=generator, device=device).to(cond.device)
        self.scheduler.set_timesteps(self.cfg.diffusion.inference_steps)
        for t in self.scheduler.timesteps:
            out = self.unet(x, t.to(cond.device), cond)
            x = self.scheduler.step(out, t, x).prev_sample
        return self.normalizer.unnormalize(obs.ACTION_KEY, x)
