"""Scan preprocessing: range gate and voxel-grid downsampling, before any point is deskewed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas import PointCloud
from services.lio.core.params import LioParams
from services.lio.core.rows import rows, rows_where

_BIAS = 1 << 20  # voxel indices fit in 21 bits each: ±2^20 voxels


def pack_keys(ijk: np.ndarray) -> np.ndarray:
    """N×3 integer voxel indices → one int64 key each (21 bits per axis)."""
    ijk = ijk.astype(np.int64) + _BIAS
    return (ijk[:, 0] << 42) | (ijk[:, 1] << 21) | ijk[:, 2]


def unpack_keys(keys: np.ndarray) -> np.ndarray:
    mask = (1 << 21) - 1
    return np.stack([(keys >> 42) & mask, (keys >> 21) & mask, keys & mask], -1) - _BIAS


@dataclass(frozen=True)
class Scan:
    """One sweep in the LiDAR frame: points (N×3, m) and absolute per-point stamps (int64 ns)."""

    stamp_ns: int
    end_ns: int
    points: np.ndarray
    t_ns: np.ndarray

    @classmethod
    def from_cloud(cls, cloud: PointCloud) -> Scan:
        t = cloud.point_stamps_ns()
        last = int(t.max()) if len(t) else cloud.stamp_ns
        end = cloud.stamp_ns + cloud.period_ns if cloud.period_ns > 0 else last
        return cls(cloud.stamp_ns, max(end, last), cloud.xyz.astype(np.float64), t)


def ranges(points: np.ndarray) -> np.ndarray:
    """|p| per row of N×3: np.linalg.norm's own sums, in its order (bit-identical), 5× faster for 20 000
    points (72 against 386 µs) without its general-purpose path."""
    sq = points * points
    return np.sqrt((sq[:, 0] + sq[:, 1]) + sq[:, 2])


def downsample(scan: Scan, params: LioParams) -> tuple[np.ndarray, np.ndarray]:
    """Points kept for matching (one per voxel) and their stamps, in time order."""
    r = ranges(scan.points)
    keep = np.isfinite(r) & (r > params.min_range_m) & (r < params.max_range_m)
    pts, t = rows_where(scan.points, keep), scan.t_ns[keep]
    if len(pts) == 0:
        return pts, t
    keys = pack_keys(np.floor(pts / params.downsample_m))
    # One point per voxel: sort the keys and keep each run's first. An unstable sort is ~2× faster than
    # np.unique(return_index=True); which point of a voxel survives is arbitrary but deterministic.
    order = np.argsort(keys)
    ks = keys[order]
    first = order[np.r_[True, ks[1:] != ks[:-1]]]
    if len(first) > params.max_points:  # a regular, deterministic thinning keeps the spatial spread
        first = first[np.linspace(0, len(first) - 1, params.max_points).astype(int)]
    first = np.sort(first)
    return rows(pts, first), t[first]
