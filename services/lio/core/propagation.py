"""IMU forward propagation of the state and its covariance, keeping the trajectory for undistortion.

Per IMU interval the mid-point of the two samples is the input (FAST-LIO), rotation integrates on SO(3),
and acceleration uses the mid-interval attitude: with the attitude at the interval start, 5 s of
synthetic wrist motion drift 2.8 cm instead of 0.07 mm (lio.md §1.2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from services.lio.core.imu_buffer import ImuSamples
from services.lio.core.params import LioParams
from services.lio.core.rows import rows
from services.lio.core.state import BA, BG, GRAV, POS, ROT, VEL, State
from umi3d.geometry import so3


@dataclass(frozen=True)
class Segment:
    """The propagated IMU trajectory over one interval: knots and the constant inputs between them."""

    t_ns: np.ndarray  # K+1 knot stamps
    R: np.ndarray  # (K+1, 3, 3) R_world_imu at the knots
    p: np.ndarray  # (K+1, 3)
    v: np.ndarray  # (K+1, 3)
    omega: np.ndarray  # (K, 3) bias-corrected body rate inside each interval
    acc_world: np.ndarray  # (K, 3) world acceleration inside each interval (gravity included)

    def poses_at(self, t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """R_world_imu (N,3,3) and p_world_imu (N,3) at any stamps (extrapolated at the ends)."""
        t_ns = np.asarray(t_ns, np.int64)
        k = np.clip(np.searchsorted(self.t_ns, t_ns, side="right") - 1, 0, len(self.omega) - 1)
        tau = ((t_ns - self.t_ns[k]) * 1e-9)[:, None]
        R = rows(self.R, k) @ so3.exp(rows(self.omega, k) * tau)
        p = rows(self.p, k) + rows(self.v, k) * tau + 0.5 * rows(self.acc_world, k) * tau**2
        return R, p


def _exp(w: np.ndarray) -> np.ndarray:
    """Rodrigues for one rotation vector (the batched so3.exp costs more than the maths here)."""
    theta = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if theta < 1e-8:
        return np.eye(3) + K
    return np.eye(3) + (math.sin(theta) / theta) * K + ((1 - math.cos(theta)) / theta**2) * (K @ K)


def propagate(
    x: State, P: np.ndarray, imu: ImuSamples, params: LioParams
) -> tuple[State, np.ndarray, Segment]:
    """Integrate `imu` (its first stamp must be x.stamp_ns) to its last stamp."""
    dim = P.shape[0]
    Q = np.diag(np.repeat([params.gyr_cov, params.acc_cov, params.b_gyr_cov, params.b_acc_cov], 3))
    K = len(imu) - 1
    Rs, ps, vs = [x.R], [x.p], [x.v]
    omegas, accs = np.zeros((K, 3)), np.zeros((K, 3))
    R, p, v = x.R, x.p, x.v
    eye3 = np.eye(3)
    for k in range(K):
        dt = (imu.t_ns[k + 1] - imu.t_ns[k]) * 1e-9
        w = 0.5 * (imu.gyro[k] + imu.gyro[k + 1]) - x.bg
        f = 0.5 * (imu.acc[k] + imu.acc[k + 1]) - x.ba
        dR = _exp(w * dt)
        R_mid = R @ _exp(w * (0.5 * dt))
        a = R_mid @ f + x.g
        # Error-state transition, right perturbation (δθ' = Exp(-ω dt) δθ - dt δbg, ...).
        F = np.eye(dim)
        F[ROT, ROT] = dR.T
        F[ROT, BG] = -eye3 * dt
        F[POS, VEL] = eye3 * dt
        F[VEL, ROT] = -R_mid @ so3.hat(f) * dt
        F[VEL, BA] = -R_mid * dt
        F[VEL, GRAV] = eye3 * dt
        G = np.zeros((dim, 12))
        G[ROT, 0:3] = -eye3 * dt
        G[VEL, 3:6] = -R_mid * dt
        G[BG, 6:9] = eye3 * dt
        G[BA, 9:12] = eye3 * dt
        P = F @ P @ F.T + G @ Q @ G.T
        p = p + v * dt + 0.5 * a * dt * dt
        v = v + a * dt
        R = R @ dR
        Rs.append(R), ps.append(p), vs.append(v)
        omegas[k], accs[k] = w, a
    seg = Segment(imu.t_ns.copy(), np.array(Rs), np.array(ps), np.array(vs), omegas, accs)
    return replace(x, stamp_ns=int(imu.t_ns[-1]), R=R, p=p, v=v), 0.5 * (P + P.T), seg
