"""Scan preprocessing: the range gate's ranges are numpy's norms to the bit."""

import numpy as np

from services.lio.core.preprocess import ranges


def test_ranges_are_bit_identical_to_numpy_norm_including_bad_returns():
    rng = np.random.default_rng(1)
    points = rng.normal(0, 10, (20_000, 3)) * rng.uniform(0.001, 1, (20_000, 1))
    points[:3] = [[np.nan, 0, 0], [np.inf, 1, 1], [0, 0, 0]]
    np.testing.assert_array_equal(ranges(points), np.linalg.norm(points, axis=1))
