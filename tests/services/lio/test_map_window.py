"""The map as a sliding window: far voxels are evicted whole, near ones untouched, memory stays bounded."""

import numpy as np

from services.lio.core import Lio, LioParams
from services.lio.core.voxel_map import VoxelMap
from tests.services.lio.synthetic import T_IMU_LIDAR, Motion, make_sequence, scans_with_imu

PARAMS = LioParams(voxel_size_m=0.5)


def wall(x0: float, rng: np.random.Generator, n: int = 4000) -> np.ndarray:
    """Points on the plane y = 1 over x in [x0, x0 + 2], z in [0, 2], with 5 mm noise."""
    p = np.column_stack([rng.uniform(x0, x0 + 2, n), np.full(n, 1.0), rng.uniform(0, 2, n)])
    return p + rng.normal(0, 0.005, p.shape)


def test_evict_far_drops_whole_voxels_and_keeps_the_rest_intact():
    rng = np.random.default_rng(0)
    cov = np.tile(np.eye(3) * 0.005**2, (4000, 1, 1))
    near, far = wall(0.0, rng), wall(20.0, rng)
    vmap, only_near = VoxelMap(PARAMS), VoxelMap(PARAMS)
    vmap.insert(np.vstack([near, far]), np.vstack([cov, cov]))
    only_near.insert(near, cov)
    dropped = vmap.evict_far(np.array([1.0, 0.0, 1.0]), radius_m=8.0)
    assert dropped > 0
    for kept, ref in zip(vmap.layers, only_near.layers):
        assert kept.n == ref.n  # every layer lost exactly the far wall's voxels
        assert np.all(np.abs(kept.origin[: kept.n, 0]) < 9.0)
        order_k, order_r = np.argsort(kept.keys), np.argsort(ref.keys)
        np.testing.assert_array_equal(kept.keys[order_k], ref.keys[order_r])
        slots_k, slots_r = kept.slot_of[order_k], ref.slot_of[order_r]
        np.testing.assert_allclose(kept.sums[slots_k], ref.sums[slots_r], atol=1e-9)
        np.testing.assert_array_equal(kept.is_plane[slots_k], ref.is_plane[slots_r])
    # Matching near the rig is what it was; new points far away start a fresh voxel.
    probe = wall(0.0, rng, 300)
    assert len(vmap.match(probe, _noise(probe), 3.0).index) > 250
    vmap.insert(wall(20.0, rng, 50), cov[:50])
    assert vmap.layers[0].n > only_near.layers[0].n


def _noise(points):
    from services.lio.core.covariance import PointNoise

    return PointNoise(points, np.tile(np.eye(3) * 1e-4, (len(points), 1, 1)), np.eye(3), np.eye(3), None)


def run_walk(params: LioParams) -> tuple[list[int], list[float], Lio]:
    seq = make_sequence(
        duration_s=8.0, points=1500, scene="corridor", motion=Motion(aggressive=0.2, walk_m_s=1.5), seed=5
    )
    lio = Lio(params, T_IMU_LIDAR)
    voxels, errors = [], []
    for scan in scans_with_imu(lio, seq):
        est = lio.step(scan)
        if est.state is not None:
            voxels.append(sum(layer.n for layer in lio.map.layers))
            t = (est.stamp_ns - seq.clouds[0].stamp_ns) * 1e-9
            errors.append(abs(est.state.T_world_lidar[1, 3] - seq.motion.lidar_pose(np.array([t]))[0, 1, 3]))
    return voxels, errors, lio


def test_a_long_walk_keeps_a_bounded_map():
    grown, _, _ = run_walk(PARAMS.model_copy(update={"map_radius_m": 1000.0}))
    bounded, errors, lio = run_walk(PARAMS.model_copy(update={"map_radius_m": 4.0}))
    # 11 m of corridor: without eviction the map keeps every voxel ever seen (40 m range, both ways);
    # with a 4 m window it stops growing once the rig has walked out of its first window.
    assert grown[-1] > 1.5 * max(bounded)
    half = len(bounded) // 2
    assert max(bounded[half:]) < 1.3 * max(bounded[:half])
    root = lio.map.layers[0]
    assert np.max(np.abs(root.origin[: root.n] - lio.x.p), axis=1).max() < 4.0 * 1.25 + 0.5
    assert max(errors) < 0.02  # across the corridor (along it only the IMU holds the pose)
