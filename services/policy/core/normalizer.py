"""UMI's per-dimension linear normalisers, fitted on the training data and stored as JSON.

Range → [−1, 1] for positions and gripper widths, identity for rot6d (already in [−1, 1]) and images
(`get_normalizer` in UMI's dataset). Statistics are over all samples and all time steps of a key.
Dimensions with a range below 1e-7 are only centred (UMI's rule), so a constant never divides by zero.

`rotation="range"` range-normalises the rotations too (action rot6d, observed axis-angles): a dataset
whose wrist turns by a few degrees per chunk leaves rot6d within ±0.05 of the identity, where the
loss barely sees it and the denoised rotation is noise (measured on a twin dataset: 1.3° error vs
0.7° for not moving). The fitted scale and offset are stored either way, so a reader needs no rule.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import torch

from services.policy.core import obs

RANGE_EPS = 1e-7


@dataclass
class Field:
    scale: np.ndarray
    offset: np.ndarray
    stats: dict[str, list[float]] = field(default_factory=dict)


def range_field(x: np.ndarray) -> Field:
    lo, hi = x.min(axis=0).astype(float), x.max(axis=0).astype(float)
    span = hi - lo
    flat = span < RANGE_EPS
    span[flat] = 2.0
    scale = 2.0 / span
    offset = -1.0 - scale * lo
    offset[flat] = -lo[flat]
    return Field(scale, offset, _stats(x))


def identity_field(x: np.ndarray) -> Field:
    return Field(np.ones(x.shape[-1]), np.zeros(x.shape[-1]), _stats(x))


def _stats(x: np.ndarray) -> dict[str, list[float]]:
    return {
        "min": x.min(axis=0).tolist(),
        "max": x.max(axis=0).tolist(),
        "mean": x.mean(axis=0).tolist(),
        "std": x.std(axis=0).tolist(),
    }


class Normalizer:
    """key → per-dimension `x · scale + offset`; numpy or torch in, same out."""

    def __init__(self, fields: dict[str, Field]):
        self.fields = fields
        self._torch: dict[tuple[str, torch.device], tuple[torch.Tensor, torch.Tensor]] = {}

    @classmethod
    def fit(cls, samples: dict[str, np.ndarray], rotation: str = "identity") -> Normalizer:
        """`samples[key]` is (N, T, D) or (N, D); rules by key as UMI's `get_normalizer`; `rotation`:
        "identity" (UMI) or "range" for the rotation keys."""
        if rotation not in ("identity", "range"):
            raise ValueError(f"rotation normaliser {rotation!r}: identity or range")
        rot_field = identity_field if rotation == "identity" else range_field
        fields = {}
        for key, x in samples.items():
            x = np.asarray(x, dtype=float).reshape(-1, np.shape(x)[-1])
            if key == obs.ACTION_KEY:
                pos, rot, width = range_field(x[:, :3]), rot_field(x[:, 3:9]), range_field(x[:, 9:])
                fields[key] = Field(
                    np.concatenate([pos.scale, rot.scale, width.scale]),
                    np.concatenate([pos.offset, rot.offset, width.offset]),
                    _stats(x),
                )
            elif key.endswith("pos") or key.endswith("gripper_width"):
                fields[key] = range_field(x)
            elif "rot_axis_angle" in key:
                fields[key] = rot_field(x)
            else:
                raise ValueError(f"no normalisation rule for {key!r}")
        return cls(fields)

    def _params(self, key: str, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        cached = self._torch.get((key, like.device))
        if cached is None:
            f = self.fields[key]
            cached = (
                torch.as_tensor(f.scale, dtype=torch.float32, device=like.device),
                torch.as_tensor(f.offset, dtype=torch.float32, device=like.device),
            )
            self._torch[(key, like.device)] = cached
        return cached

    def normalize(self, key: str, x):  # type: ignore[no-untyped-def]
        if isinstance(x, torch.Tensor):
            scale, offset = self._params(key, x)
            return x * scale + offset
        f = self.fields[key]
        return np.asarray(x) * f.scale + f.offset

    def unnormalize(self, key: str, y):  # type: ignore[no-untyped-def]
        if isinstance(y, torch.Tensor):
            scale, offset = self._params(key, y)
            return (y - offset) / scale
        f = self.fields[key]
        return (np.asarray(y) - f.offset) / f.scale

    def to_json(self) -> str:
        return json.dumps(
            {
                k: {"scale": f.scale.tolist(), "offset": f.offset.tolist(), "stats": f.stats}
                for k, f in self.fields.items()
            },
            indent=1,
        )

    @classmethod
    def from_json(cls, text: str) -> Normalizer:
        data = json.loads(text)
        return cls(
            {
                k: Field(np.asarray(v["scale"], float), np.asarray(v["offset"], float), v.get("stats", {}))
                for k, v in data.items()
            }
        )
