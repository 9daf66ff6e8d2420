"""Training samples from a UMI `.zarr.zip` (ours or UMI's own), indexed and built as UMI's `UmiDataset`.

Sample at index t of an episode [start, end) (umi-dataset-format.md §3.2, UMI's `SequenceSampler`):
  low-dim obs    frames t − ds·k, k = h−1 … 0, clamped to the episode start
  images         the same frames; before the episode has h of them, the earliest one repeats (UMI's rule)
  actions        frames t + ds·j, j = 0 … H−1; t is used only if they all lie inside the episode
then `services.policy.core.obs` (shared with the policy server) turns absolute poses into features.
The episode start pose gets UMI's N(0, 0.05) noise on its six pose components in training.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from services.policy.core import obs, pose_repr
from services.policy.model.config import ObsLayout
from umi3d.dataset.replay_buffer import ReplayBuffer

REQUIRED = (obs.IMAGE_KEY, obs.POS_KEY, obs.ROT_KEY, obs.WIDTH_KEY)


def describe(path: str | Path) -> tuple[dict, tuple[int, int], int]:
    """(root attributes, image size, episode count) of a UMI zip that has the keys training needs."""
    with ReplayBuffer.open(path) as rb:
        missing = [k for k in REQUIRED if k not in set(rb.keys())]
        if missing:
            raise ValueError(f"{path}: not a UMI dataset, missing data/{', data/'.join(missing)}")
        return rb.attrs, tuple(rb[obs.IMAGE_KEY].shape[1:3]), len(rb.episode_ends)


def val_mask(n_episodes: int, val_ratio: float, seed: int) -> np.ndarray:
    """UMI's `get_val_mask`: the same episodes for the same seed; at least one train and one val."""
    mask = np.zeros(n_episodes, dtype=bool)
    if val_ratio <= 0 or n_episodes < 2:
        return mask
    n_val = min(max(1, round(n_episodes * val_ratio)), n_episodes - 1)
    mask[np.random.default_rng(seed=seed).choice(n_episodes, size=n_val, replace=False)] = True
    return mask


def sample_indices(episode_ends: np.ndarray, episodes: np.ndarray, layout: ObsLayout) -> np.ndarray:
    """(current, start, end) rows for every usable frame of the chosen episodes."""
    span = (layout.action_horizon - 1) * layout.down_sample_steps + 1
    rows = []
    for i in np.flatnonzero(episodes):
        start, end = (int(episode_ends[i - 1]) if i > 0 else 0), int(episode_ends[i])
        rows += [(t, start, end) for t in range(start, end - span + 1)]
    return np.asarray(rows, dtype=np.int64).reshape(-1, 3)


def obs_frames(t: int, start: int, layout: ObsLayout) -> tuple[np.ndarray, np.ndarray]:
    """(image frames, low-dim frames), oldest first, for the sample at frame t."""
    h, ds = layout.obs_horizon, layout.down_sample_steps
    back = ds * np.arange(h - 1, -1, -1)
    lowdim = np.maximum(t - back, start)
    valid = min(h, (t - start) // ds + 1)
    images = t - back[h - valid :]
    return np.concatenate([np.full(h - valid, images[0]), images]), lowdim


def action_frames(t: int, layout: ObsLayout) -> np.ndarray:
    return t + layout.down_sample_steps * np.arange(layout.action_horizon)


class UmiSequenceDataset(torch.utils.data.Dataset):
    """Samples {"obs": {key: (h, ...)}, "action": (H, 10)} as float32 tensors."""

    def __init__(
        self,
        path: str | Path,
        layout: ObsLayout,
        episodes: np.ndarray | None = None,
        train: bool = True,
        start_pose_noise: float = 0.05,
        cache_images: bool = False,
        seed: int = 42,
        val_ratio: float | None = None,
    ):
        self.path, self.layout, self.train = Path(path), layout, train
        self.start_pose_noise, self.seed, self.epoch = start_pose_noise, seed, 0
        self.val_ratio = val_ratio  # recorded in checkpoints, so an evaluation finds the same split
        with ReplayBuffer.open(self.path) as rb:
            names = set(rb.keys())
            missing = [k for k in REQUIRED if k not in names]
            if missing:
                raise ValueError(f"{self.path}: not a UMI dataset, missing data/{', data/'.join(missing)}")
            self.episode_ends = rb.episode_ends.copy()
            pose = np.concatenate([rb[obs.POS_KEY][:], rb[obs.ROT_KEY][:]], axis=-1).astype(float)
            self.width = np.asarray(rb[obs.WIDTH_KEY][:], float).reshape(-1)
            start = rb["robot0_demo_start_pose"][:] if "robot0_demo_start_pose" in names else None
            shape = rb[obs.IMAGE_KEY].shape[1:3]
            self.images = rb[obs.IMAGE_KEY][:] if cache_images else None
            self.attrs = rb.attrs
        if tuple(shape) != tuple(layout.image_hw):
            raise ValueError(f"{self.path}: images are {shape}, the layout expects {layout.image_hw}")
        self.T = pose_repr.pose_to_mat(pose)
        if start is None:  # a dataset without the per-episode start pose: the episode's first frame
            firsts = np.concatenate([[0], self.episode_ends[:-1]])
            start = np.repeat(pose[firsts], np.diff(np.concatenate([[0], self.episode_ends])), axis=0)
        self.start_pose = np.asarray(start, float)
        n_ep = len(self.episode_ends)
        self.episodes = np.ones(n_ep, bool) if episodes is None else np.asarray(episodes, bool)
        self.indices = sample_indices(self.episode_ends, self.episodes, layout)
        self._rb: ReplayBuffer | None = None

    def __len__(self) -> int:
        return len(self.indices)

    def _frames(self, idx: np.ndarray) -> np.ndarray:
        if self.images is not None:
            return self.images[idx]
        if self._rb is None:  # opened lazily: each DataLoader worker gets its own zip handle
            self._rb = ReplayBuffer.open(self.path)
        array = self._rb[obs.IMAGE_KEY]
        return np.stack([array[int(i)] for i in idx])

    def start_T(self, t: int, idx: int) -> np.ndarray | None:
        if not self.layout.rot_wrt_start:
            return None
        pose = self.start_pose[t].copy()
        if self.train and self.start_pose_noise > 0:
            rng = np.random.default_rng([self.seed, self.epoch, idx])
            pose += rng.normal(scale=self.start_pose_noise, size=6)
        return pose_repr.pose_to_mat(pose)

    def lowdim_sample(self, i: int) -> dict[str, np.ndarray]:
        t, start, _ = (int(v) for v in self.indices[i])
        _, lowdim = obs_frames(t, start, self.layout)
        feats = obs.lowdim_features(self.T[lowdim], self.width[lowdim], self.start_T(t, i))
        act = action_frames(t, self.layout)
        feats[obs.ACTION_KEY] = obs.action_features(self.T[lowdim[-1]], self.T[act], self.width[act])
        return feats

    def __getitem__(self, i: int) -> dict:
        t, start, _ = (int(v) for v in self.indices[i])
        image_idx, _ = obs_frames(t, start, self.layout)
        feats = self.lowdim_sample(i)
        action = feats.pop(obs.ACTION_KEY)
        sample_obs = {k: torch.from_numpy(v.astype(np.float32)) for k, v in feats.items()}
        sample_obs[obs.IMAGE_KEY] = torch.from_numpy(obs.images_chw(self._frames(image_idx)))
        return {"obs": sample_obs, "action": torch.from_numpy(action.astype(np.float32))}

    def lowdim_samples(self) -> dict[str, np.ndarray]:
        """Every sample's low-dim features and action, stacked (N, T, D): what the normaliser is fit on."""
        rows = [self.lowdim_sample(i) for i in range(len(self))]
        return {k: np.stack([r[k] for r in rows]) for k in rows[0]} if rows else {}
