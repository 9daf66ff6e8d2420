"""Does a policy follow the recorded motion? Its denoised chunks against the recording and trivial baselines.

For evenly spaced samples of a split (or of one episode) every predictor gives a 16-step chunk relative to
the current TCP pose; each is mapped to absolute poses and compared with the recorded ones (position mm,
rotation degrees, gripper width mm; mean over the chunk and at its last step):
    policy              DDIM from Gaussian noise with a fixed seed, as the policy server runs it
    zero_motion         stay where you are (its error is the recorded motion itself)
    mean_chunk          the training split's mean relative chunk, whatever the observation
    constant_velocity   repeat the last observed step (what the low-dim observation alone suggests)
A policy that has learnt anything beats the first two; beating the third means it reads the images too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from services.policy.core import obs, pose_repr
from services.policy.model.policy import DiffusionPolicy
from umi3d.geometry import so3

BASELINES = ("zero_motion", "mean_chunk", "constant_velocity")


def chunk_error(T_now: np.ndarray, chunk: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(H, 3): position (mm), rotation (deg), width (mm) error of a relative chunk against the recorded."""
    T_pred, w_pred = obs.absolute_actions(T_now, chunk)
    T_true, w_true = obs.absolute_actions(T_now, truth)
    pos = np.linalg.norm(T_pred[:, :3, 3] - T_true[:, :3, 3], axis=-1) * 1e3
    rot = so3.rotation_angle_deg(T_pred[:, :3, :3], T_true[:, :3, :3])
    return np.stack([pos, rot, np.abs(w_pred - w_true) * 1e3], axis=-1)


def baseline_chunks(ds, i: int, mean_chunk: np.ndarray) -> dict[str, np.ndarray]:  # type: ignore[no-untyped-def]
    """The baselines' relative chunks for sample i of a `UmiSequenceDataset`."""
    from umi3d.train.dataset import obs_frames

    t, start, _ = (int(v) for v in ds.indices[i])
    _, lowdim = obs_frames(t, start, ds.layout)
    H, width_now = ds.layout.action_horizon, ds.width[t]
    zero = np.tile(pose_repr.mat_to_pose10d(np.eye(4)), (H, 1))
    step = pose_repr.relative(ds.T[lowdim[-1]], ds.T[lowdim[-2]]) if len(lowdim) > 1 else np.eye(4)
    T_k, velocity = np.eye(4), []
    for _ in range(H):
        velocity.append(T_k)
        T_k = T_k @ step
    out = {
        "zero_motion": zero,
        "mean_chunk": mean_chunk[:, :9],
        "constant_velocity": pose_repr.mat_to_pose10d(np.stack(velocity)),
    }
    # Baselines of the pose alone: all keep the current gripper width but the mean chunk.
    widths = {k: np.full((H, 1), width_now) for k in out} | {"mean_chunk": mean_chunk[:, 9:]}
    return {k: np.concatenate([v, widths[k]], axis=-1) for k, v in out.items()}


def compare(  # type: ignore[no-untyped-def]
    policy: DiffusionPolicy,
    ds,
    indices: list[int],
    mean_chunk: np.ndarray,
    device: str = "cpu",
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """name → (N, H, 3) errors for the policy and every baseline on samples `indices` of `ds`."""
    errors: dict[str, list[np.ndarray]] = {k: [] for k in ("policy", *BASELINES)}
    generator = torch.Generator().manual_seed(seed)
    for b in range(0, len(indices), 16):
        batch_idx = indices[b : b + 16]
        samples = [ds[i] for i in batch_idx]
        batch = {k: torch.stack([s["obs"][k] for s in samples]).to(device) for k in samples[0]["obs"]}
        predicted = policy.predict(batch, generator).cpu().numpy()
        for i, pred in zip(batch_idx, predicted):
            T_now, truth = ds.T[int(ds.indices[i][0])], ds.lowdim_sample(i)[obs.ACTION_KEY]
            errors["policy"].append(chunk_error(T_now, pred, truth))
            for name, chunk in baseline_chunks(ds, i, mean_chunk).items():
                errors[name].append(chunk_error(T_now, chunk, truth))
    return {k: np.stack(v) for k, v in errors.items()}


def summarise(e: np.ndarray) -> dict[str, float]:
    return {
        "pos_mm_mean": round(float(e[..., 0].mean()), 2),
        "pos_mm_at_horizon": round(float(e[:, -1, 0].mean()), 2),
        "rot_deg_mean": round(float(e[..., 1].mean()), 3),
        "rot_deg_at_horizon": round(float(e[:, -1, 1].mean()), 3),
        "width_mm_mean": round(float(e[..., 2].mean()), 2),
        "pos_mm_per_step": [round(float(v), 1) for v in e[..., 0].mean(axis=0)],
        "rot_deg_per_step": [round(float(v), 2) for v in e[..., 1].mean(axis=0)],
    }


def beats(errors: dict[str, dict[str, float]], names=("zero_motion", "mean_chunk")) -> bool:  # type: ignore[no-untyped-def]
    """The policy's mean position and rotation errors are below those of each named baseline."""
    p = errors["policy"]
    return all(p["pos_mm_mean"] < errors[n]["pos_mm_mean"] and p["rot_deg_mean"] < errors[n]["rot_deg_mean"]
               for n in names)  # fmt: skip


def evaluate_checkpoint(
    dataset: Path, checkpoint: Path, samples: int = 64, seed: int = 42, device: str = "cpu"
) -> dict:
    """Errors of a checkpoint's EMA policy and the baselines on the training split, its first episode,
    and the validation split (the split the run trained with, from its meta.json)."""
    from services.policy.model.checkpoint import load_policy
    from umi3d.train.dataset import UmiSequenceDataset, val_mask

    policy, meta = load_policy(checkpoint, device=device)
    layout = policy.cfg.layout
    n_episodes = len(UmiSequenceDataset(dataset, layout, train=False).episode_ends)
    mask = val_mask(n_episodes, meta.get("val_ratio", 0.05), meta.get("seed", seed))
    train_set = UmiSequenceDataset(dataset, layout, ~mask, train=False)
    mean_chunk = train_set.lowdim_samples()[obs.ACTION_KEY].mean(axis=0)
    first = np.zeros(n_episodes, bool)
    first[np.flatnonzero(~mask)[0]] = True
    out: dict = {"checkpoint": str(checkpoint), "step": meta.get("step")}
    for split, episodes in (("train", ~mask), ("train_episode", first), ("val", mask)):
        if not episodes.any():
            continue
        data = UmiSequenceDataset(dataset, layout, episodes, train=False)
        pick = np.linspace(0, len(data) - 1, min(samples, len(data))).astype(int).tolist()
        errors = {k: summarise(v) for k, v in compare(policy, data, pick, mean_chunk, device).items()}
        motion = {"mm_at_horizon": errors["zero_motion"]["pos_mm_at_horizon"],
                  "deg_at_horizon": errors["zero_motion"]["rot_deg_at_horizon"]}  # fmt: skip
        entry = {"episodes": np.flatnonzero(episodes).tolist(), "samples": len(pick)}
        entry |= {"recorded_motion": motion, **errors}
        entry["beats_trivial_baselines"] = beats(errors)
        out[split] = entry
    return out
