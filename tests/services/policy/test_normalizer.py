from __future__ import annotations

import numpy as np
import pytest
import torch

from services.policy.core import obs
from services.policy.core.normalizer import Normalizer


def test_fit_rules_and_json_round_trip():
    rng = np.random.default_rng(0)
    action = rng.normal(0, 1, (100, 16, 10))
    action[..., 9] = 0.05  # a constant gripper width: centred, not divided by zero
    samples = {
        obs.ACTION_KEY: action,
        obs.POS_KEY: rng.uniform(-0.2, 0.3, (100, 2, 3)),
        obs.ROT_KEY: rng.uniform(-1, 1, (100, 2, 6)),
        obs.WIDTH_KEY: rng.uniform(0.0, 0.08, (100, 2, 1)),
    }
    n = Normalizer.fit(samples)
    pos = n.normalize(obs.POS_KEY, samples[obs.POS_KEY])
    np.testing.assert_allclose(pos.reshape(-1, 3).min(0), -1)
    np.testing.assert_allclose(pos.reshape(-1, 3).max(0), 1)
    np.testing.assert_array_equal(n.normalize(obs.ROT_KEY, samples[obs.ROT_KEY]), samples[obs.ROT_KEY])
    a = n.normalize(obs.ACTION_KEY, action)
    np.testing.assert_allclose(a[..., :3].reshape(-1, 3).min(0), -1)
    np.testing.assert_array_equal(a[..., 3:9], action[..., 3:9])  # rot6d: identity
    np.testing.assert_allclose(a[..., 9], 0.0)
    back = Normalizer.from_json(n.to_json())
    x = torch.tensor(action[:2], dtype=torch.float32)
    y = back.normalize(obs.ACTION_KEY, x)
    assert isinstance(y, torch.Tensor)
    np.testing.assert_allclose(y.numpy(), a[:2], atol=1e-5)
    np.testing.assert_allclose(back.unnormalize(obs.ACTION_KEY, y).numpy(), action[:2], atol=1e-5)


def test_range_rotation_normaliser_spreads_small_rotations():
    # Wrist turns of a few degrees: rot6d stays within ±0.05 of the identity's [1, 0, 0, 0, 1, 0].
    rng = np.random.default_rng(1)
    action = np.tile([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.05], (50, 16, 1))
    action[..., [4, 5, 6, 8]] += rng.uniform(-0.05, 0.05, (50, 16, 4))
    action[..., :3] = rng.uniform(-0.1, 0.1, (50, 16, 3))
    a = Normalizer.fit({obs.ACTION_KEY: action}, rotation="range").normalize(obs.ACTION_KEY, action)
    np.testing.assert_allclose(a[..., [4, 5, 6, 8]].reshape(-1, 4).min(0), -1)
    np.testing.assert_allclose(a[..., [4, 5, 6, 8]].reshape(-1, 4).max(0), 1)
    np.testing.assert_allclose(a[..., [3, 7]], 0.0)  # the constant diagonal is only centred
    with pytest.raises(ValueError, match="identity or range"):
        Normalizer.fit({obs.ACTION_KEY: action}, rotation="std")
