"""The iterated error-state Kalman update on the manifold, in information form.

Each iteration re-matches the points against the map at the current estimate and solves the
Gauss–Newton step of the MAP cost ‖x ⊟ x̂‖²_P + Σ_i r_i² / σ_i² (FAST-LIO, arXiv 2010.08196):

    (J⁻ᵀ P⁻¹ J⁻¹ + HᵀWH) δ = −J⁻ᵀ P⁻¹ (x ⊟ x̂) − HᵀW r,      x ← x ⊞ δ

H has N rows but only 6 (or 12, with the extrinsic) non-zero columns, so only a state-sized system is
solved. σ_i² is the plane's covariance plus the point's sensor covariance; the pose covariance is the
state's own and enters through P (the pose-inflated point covariance is used only for gating).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from services.lio.core.covariance import PointNoise
from services.lio.core.params import LioParams
from services.lio.core.state import BA, DIM, DIM_EXT, EXT_ROT, GRAV, POS, ROT, VEL, State
from services.lio.core.voxel_map import Match, VoxelMap
from umi3d.geometry import so3


@dataclass(frozen=True)
class UpdateResult:
    state: State
    P: np.ndarray
    match: Match
    information: np.ndarray  # 6×6 HᵀWH pose block (rot, pos), at the final estimate
    iterations: int
    points_world: np.ndarray
    residual: np.ndarray  # of the matched points, at the last linearisation
    # World directions (3×k) the LiDAR left unobservable; k = 0 unless degenerate.
    weak: np.ndarray = field(default_factory=lambda: np.zeros((3, 0)))


def _jacobian_inv(dx: np.ndarray) -> np.ndarray:
    """J⁻¹ mapping a step at x to a change of x ⊟ x̂ (right Jacobian inverse on the SO(3) blocks)."""
    J = np.eye(len(dx))
    J[ROT, ROT] = so3.right_jacobian_inv(dx[ROT])
    if len(dx) == DIM_EXT:
        J[EXT_ROT, EXT_ROT] = so3.right_jacobian_inv(dx[EXT_ROT])
    return J


def unobservable_translation(
    match: Match, weights: np.ndarray, min_eig: float, max_ratio: float
) -> np.ndarray:
    """World directions (3×k) along which the planes carry no real information.

    A direction u is weak when Σ nnᵀ has little along it (Voxel-SLAM's degeneracy test, eigenvalue
    below `min_eig`). Weak is not yet unobservable: a few true side faces may still hold it. What a
    featureless corridor leaves along its axis is only the plane fits' own normal noise, so u counts
    as unobservable when the information uᵀ(Σ w nnᵀ)u is within `max_ratio` of what that noise alone
    produces, uᵀ(Σ w Σ_nn)u (corridor: 1–3; a door panel seen edge-on: 12–70; a room: hundreds).
    """
    n = match.normal
    lam, vec = np.linalg.eigh(n.T @ n)
    weak = vec[:, lam < min_eig]
    if weak.shape[1] == 0:
        return weak
    info = weak.T @ ((n * weights[:, None]).T @ n) @ weak
    noise = weak.T @ np.einsum("n,nij->ij", weights, match.var_nn) @ weak
    keep = np.diag(info) < max_ratio * np.maximum(np.diag(noise), 1e-300)
    return weak[:, keep]


def _remap_step(step: np.ndarray, weak: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Solution remapping (Zhang et al., ICRA 2016): along unobservable directions the IMU prediction
    stands. In a corridor every normal is ⊥ the axis, yet plane-fit noise tilts thousands of them by a
    degree or two; that spurious axial information, and the prior's correlations that carry the other
    corrections into the axis, would otherwise stop the estimate or throw it along the corridor. So the
    step loses its axial part in position, velocity, gravity and (in the world) the acc bias."""
    Pi = np.eye(3) - weak @ weak.T
    out = step.copy()
    out[POS] = Pi @ step[POS]
    if len(step) >= DIM:
        out[VEL], out[GRAV] = Pi @ step[VEL], Pi @ step[GRAV]
        out[BA] = R.T @ Pi @ R @ step[BA]
    return out


def iterated_update(
    x_prior: State,
    P_prior: np.ndarray,
    points_lidar: np.ndarray,
    cov_lidar: np.ndarray,
    vmap: VoxelMap,
    params: LioParams,
) -> UpdateResult:
    dim = P_prior.shape[0]
    n_h = 12 if dim == DIM_EXT else 6
    # The Jacobian's columns: the pose, then (if estimated) the extrinsic, which sits at 18:24 in the state.
    cols = np.r_[0:6, 18:24] if n_h == 12 else np.arange(6)
    P_inv = np.linalg.inv(P_prior)
    x = x_prior
    weak = np.zeros((3, 0))
    converged = 0
    iterations, rematch = 0, True
    for _ in range(params.max_iterations):
        iterations += 1
        p_imu = x.lidar_to_imu(points_lidar)
        noise = PointNoise(p_imu, cov_lidar, x.R, x.R_il, P_prior[:6, :6])
        p_world = p_imu @ x.R.T + x.p
        # As in FAST-LIO, the same point–plane pairs are re-linearised between searches; they are searched
        # again after convergence if the pose moved away from where they were found, and before the last
        # iteration.
        if rematch:
            match = vmap.match(p_world, noise, params.gate_sigma)
            x_matched, rematch = x, False
        i, n = match.index, match.normal
        r, var_plane = match.evaluate(p_world)
        # Update noise: plane + sensor covariance, without the pose part (that is P's job).
        w = 1.0 / np.maximum(var_plane + noise.variance(i, n, with_pose=False), params.min_residual_var_m2)
        H = np.zeros((len(i), n_h))
        H[:, :6] = noise.jacobian(i, n)
        if n_h == 12:
            Rt_n = n @ x.R
            H[:, 6:9] = np.cross(points_lidar[i], Rt_n @ x.R_il)  # ([p_L]× R_ilᵀ Rᵀ n)ᵀ
            H[:, 9:12] = Rt_n
        HtW = H.T * w
        A = HtW @ H
        b = HtW @ r
        if params.project_degenerate:
            weak = unobservable_translation(match, w, params.degenerate_min_eig, params.remap_max_ratio)
        dx = x.boxminus(x_prior, dim)
        Jinv = _jacobian_inv(dx)
        info = Jinv.T @ P_inv @ Jinv
        info[np.ix_(cols, cols)] += A
        rhs = -Jinv.T @ (P_inv @ dx)
        rhs[cols] -= b
        step = np.linalg.solve(info, rhs)
        if weak.shape[1]:
            step = _remap_step(step, weak, x.R)
        x = x.boxplus(step)
        small = (
            np.degrees(np.linalg.norm(step[0:3])) < params.converge_rot_deg
            and np.linalg.norm(step[3:6]) < params.converge_pos_m
        )
        if small:
            # Converged: done, unless the estimate has moved far enough from where the points were
            # associated that some of them may now belong to other planes (then match again once).
            moved = x.boxminus(x_matched, 6)
            if converged or (
                np.linalg.norm(moved[3:6]) < params.rematch_m
                and np.degrees(np.linalg.norm(moved[0:3])) < params.rematch_deg
            ):
                break
            converged, rematch = 1, True
        elif iterations == params.max_iterations - 1:
            rematch = True
    P = np.linalg.inv(info)
    return UpdateResult(x, 0.5 * (P + P.T), match, A[:6, :6], iterations, p_world, r, weak)
