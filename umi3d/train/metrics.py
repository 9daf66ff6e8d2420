"""What a training run reports: scalars to the console and to a TensorBoard event file, action errors.

The action error denoises whole chunks for dataset samples and compares the absolute TCP poses they
command with the recorded ones: mean position error (mm) and rotation error (degrees) over the chunk,
and the gripper-width error (mm).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import torch

from services.policy.core import obs
from services.policy.model.policy import DiffusionPolicy
from umi3d.geometry import so3


class RunLog:
    """Console lines and `<out>/tb/events.out.tfevents.*` (tensorboardX writes TensorBoard's format)."""

    def __init__(self, out: Path, enabled: bool = True, console: bool = True):
        self.enabled, self.console = enabled, console
        self.writer = None
        if enabled:
            from tensorboardX import SummaryWriter

            self.writer = SummaryWriter(str(Path(out) / "tb"), flush_secs=5)
        self.t0 = time.monotonic()

    def text(self, line: str) -> None:
        if self.enabled and self.console:
            print(f"[{time.monotonic() - self.t0:7.1f} s] {line}", file=sys.stderr, flush=True)

    def scalars(self, step: int, values: dict[str, float], epoch: int) -> None:
        if not self.enabled:
            return
        assert self.writer is not None
        for k, v in values.items():
            self.writer.add_scalar(k, v, step)
        self.text(f"epoch {epoch} step {step}: " + "  ".join(f"{k} {v:.4g}" for k, v in values.items()))

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def chunk_errors(
    policy: DiffusionPolicy, dataset, indices: list[int], device: str = "cpu", seed: int = 0
) -> dict[str, np.ndarray]:  # type: ignore[no-untyped-def]
    """Per sample and action step: position (mm), rotation (deg) and width (mm) errors of denoised chunks."""
    samples = [dataset[i] for i in indices]
    batch = {k: torch.stack([s["obs"][k] for s in samples]).to(device) for k in samples[0]["obs"]}
    predicted = policy.predict(batch, torch.Generator().manual_seed(seed)).cpu().numpy()
    pos, rot, width = [], [], []
    for i, pred in zip(indices, predicted):
        t, start, _ = (int(v) for v in dataset.indices[i])
        truth = dataset.lowdim_sample(i)[obs.ACTION_KEY]
        # Both chunks are relative to the same current pose: map them to absolute poses to compare.
        T_now = dataset.T[t]
        T_pred, w_pred = obs.absolute_actions(T_now, pred)
        T_true, w_true = obs.absolute_actions(T_now, truth)
        pos.append(np.linalg.norm(T_pred[:, :3, 3] - T_true[:, :3, 3], axis=-1) * 1e3)
        rot.append(so3.rotation_angle_deg(T_pred[:, :3, :3], T_true[:, :3, :3]))
        width.append(np.abs(w_pred - w_true) * 1e3)
    return {"pos_mm": np.array(pos), "rot_deg": np.array(rot), "width_mm": np.array(width)}


def action_errors(
    policy: DiffusionPolicy, dataset, indices: list[int], device: str = "cpu"
) -> dict[str, float]:  # type: ignore[no-untyped-def]
    e = chunk_errors(policy, dataset, indices, device)
    return {
        "val/action_pos_mm": float(e["pos_mm"].mean()),
        "val/action_rot_deg": float(e["rot_deg"].mean()),
        "val/action_width_mm": float(e["width_mm"].mean()),
        "val/action_pos_mm_last": float(e["pos_mm"][:, -1].mean()),
    }
