"""`VoxelMap.accepts` names exactly the points `insert` would still use, so the pipeline may compute
world covariances for those alone (most points of a mapped place land in full voxels)."""

import copy

import numpy as np

from services.lio.core import LioParams
from services.lio.core.voxel_map import VoxelMap

PARAMS = LioParams(voxel_size_m=0.5, max_points_per_voxel=60)


def scene(rng: np.random.Generator, n: int) -> np.ndarray:
    """A floor (planar voxels that fill up) and a noisy blob (voxels that split into sub-voxels)."""
    floor = np.column_stack([rng.uniform(0, 3, n), rng.uniform(0, 3, n), rng.normal(0, 0.003, n)])
    blob = rng.normal([1.5, 1.5, 1.0], 0.3, (n // 2, 3))
    return np.vstack([floor, blob])


def cov_of(points: np.ndarray) -> np.ndarray:
    return np.tile(np.eye(3) * 0.003**2, (len(points), 1, 1))


def assert_same_map(a: VoxelMap, b: VoxelMap) -> None:
    for la, lb in zip(a.layers, b.layers):
        assert la.n == lb.n
        np.testing.assert_array_equal(la.keys, lb.keys)
        n = la.n
        for field in ("count", "split", "is_plane", "fitted_at", "sums", "normal", "origin"):
            np.testing.assert_array_equal(getattr(la, field)[:n], getattr(lb, field)[:n], err_msg=field)


def test_inserting_only_the_accepted_points_builds_the_same_map():
    rng = np.random.default_rng(3)
    base = VoxelMap(PARAMS)
    for _ in range(6):  # fill: floor voxels reach max_points, blob voxels split
        pts = scene(rng, 3000)
        base.insert(pts, cov_of(pts))
    assert any(layer.split[: layer.n].any() for layer in base.layers)
    batch = np.vstack([scene(rng, 3000), rng.uniform([5, 5, 0], [7, 7, 1], (500, 3))])  # + a new place
    wanted = base.accepts(batch)
    assert 0.02 < wanted.mean() < 0.5  # most land in full voxels; new and open ones are kept

    whole, subset = copy.deepcopy(base), copy.deepcopy(base)
    whole.insert(batch, cov_of(batch))
    subset.insert(batch[wanted], cov_of(batch[wanted]))
    assert_same_map(whole, subset)
    assert whole.layers[0].n > base.layers[0].n  # the new place made new voxels


def test_an_empty_map_accepts_every_point():
    pts = scene(np.random.default_rng(0), 200)
    assert VoxelMap(PARAMS).accepts(pts).all()
