"""Our FK against AgileX's own (piper_sdk), the Jacobian against finite differences, IK behaviour."""

from __future__ import annotations

import numpy as np
import pytest
from piper_sdk import C_PiperForwardKinematics
from scipy.spatial.transform import Rotation

from services.robot.core.arms import ARMS, arm_spec
from services.robot.core.ik import IkSolver
from services.robot.core.kinematics import rotation_error
from umi3d.geometry.so3 import rotation_angle_deg

MAX_FK_DIFF_MM = 1e-6


def test_piper_fk_matches_piper_sdk_dh():
    arm, ref = arm_spec("piper"), C_PiperForwardKinematics(dh_is_offset=1)
    rng = np.random.default_rng(0)
    for _ in range(100):
        q = rng.uniform(arm.q_min, arm.q_max)
        x, y, z, rx, ry, rz = ref.CalFK(list(q))[-1]  # mm and degrees, R = Rz·Ry·Rx
        T = arm.fk_flange(q)
        assert np.allclose(T[:3, 3] * 1000, [x, y, z], atol=MAX_FK_DIFF_MM)
        R_ref = Rotation.from_euler("xyz", [rx, ry, rz], degrees=True).as_matrix()
        assert rotation_angle_deg(R_ref, T[:3, :3]) < 1e-4


@pytest.mark.parametrize("name", sorted(ARMS))
def test_jacobian_matches_finite_differences(name):
    arm = arm_spec(name)
    q = arm.q_home + 0.1
    T, J = arm.chain.jacobian(q, arm.T_flange_tcp)
    eps = 1e-7
    for i in range(arm.dof):
        dq = np.zeros(arm.dof)
        dq[i] = eps
        T2 = arm.fk(q + dq)
        assert np.allclose((T2[:3, 3] - T[:3, 3]) / eps, J[:3, i], atol=1e-5)
        assert np.allclose(rotation_error(T2[:3, :3], T[:3, :3]) / eps, J[3:, i], atol=1e-5)


@pytest.mark.parametrize("name", sorted(ARMS))
def test_warm_started_ik_converges_on_servo_steps(name):
    arm = arm_spec(name)
    ik = IkSolver(arm)
    rng = np.random.default_rng(1)
    for _ in range(100):
        q = rng.uniform(arm.q_min + 0.1, arm.q_max - 0.1)
        target = arm.fk(np.clip(q + rng.normal(0, 0.03, arm.dof), arm.q_min, arm.q_max))
        result = ik.solve(target, q)
        assert result.ok and result.iterations <= 10
        assert np.linalg.norm(arm.fk(result.q)[:3, 3] - target[:3, 3]) < 1e-4
        assert np.all(result.q >= arm.q_min) and np.all(result.q <= arm.q_max)


def test_ik_stays_on_the_seed_branch_and_global_picks_nearest():
    arm = arm_spec("piper")
    ik = IkSolver(arm)
    q_seed = arm.q_home.copy()
    target = arm.fk(q_seed + np.array([0.05, 0.02, -0.03, 0.04, 0.02, 0.05]))
    local = ik.solve(target, q_seed)
    assert local.ok and np.max(np.abs(local.q - q_seed)) < 0.1
    best = ik.solve_global(target, q_seed, restarts=6)
    assert best.ok and np.linalg.norm(best.q - q_seed) <= np.linalg.norm(local.q - q_seed) + 1e-6


def test_ik_reports_unreachable_targets_instead_of_jumping():
    arm = arm_spec("piper")
    far = arm.fk(arm.q_home)
    far[:3, 3] = [1.5, 0.0, 0.2]  # twice the Piper's reach
    result = IkSolver(arm).solve(far, arm.q_home)
    assert not result.ok and result.position_error_m > 0.5
    assert np.all(result.q >= arm.q_min) and np.all(result.q <= arm.q_max)


def test_ik_iteration_cap_per_call():
    arm = arm_spec("piper")
    far = arm.fk(arm.q_home)
    far[:3, 3] = [1.5, 0.0, 0.2]
    ik = IkSolver(arm)
    assert ik.solve(far, arm.q_home, max_iterations=3).iterations == 3
    assert ik.solve(far, arm.q_home).iterations == ik.max_iterations
