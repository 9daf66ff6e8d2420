"""The single-sample quaternion conversions (used on the 100–200 Hz state streams) agree with scipy's,
sign included, on random rotations and on the hard cases: identity, half turns about each axis and
near them (where the trace formula loses its precision and the diagonal one must be picked)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from umi3d.geometry import so3

HARD = np.array(
    [[0, 0, 0], [1e-12, 0, 0], [np.pi, 0, 0], [0, np.pi, 0], [0, 0, np.pi], [0, np.pi - 1e-9, 0],
     [np.pi / np.sqrt(2), -np.pi / np.sqrt(2), 0], [0, 0, -np.pi + 1e-7]]
)  # fmt: skip


def test_quat_from_R_is_scipys_quaternion():
    rotations = Rotation.concatenate([Rotation.random(2000, random_state=7), Rotation.from_rotvec(HARD)])
    for R, expected in zip(rotations.as_matrix(), rotations.as_quat()):
        # scipy's own from_matrix picks the same formula, so the sign agrees too
        np.testing.assert_allclose(so3.quat_from_R(R), Rotation.from_matrix(R).as_quat(), atol=1e-15)
        q = np.array(so3.quat_from_R(R))
        assert min(np.abs(q - expected).max(), np.abs(q + expected).max()) < 1e-12


def test_R_from_quat_takes_any_norm():
    quats = Rotation.concatenate(
        [Rotation.random(2000, random_state=8), Rotation.from_rotvec(HARD)]
    ).as_quat()
    for q, scale in zip(quats, np.linspace(0.1, 10, len(quats))):
        np.testing.assert_allclose(so3.R_from_quat(q * scale), Rotation.from_quat(q).as_matrix(), atol=1e-14)


def test_T_from_pose_single_and_stacked_agree():
    r = Rotation.random(5, random_state=9)
    p = np.arange(15.0).reshape(5, 3)
    stacked = so3.T_from_pose(p, r.as_quat())
    singles = np.stack([so3.T_from_pose(p[i], r.as_quat()[i]) for i in range(5)])
    np.testing.assert_allclose(singles, stacked, atol=1e-14)
    np.testing.assert_allclose(stacked[:, :3, :3], r.as_matrix(), atol=1e-14)


def test_interpolate_pose_is_the_batch_slerp_at_one_time():
    """From tiny steps (where SLERP's sines vanish) to near half turns, including a pair whose
    quaternions point apart (the shorter way must be taken)."""
    rng = np.random.default_rng(10)
    for i in range(600):
        R_a = Rotation.random(random_state=i).as_matrix()
        step = rng.normal(size=3) * [1e-10, 1e-6, 1e-3, 0.3, 1.0, 3.0][i % 6]
        T_a = so3.make_T(R_a, rng.normal(size=3))
        T_b = so3.make_T(R_a @ so3.exp(step), rng.normal(size=3))
        f_ns = int(rng.integers(0, 1001))
        batch = so3.interpolate_poses(np.array([0, 1000]), np.stack([T_a, T_b]), np.array([f_ns]))[0]
        np.testing.assert_allclose(so3.interpolate_pose(T_a, T_b, f_ns / 1000), batch, atol=1e-13)
