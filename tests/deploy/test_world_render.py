"""The deploy world's camera path: the arm track's interpolation, the renderer's reuse of the rig's hits."""

from __future__ import annotations

import numpy as np
import pytest

from tests.deploy.helpers import demo_track
from umi3d.geometry import so3
from umi3d.sim.deploy.placement import placement
from umi3d.sim.deploy.world import DeployWorld


@pytest.fixture(scope="module")
def demo():
    return demo_track(placement("cup_saucer", 0))


def test_the_track_answers_one_time_as_it_answers_many(demo):
    track, _, (t0, t1) = demo
    stamps, T, width = track.arrays()
    queries = np.r_[t0 - 10**9, np.linspace(t0, t1, 97).astype(np.int64), t1 + 10**9]
    batch = track.pose(queries)
    single = np.stack([track.pose(t)[0] for t in queries])
    np.testing.assert_allclose(single, batch, atol=1e-12)
    np.testing.assert_allclose(batch, so3.interpolate_poses(stamps, T, queries), atol=1e-12)
    # The width is read from the samples around the queries only; it matches the whole track's.
    whole = np.interp((queries - stamps[0]).astype(float), (stamps - stamps[0]).astype(float), width)
    np.testing.assert_array_equal(track.width(queries), whole)
    np.testing.assert_array_equal(np.concatenate([track.width(t) for t in queries]), whole)


def test_frames_that_reuse_the_rigs_hits_equal_frames_rendered_afresh(demo):
    """Across a stretch where the gripper closes: while the fingers stand still the rig's last hits are
    reused, when they move they are cast again, and every frame equals one rendered from scratch."""
    track, _, (t0, t1) = demo
    world = DeployWorld("cup_saucer", 0, track, start_ns=t0)
    width = track.width(np.arange(t0, t1, 50_000_000))
    closing = int(np.flatnonzero(np.abs(np.diff(width)) > 1e-4)[0])  # the first moving frame
    starts = t0 + 50_000_000 * np.arange(max(closing - 3, 0), closing + 4)
    camera = world.camera(scale=0.0625)
    casts = set()
    for start in starts:
        frame = world.render(camera, int(start), 5_000_000)
        casts.add(id(camera.rig_hits_cache[2]))
        np.testing.assert_array_equal(frame, world.render(world.camera(scale=0.0625), int(start), 5_000_000))
    assert 1 < len(casts) < len(starts)  # both reused and cast again
