"""Offline drift removal: a constant acceleration error between two rests is taken out exactly."""

import numpy as np

from services.lio.core.drift import DriftCorrection

AXIS = np.array([[1.0], [0.0], [0.0]])  # the unobservable world direction (a corridor along x)


def poses(p: np.ndarray) -> np.ndarray:
    T = np.tile(np.eye(4), (len(p), 1, 1))
    T[:, :3, 3] = p
    return T


def test_a_constant_acceleration_error_between_two_rests_is_removed():
    t_ns = np.arange(0, 9_000_000_000, 100_000_000)
    t = t_ns * 1e-9
    moving = (t > 1.0) & (t < 6.0)
    truth = np.column_stack([np.where(t > 1.0, 0.8 * np.minimum(t, 6.0) - 0.8, 0.0), 0.1 * t, 0 * t])
    a_err = np.array([0.004, 0.0, 0.0])  # the filter's axial acceleration error while moving
    s = np.clip(t - 1.0, 0.0, 5.0)
    estimate = truth + 0.5 * s[:, None] ** 2 * a_err  # the forward filter: the error grows, then stays
    drift = DriftCorrection()
    for k, tk in enumerate(t_ns):
        still = not moving[k]
        v_err = a_err * s[k] if t[k] <= 6.0 else np.zeros(3)
        v_before = v_err + np.array([0.0, 0.1, 0.0])  # + an observable (cross-axis) velocity: ignored
        drift.observe(int(tk), still, v_before, AXIS)
    assert len(drift.ramps) == 1  # the static start opens no ramp; the stop at 6 s closes one
    fixed = drift.apply(t_ns, poses(estimate))[:, :3, 3]
    assert np.abs(estimate - truth).max() > 0.04
    np.testing.assert_allclose(fixed, truth, atol=0.004 * 0.1 * 5)  # one scan of ramp timing


def test_nothing_is_corrected_where_every_direction_is_observed():
    drift = DriftCorrection()
    for k, still in enumerate([True, False, False, True]):
        drift.observe(k * 100_000_000, still, np.array([0.05, 0.0, 0.0]), np.zeros((3, 0)))
    T = poses(np.ones((4, 3)))
    assert drift.ramps == []
    np.testing.assert_array_equal(drift.apply(np.arange(4) * 100_000_000, T), T)


def test_a_ramp_starts_where_the_lidar_last_saw_the_direction():
    # A door panel seen edge-on for the last second of a 5 s motion: before that the LiDAR held the axis,
    # so the velocity error the rest finds grew over that second only, and only it is corrected.
    t_ns = np.arange(0, 7_000_000_000, 100_000_000)
    t = t_ns * 1e-9
    drift = DriftCorrection()
    for tk, tt in zip(t_ns, t):
        still = tt < 1.0 or tt >= 6.0
        weak = AXIS if 5.0 <= tt < 6.5 else np.zeros((3, 0))
        v_before = np.array([0.02, 0.0, 0.0]) if 1.0 <= tt <= 6.0 else np.zeros(3)  # what the ZUPT finds
        drift.observe(int(tk), still, v_before, weak)
    assert len(drift.ramps) == 1
    t0, t1, dv = drift.ramps[0]
    assert (t0, t1) == (4_900_000_000, 6_000_000_000)  # the last observed scan, not the rest at 0.9 s
    np.testing.assert_allclose(dv, [0.02, 0.0, 0.0])
    offset = drift.offset(t_ns)
    assert np.all(offset[t < 4.95] == 0.0)  # observed poses stay where the LiDAR put them
    np.testing.assert_allclose(offset[-1], [0.02 * 1.1 / 2, 0.0, 0.0])
