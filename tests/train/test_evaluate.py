"""A trained policy's denoised chunks against the recorded motion and the trivial baselines."""

from __future__ import annotations

from tests.services.policy.helpers import TINY, tiny_config
from umi3d.train.evaluate import evaluate_checkpoint
from umi3d.train.trainer import train


def test_a_trained_policy_follows_its_training_episode(dataset_zip, tmp_path):
    # The small CPU preset's recipe (clean-chunk regression, range-normalised rotations) on the tiny twin
    # dataset. Measured: after 300 steps 36 mm / 2.8° mean chunk error on the first training episode vs
    # 71 mm / 4.8° for holding still; with UMI's identity rotation normaliser the rotation error is 7.6°.
    diffusion = {**TINY["diffusion"], "prediction_type": "sample"}
    cfg = tiny_config(max_steps=300, val_every_steps=100, val_action_samples=0, checkpoint_every_steps=300,
                      diffusion=diffusion, rotation_normalizer="range")  # fmt: skip
    summary = train(dataset_zip, cfg, tmp_path / "run", progress=False)
    losses = [v["val/loss"] for v in summary["val"]]
    assert len(losses) == 3 and losses[-1] < 0.8 * losses[0], losses
    report = evaluate_checkpoint(dataset_zip, tmp_path / "run" / "checkpoints" / "latest", samples=16)
    ep = report["train_episode"]
    policy, still = ep["policy"], ep["zero_motion"]
    assert policy["pos_mm_mean"] < 0.75 * still["pos_mm_mean"], ep
    assert policy["rot_deg_mean"] < 0.75 * still["rot_deg_mean"], ep
    assert len(policy["pos_mm_per_step"]) == len(still["rot_deg_per_step"]) == 16
