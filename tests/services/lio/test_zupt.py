"""Zero-velocity updates: the stillness tests of both sensors, the update itself, and its use in Lio."""

import numpy as np

from services.lio.core import Lio, LioParams
from services.lio.core.imu_buffer import ImuSamples
from services.lio.core.lio import initial_covariance
from services.lio.core.state import BA, DIM, VEL, State
from services.lio.core.zupt import PoseHistory, imu_still, zero_velocity_update
from tests.services.lio.synthetic import T_IMU_LIDAR, Motion, make_sequence, scans_with_imu
from umi3d.geometry import so3

G = np.array([0.0, 0.0, -9.81])


def state(t_ns=1_000_000_000, v=(0.0, 0.0, 0.0), p=(0.0, 0.0, 0.0)):
    z = np.zeros(3)
    return State(t_ns, np.eye(3), np.array(p, float), np.array(v, float), z, z, G, np.eye(3), z)


def window(acc_world, gyro=(0.0, 0.0, 0.0), n=101, seed=0, t_end=1_000_000_000):
    """IMU samples over the last 0.5 s of a rig with world acceleration `acc_world(t)` (level, no yaw)."""
    rng = np.random.default_rng(seed)
    t = t_end - (n - 1 - np.arange(n)) * 5_000_000
    a = np.array([acc_world((ti - t[0]) * 1e-9) for ti in t])
    acc = a - G + rng.normal(0, 0.014, (n, 3))  # specific force of a level IMU, datasheet noise
    return ImuSamples(t.astype(np.int64), np.tile(gyro, (n, 1)) + rng.normal(0, 1e-3, (n, 3)), acc)


def test_imu_stillness_needs_no_rotation_and_no_acceleration():
    params = LioParams()
    x = state()
    assert imu_still(window(lambda t: np.zeros(3)), x, params)
    assert not imu_still(window(lambda t: np.zeros(3), gyro=(0.0, 0.0, 0.05)), x, params)
    # A hand starting to move: 0.1 m/s² after a quarter of a second.
    assert not imu_still(window(lambda t: np.array([0.1 * (t > 0.25), 0.0, 0.0])), x, params)
    # A slow start, 0 to 0.04 m/s² across the window: under the 50 ms limit, caught by the change.
    creep = window(lambda t: np.array([0.08 * t, 0.0, 0.0]))
    assert not imu_still(creep, x, params)
    assert imu_still(creep, x, params.model_copy(update={"zupt_max_acc_change_m_s2": 1.0}))
    # An attitude error at rest: a constant 0.02 m/s² (2 mrad of pitch) is still rest ...
    assert imu_still(window(lambda t: np.array([0.02, 0.0, 0.0])), x, params)
    # ... but not a constant offset above the window mean's limit.
    assert not imu_still(window(lambda t: np.array([0.04, 0.0, 0.0])), x, params)


def test_lidar_stillness_ignores_the_unobservable_direction():
    params = LioParams()
    history = PoseHistory()
    for k in range(8):  # 0.7 s gliding 1 cm/s along x, perfectly still across
        history.add(state(t_ns=300_000_000 + k * 100_000_000, p=(0.001 * k, 0.0, 0.0)))
    x = state(t_ns=1_000_000_000, p=(0.007, 0.0, 0.0))
    assert not history.still(x, np.zeros((3, 0)), params)  # the LiDAR sees the glide
    assert history.still(x, np.array([[1.0], [0.0], [0.0]]), params)  # … unless x is unobservable
    assert not PoseHistory().still(x, np.zeros((3, 0)), params)  # nothing seen yet: not still


def test_zero_velocity_update_removes_the_velocity_and_its_uncertainty():
    P = initial_covariance(DIM)
    P[VEL, VEL] = np.eye(3) * 0.05**2
    x, P2 = zero_velocity_update(state(v=(0.04, -0.02, 0.0)), P, 0.005)
    assert np.linalg.norm(x.v) < 0.002
    assert np.all(np.diag(P2)[VEL] < 0.006**2)
    assert np.all(np.linalg.eigvalsh(P2) > -1e-12)  # Joseph form keeps P a covariance


def test_zero_velocity_update_leaves_acc_bias_and_gravity_alone():
    P = initial_covariance(DIM)
    P[VEL, VEL] = np.eye(3) * 0.05**2
    P[VEL, BA] = P[BA, VEL] = np.eye(3) * 1e-4  # correlated, as after a walk
    x0 = state(v=(0.04, -0.02, 0.0))
    x, P2 = zero_velocity_update(x0, P, 0.005)
    assert np.linalg.norm(x.v) < 0.002
    np.testing.assert_array_equal(x.ba, x0.ba)
    np.testing.assert_array_equal(x.g, x0.g)
    np.testing.assert_allclose(P2[BA, BA], P[BA, BA])  # nothing learnt about them


def test_a_rest_takes_back_an_unobserved_velocity_error_the_filter_is_sure_of():
    """Along a corridor's axis P claims a few mm/s while dead reckoning has made tens: given that
    variance, one ZUPT removes the error; with P's own it removes only a fraction."""
    P = initial_covariance(DIM)
    P[VEL, VEL] = np.eye(3) * 0.004**2
    x0 = state(v=(0.05, 0.0, 0.0))
    axis = np.array([[1.0], [0.0], [0.0]])
    P_before = P.copy()
    sure, _ = zero_velocity_update(x0, P, 0.01)
    honest, P2 = zero_velocity_update(x0, P, 0.01, (0.01 * 8.0) ** 2 * (axis @ axis.T))  # 8 s walked
    assert sure.v[0] > 0.04  # 86 % of the error survives
    assert abs(honest.v[0]) < 0.01
    np.testing.assert_array_equal(P, P_before)  # the caller's P is left alone
    assert np.all(np.linalg.eigvalsh(P2) > -1e-12)


def test_lio_applies_zero_velocity_updates_only_while_the_rig_rests():
    motion = Motion(static_s=2.0)
    seq = make_sequence(duration_s=4.0, points=1500, motion=motion, gyro_std=1e-3, acc_std=0.014)
    lio = Lio(LioParams(voxel_size_m=0.5), T_IMU_LIDAR)
    still = []
    for scan in scans_with_imu(lio, seq):
        est = lio.step(scan)
        if est.state is not None:
            t = (est.stamp_ns - seq.clouds[0].stamp_ns) * 1e-9
            R, p = seq.motion.imu_pose(np.array([t - 0.5, t]))
            moved = np.linalg.norm(p[1] - p[0]) + np.linalg.norm(so3.log(R[0].T @ R[1]))
            still.append((t, lio.still, moved))
    rest = [s for t, s, _ in still if 1.3 < t < 2.0]
    assert rest and all(rest)  # the static start, once the 0.5 s window is covered
    assert not any(s for t, s, moved in still if moved > 1e-3)  # never while the rig moves
