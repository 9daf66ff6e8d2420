"""The probabilistic voxel-plane map: a hash of voxels per octree layer, each holding plane sums.

Layer l has voxels of edge `voxel_size / 2^l`, aligned so that each voxel's eight children are the
layer-(l+1) voxels inside it. A voxel fits a plane once it has enough points; if its points are not
planar it is split and its points from then on also go to its children (the VoxelMap octree). A voxel
stops taking points after `max_points_per_voxel`, which freezes its plane as VoxelMap does.

Keys are packed int64 voxel indices kept sorted, so looking up thousands of points is one
`np.searchsorted` per layer instead of a Python dict access per point.

`evict_far` keeps the map a sliding window: root voxels (and everything inside them) far from the rig
are dropped, so a long session's map stays bounded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.lio.core.covariance import PointNoise
from services.lio.core.params import LioParams
from services.lio.core.plane import N_SUMS, fit_planes, plane_variance, point_sums, variance_form
from services.lio.core.preprocess import pack_keys
from services.lio.core.rows import rows, rows_where


class _Layer:
    """Voxels of one size: sorted keys → slots, and per-slot sums and plane estimates."""

    FIELDS = ("sums", "origin", "count", "fitted_at", "is_plane", "split", "normal", "center", "cov",
              "var_nn", "var_nq", "var_qq", "eigvals")  # fmt: skip

    def __init__(self, size_m: float, capacity: int = 4096) -> None:
        self.size = size_m
        self.keys = np.empty(0, np.int64)  # sorted
        self.slot_of = np.empty(0, np.int64)  # slot of each sorted key
        self.n = 0
        self._alloc(capacity)

    def _alloc(self, capacity: int) -> None:
        def grow(name: str, shape: tuple[int, ...], dtype=float) -> None:
            new = np.zeros((capacity, *shape), dtype)
            old = getattr(self, name, None)
            if old is not None:
                new[: self.n] = old[: self.n]
            setattr(self, name, new)

        grow("sums", (N_SUMS,))
        grow("origin", (3,))
        grow("count", (), np.int64)
        grow("fitted_at", (), np.int64)
        grow("is_plane", (), bool)
        grow("split", (), bool)
        grow("normal", (3,))
        grow("center", (3,))
        grow("cov", (6, 6))
        grow("var_nn", (3, 3))  # the plane covariance in the form matching needs (plane.variance_form)
        grow("var_nq", (3,))
        grow("var_qq", ())
        grow("eigvals", (3,))
        self.capacity = capacity

    def voxel_keys(self, points: np.ndarray) -> np.ndarray:
        return pack_keys(np.floor(points / self.size))

    def find(self, keys: np.ndarray) -> np.ndarray:
        """Slot of each key, -1 where the voxel does not exist."""
        if len(self.keys) == 0:
            return np.full(len(keys), -1, np.int64)
        pos = np.minimum(np.searchsorted(self.keys, keys), len(self.keys) - 1)
        return np.where(self.keys[pos] == keys, self.slot_of[pos], -1)

    def keep_only(self, keep: np.ndarray) -> None:
        """Drop the slots where `keep` (over slots 0..n) is False, compacting the rest in order."""
        m = int(keep.sum())
        new_slot = np.cumsum(keep) - 1
        for name in self.FIELDS:
            arr = getattr(self, name)
            arr[:m] = arr[: self.n][keep]
            arr[m : self.n] = 0
        alive = keep[self.slot_of]
        self.keys, self.slot_of = self.keys[alive], new_slot[self.slot_of[alive]]
        self.n = m

    def find_or_add(self, keys: np.ndarray, points: np.ndarray) -> np.ndarray:
        slots = self.find(keys)
        missing = slots < 0
        if missing.any():
            new_keys, first = np.unique(keys[missing], return_index=True)
            count = len(new_keys)
            if self.n + count > self.capacity:
                self._alloc(max(2 * self.capacity, self.n + count))
            new_slots = np.arange(self.n, self.n + count)
            self.origin[new_slots] = (np.floor(points[missing][first] / self.size) + 0.5) * self.size
            self.n += count
            at = np.searchsorted(self.keys, new_keys)
            self.keys = np.insert(self.keys, at, new_keys)
            self.slot_of = np.insert(self.slot_of, at, new_slots)
            slots[missing] = new_slots[np.searchsorted(new_keys, keys[missing])]
        return slots


@dataclass(frozen=True)
class Match:
    """Points (by index into the query) that matched a plane: the plane, and the residual and variance
    at the pose they were matched with. `evaluate` re-linearises the same pairs at a new pose."""

    index: np.ndarray
    normal: np.ndarray
    center: np.ndarray
    var_nn: np.ndarray
    var_nq: np.ndarray
    var_qq: np.ndarray
    residual: np.ndarray
    variance: np.ndarray
    layer: np.ndarray

    def evaluate(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals and plane variances of the matched points (`points` = all query points, moved)."""
        return plane_variance(
            rows(points, self.index), self.normal, self.center, self.var_nn, self.var_nq, self.var_qq
        )


class VoxelMap:
    """Multi-layer voxel-plane map with incremental insertion and Mahalanobis-gated matching."""

    def __init__(self, params: LioParams) -> None:
        self.params = params
        self.layers = [_Layer(params.voxel_size_m / 2**i) for i in range(params.max_layer + 1)]

    def __len__(self) -> int:
        return self.layers[0].n

    def n_planes(self) -> int:
        return int(sum(layer.is_plane[: layer.n].sum() for layer in self.layers))

    def insert(self, points: np.ndarray, cov: np.ndarray) -> None:
        """Add world points (N×3) with their world covariances (N×3×3)."""
        idx = np.arange(len(points))
        for depth, layer in enumerate(self.layers):
            if len(idx) == 0:
                break
            at = rows(points, idx)
            slots = layer.find_or_add(layer.voxel_keys(at), at)
            self._accumulate(layer, slots, at, rows(cov, idx))
            if depth < len(self.layers) - 1:
                idx = idx[layer.split[slots]]

    def accepts(self, points: np.ndarray) -> np.ndarray:
        """Which world points (N×3) `insert` would still add to a voxel: their voxel is new or not yet
        full, at the first layer whose voxel has not been split. Once a place is mapped most points land
        in full voxels (94 % in the sim curtain), so the caller computes covariances for these alone."""
        wanted = np.zeros(len(points), bool)
        idx = np.arange(len(points))
        for layer in self.layers:
            if len(idx) == 0:
                break
            slots = layer.find(layer.voxel_keys(rows(points, idx)))
            known = slots >= 0
            slots = np.where(known, slots, 0)
            split = known & layer.split[slots]
            full = known & (layer.count[slots] >= self.params.max_points_per_voxel)
            wanted[idx[~split & ~full]] = True
            idx = idx[split]
        return wanted

    def _accumulate(self, layer: _Layer, slots: np.ndarray, points: np.ndarray, cov: np.ndarray) -> None:
        p = self.params
        open_ = (layer.count[slots] < p.max_points_per_voxel) & ~layer.split[slots]
        slots, points, cov = slots[open_], rows_where(points, open_), rows_where(cov, open_)
        if len(slots) == 0:
            return
        order = np.argsort(slots, kind="stable")
        slots, points, cov = slots[order], rows(points, order), rows(cov, order)
        starts = np.flatnonzero(np.r_[True, slots[1:] != slots[:-1]])
        touched = slots[starts]
        sums = point_sums(points - rows(layer.origin, slots), cov)
        layer.sums[touched] += np.add.reduceat(sums, starts, axis=0)
        layer.count[touched] = layer.sums[touched, 0].astype(np.int64)
        n, fitted = layer.count[touched], layer.fitted_at[touched]
        due = touched[
            (n >= p.min_plane_points)
            & ((fitted == 0) | (n - fitted >= p.refit_every) | (n >= p.max_points_per_voxel))
        ]
        if len(due) == 0:
            return
        fit = fit_planes(rows(layer.sums, due))
        lam = fit.eigvals
        planar = (lam[:, 0] < p.plane_max_eigen_m2) & (
            lam[:, 1] > p.plane_min_ratio * np.maximum(lam[:, 0], 1e-12)
        )
        layer.fitted_at[due] = layer.count[due]
        layer.is_plane[due] = planar
        layer.normal[due], layer.center[due] = fit.normal, fit.center + rows(layer.origin, due)
        layer.cov[due], layer.eigvals[due] = fit.cov, lam
        layer.var_nn[due], layer.var_nq[due], layer.var_qq[due] = variance_form(fit.normal, fit.cov)
        if layer is not self.layers[-1]:
            layer.split[due[~planar]] = True

    def farthest(self, center: np.ndarray) -> float:
        """The largest per-axis distance from `center` of any root voxel's centre (0 if empty)."""
        root = self.layers[0]
        return float(np.max(np.abs(root.origin[: root.n] - center))) if root.n else 0.0

    def evict_far(self, center: np.ndarray, radius_m: float) -> int:
        """Drop every root voxel whose centre lies farther than `radius_m` from `center` along any axis,
        with its sub-voxels; returns the number of root voxels dropped."""
        root = self.layers[0]
        far = np.max(np.abs(root.origin[: root.n] - center), axis=1) > radius_m
        if not far.any():
            return 0
        far_keys = np.sort(pack_keys(np.floor(root.origin[: root.n][far] / root.size)))
        for layer in self.layers:
            keys = pack_keys(np.floor(layer.origin[: layer.n] / root.size))  # each slot's root voxel
            pos = np.minimum(np.searchsorted(far_keys, keys), len(far_keys) - 1)
            layer.keep_only(far_keys[pos] != keys)
        return int(far.sum())

    def match(self, points: np.ndarray, noise: PointNoise, gate_sigma: float) -> Match:
        """Best gated plane per point over all layers (highest likelihood 1/σ·exp(-r²/2σ²)), with σ²
        the plane's plus the point's variance (the latter with the pose uncertainty, for gating)."""
        n = len(points)
        best = np.full(n, -np.inf)
        best_layer = np.full(n, -1)
        best_slot = np.zeros(n, np.int64)
        best_r, best_var = np.zeros(n), np.ones(n)
        look = np.arange(n)  # points whose voxel at this layer may hold a plane
        for depth, layer in enumerate(self.layers):
            if len(look) == 0:
                break
            slots = layer.find(layer.voxel_keys(rows(points, look)))
            exists = slots >= 0
            planar = exists.copy()
            planar[exists] = layer.is_plane[slots[exists]]
            cand, s = look[planar], slots[planar]
            if len(cand):
                normal = rows(layer.normal, s)
                r, var = plane_variance(
                    rows(points, cand),
                    normal,
                    rows(layer.center, s),
                    rows(layer.var_nn, s),
                    rows(layer.var_nq, s),
                    rows(layer.var_qq, s),
                )
                var += noise.variance(cand, normal)
                score = -0.5 * np.log(var) - 0.5 * r * r / var
                better = (r * r < gate_sigma**2 * var) & (score > best[cand])
                c = cand[better]
                best[c], best_layer[c], best_slot[c], best_r[c], best_var[c] = (
                    score[better],
                    depth,
                    s[better],
                    r[better],
                    var[better],
                )
            split = exists.copy()
            split[exists] = layer.split[slots[exists]]
            look = look[split]
        index = np.flatnonzero(best_layer >= 0)
        m = len(index)
        normal, center, b = np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3))
        A, c = np.empty((m, 3, 3)), np.empty(m)
        for depth, layer in enumerate(self.layers):
            sel = best_layer[index] == depth
            s = best_slot[index[sel]]
            normal[sel], center[sel] = rows(layer.normal, s), rows(layer.center, s)
            A[sel], b[sel], c[sel] = rows(layer.var_nn, s), rows(layer.var_nq, s), layer.var_qq[s]
        return Match(index, normal, center, A, b, c, best_r[index], best_var[index], best_layer[index])
