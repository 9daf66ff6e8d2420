"""The reported covariance along directions the LiDAR cannot see: dead reckoning, stretch by stretch."""

import numpy as np

from services.lio.core.state import DIM, POS
from services.lio.core.unobserved import UnobservedDirections

S = 1_000_000_000
AXIS = np.array([[1.0], [0.0], [0.0]])


def test_variance_grows_with_the_square_of_the_time_squared_and_rests_keep_what_was_made():
    u = UnobservedDirections(0.01)
    u.update(0, AXIS, still=False)
    assert u.variance(10 * S) == (0.5 * 0.01 * 100) ** 2  # σ = 0.5 m after 10 s
    u.update(10 * S, AXIS, still=True)  # a rest: the stretch ends, its error stays
    assert u.variance(10 * S) == (0.5 * 0.01 * 100) ** 2
    assert u.variance(14 * S) == (0.5 * 0.01 * 100) ** 2 + (0.5 * 0.01 * 16) ** 2
    u.update(15 * S, np.zeros((3, 0)), still=False)  # the LiDAR sees the axis again
    assert u.variance(20 * S) == 0.0


def test_only_the_unobserved_direction_is_grown():
    u = UnobservedDirections(0.01)
    P = np.eye(DIM) * 1e-6
    u.update(0, AXIS, still=False)
    R = u.reported(P, 10 * S)
    assert R is not P and np.allclose(P, np.eye(DIM) * 1e-6)  # the filter's P is left alone
    grown = R - P
    assert np.isclose(grown[POS, POS][0, 0], 0.25) and np.count_nonzero(grown) == 1
    assert UnobservedDirections(0.01).reported(P, 10 * S) is P  # nothing unobserved: P as it is


def test_velocity_covariance_is_that_of_the_current_stretch_only():
    u = UnobservedDirections(0.01)
    assert not np.any(u.velocity_covariance(5 * S))  # nothing unobserved yet
    u.update(0, AXIS, still=False)
    V = u.velocity_covariance(20 * S)
    assert np.isclose(V[0, 0], (0.01 * 20) ** 2) and np.count_nonzero(V) == 1  # σ_v = 0.2 m/s
    u.update(20 * S, AXIS, still=True)  # a rest resets the velocity error (not the position's)
    assert np.isclose(u.velocity_covariance(22 * S)[0, 0], (0.01 * 2) ** 2)
    assert u.walked_s(22 * S) == 2.0
    u.update(23 * S, np.zeros((3, 0)), still=False)
    assert not np.any(u.velocity_covariance(30 * S)) and u.walked_s(30 * S) == 0.0
