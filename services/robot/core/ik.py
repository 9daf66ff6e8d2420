"""Inverse kinematics by warm-started damped least squares, within joint limits, nearest solution first.

For the servo loop the seed is the last commanded joint vector and the target moves a few millimetres per
tick, so two or three iterations converge (robot-can.md §3.3). We never ask the arm's firmware for IK:
Piper's closed-form solver flips joint 1 by 180° near the base axis (piper_sdk #111).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.robot.core.arms import ArmSpec
from services.robot.core.kinematics import rotation_error


@dataclass(frozen=True)
class IkResult:
    """Joint solution and how good it is; `ok` only when both tolerances are met."""

    q: np.ndarray
    ok: bool
    position_error_m: float
    rotation_error_rad: float
    iterations: int


@dataclass(frozen=True)
class IkSolver:
    """DLS: dq = Jᵀ(JJᵀ + λ²I)⁻¹ e, with e = [position error; rotation error] in the base frame."""

    arm: ArmSpec
    damping: float = 0.01
    max_iterations: int = 50
    max_step_rad: float = 0.2  # per iteration: keeps the solver on the seed's branch
    position_tol_m: float = 1e-4
    rotation_tol_rad: float = np.radians(0.05)
    rotation_weight_m: float = 0.2  # metres per radian: how much one radian of error counts

    def solve(
        self, T_base_tcp: np.ndarray, q_seed: np.ndarray, max_iterations: int | None = None
    ) -> IkResult:
        """`max_iterations` caps this call (the servo loop's per-tick budget); default: the solver's."""
        n = self.max_iterations if max_iterations is None else max_iterations
        q = np.clip(np.asarray(q_seed, dtype=float), self.arm.q_min, self.arm.q_max)
        w = np.array([1.0, 1.0, 1.0] + [self.rotation_weight_m] * 3)
        lam2 = self.damping**2 * np.eye(6)
        for it in range(n + 1):
            T, J = self.arm.chain.jacobian(q, self.arm.T_flange_tcp)
            e_pos = T_base_tcp[:3, 3] - T[:3, 3]
            e_rot = rotation_error(T_base_tcp[:3, :3], T[:3, :3])
            pos_err, rot_err = float(np.linalg.norm(e_pos)), float(np.linalg.norm(e_rot))
            if pos_err <= self.position_tol_m and rot_err <= self.rotation_tol_rad:
                return IkResult(q, True, pos_err, rot_err, it)
            if it == n:
                break
            Jw = w[:, None] * J
            dq = Jw.T @ np.linalg.solve(Jw @ Jw.T + lam2, w * np.concatenate([e_pos, e_rot]))
            step = float(np.max(np.abs(dq)))
            if step > self.max_step_rad:
                dq *= self.max_step_rad / step
            q = np.clip(q + dq, self.arm.q_min, self.arm.q_max)
        return IkResult(q, False, pos_err, rot_err, n)

    def solve_global(
        self,
        T_base_tcp: np.ndarray,
        q_seed: np.ndarray,
        restarts: int = 8,
        rng: np.random.Generator | None = None,
    ) -> IkResult:
        """Seed first, then home and random seeds; of the converged solutions the one nearest the seed.

        For moves far from the current pose (go-to-pose commands), never for the servo loop.
        """
        rng = rng or np.random.default_rng(0)
        seeds = [np.asarray(q_seed, dtype=float), self.arm.q_home]
        seeds += [rng.uniform(self.arm.q_min, self.arm.q_max) for _ in range(restarts)]
        best: IkResult | None = None
        for seed in seeds:
            result = self.solve(T_base_tcp, seed)
            if not result.ok:
                if best is None or (not best.ok and result.position_error_m < best.position_error_m):
                    best = result
                continue
            if (
                best is None
                or not best.ok
                or (np.linalg.norm(result.q - q_seed) < np.linalg.norm(best.q - q_seed))
            ):
                best = result
        assert best is not None
        return best
