"""SO(3) and SE(3) in plain numpy: hat/vee, exp/log, Jacobians, interpolation.

Conventions: rotation vectors in rad; quaternions (x, y, z, w) as scipy; `T_a_b` is a 4×4 homogeneous
matrix that maps points from frame b into frame a. Functions accept a single vector/matrix or a stack
(leading dimension N) where noted.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation, Slerp

_EPS = 1e-9


def hat(v: np.ndarray) -> np.ndarray:
    """3-vector (or N×3) → skew-symmetric 3×3 (or N×3×3) so that hat(a) @ b = a × b."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def vee(S: np.ndarray) -> np.ndarray:
    S = np.asarray(S)
    return np.stack([S[..., 2, 1], S[..., 0, 2], S[..., 1, 0]], axis=-1)


def exp(phi: np.ndarray) -> np.ndarray:
    """Rodrigues: rotation vector (3 or N×3) → rotation matrix."""
    phi = np.asarray(phi, dtype=float)
    theta = np.linalg.norm(phi, axis=-1)[..., None, None]
    K = hat(phi)
    small = theta < 1e-6
    theta_safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(theta_safe) / theta_safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(theta_safe)) / theta_safe**2)
    return np.eye(3) + a * K + b * (K @ K)


def log(R: np.ndarray) -> np.ndarray:
    """Rotation matrix (3×3 or N×3×3) → rotation vector, robust near 0 and π."""
    return Rotation.from_matrix(np.asarray(R)).as_rotvec()


def right_jacobian(phi: np.ndarray) -> np.ndarray:
    """J_r(φ): exp(φ + δ) ≈ exp(φ) exp(J_r(φ) δ)."""
    phi = np.asarray(phi, dtype=float)
    theta = float(np.linalg.norm(phi))
    K = hat(phi)
    if theta < 1e-6:
        return np.eye(3) - 0.5 * K + K @ K / 6.0
    return np.eye(3) - (1 - np.cos(theta)) / theta**2 * K + (theta - np.sin(theta)) / theta**3 * (K @ K)


def right_jacobian_inv(phi: np.ndarray) -> np.ndarray:
    phi = np.asarray(phi, dtype=float)
    theta = float(np.linalg.norm(phi))
    K = hat(phi)
    if theta < 1e-6:
        return np.eye(3) + 0.5 * K + K @ K / 12.0
    return np.eye(3) + 0.5 * K + (1 / theta**2 - (1 + np.cos(theta)) / (2 * theta * np.sin(theta))) * (K @ K)


def make_T(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Rotation(s) and translation(s) → 4×4 (or N×4×4)."""
    R, t = np.asarray(R, dtype=float), np.asarray(t, dtype=float)
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3], T[..., :3, 3], T[..., 3, 3] = R, t, 1.0
    return T


def inv_T(T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    R, t = T[..., :3, :3], T[..., :3, 3]
    Rt = np.swapaxes(R, -1, -2)
    return make_T(Rt, -(Rt @ t[..., None])[..., 0])


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply one 4×4 to N×3 points."""
    T = np.asarray(T)
    return np.asarray(points) @ T[:3, :3].T + T[:3, 3]


def T_from_pose(position: ArrayLike, quat_xyzw: ArrayLike) -> np.ndarray:
    """Position(s) and quaternion(s) (x y z w) → 4×4 (or N×4×4)."""
    q = np.asarray(quat_xyzw, dtype=float)
    R = R_from_quat(q) if q.ndim == 1 else Rotation.from_quat(q).as_matrix()
    return make_T(R, np.asarray(position, dtype=float))


def pose_from_T(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """4×4 (or N×4×4) → (position, quaternion x y z w)."""
    T = np.asarray(T)
    return T[..., :3, 3].copy(), Rotation.from_matrix(T[..., :3, :3]).as_quat()


def quat_from_R(R: np.ndarray) -> tuple[float, float, float, float]:
    """One rotation matrix → quaternion (x, y, z, w), as scipy's `from_matrix(R).as_quat()` gives it.

    For the per-sample paths (a 100–200 Hz state stream): scipy takes ~60 µs for a single matrix, this
    a few. The largest of (trace, diagonal) picks the well-conditioned formula (Shepperd / Markley)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = np.asarray(R, dtype=float).tolist()
    trace = m00 + m11 + m22
    m = ((m00, m01, m02), (m10, m11, m12), (m20, m21, m22))
    best = max(range(4), key=(m00, m11, m22, trace).__getitem__)
    q = [0.0, 0.0, 0.0, 0.0]
    if best == 3:
        q = [m21 - m12, m02 - m20, m10 - m01, 1.0 + trace]
    else:
        i, j, k = best, (best + 1) % 3, (best + 2) % 3
        q[i] = 1.0 - trace + 2.0 * m[i][i]
        q[j] = m[j][i] + m[i][j]
        q[k] = m[k][i] + m[i][k]
        q[3] = m[k][j] - m[j][k]
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm


def R_from_quat(quat_xyzw: ArrayLike) -> np.ndarray:
    """One quaternion (x, y, z, w; any norm) → 3×3 rotation matrix (the single-sample `from_quat`)."""
    x, y, z, w = (float(v) for v in np.asarray(quat_xyzw, dtype=float))
    s = 2.0 / (x * x + y * y + z * z + w * w)
    xx, yy, zz, xy, xz, yz, wx, wy, wz = (
        s * x * x,
        s * y * y,
        s * z * z,
        s * x * y,
        s * x * z,
        s * y * z,
        s * w * x,
        s * w * y,
        s * w * z,
    )
    return np.array(
        [
            [1.0 - yy - zz, xy - wz, xz + wy],
            [xy + wz, 1.0 - xx - zz, yz - wx],
            [xz - wy, yz + wx, 1.0 - xx - yy],
        ]
    )


def interpolate_poses(stamps_ns: np.ndarray, T: np.ndarray, query_ns: np.ndarray) -> np.ndarray:
    """SE(3) interpolation (linear translation, SLERP rotation) of N poses at M query times.

    Queries outside [stamps[0], stamps[-1]] are clamped to the ends; callers that care check first.
    """
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    query = np.clip(np.asarray(query_ns, dtype=np.int64), stamps[0], stamps[-1])
    # Relative times in float seconds from the first stamp: int64 ns would lose precision as float.
    ts = (stamps - stamps[0]) * 1e-9
    tq = (query - stamps[0]) * 1e-9
    T = np.asarray(T, dtype=float)
    rot = Slerp(ts, Rotation.from_matrix(T[:, :3, :3]))(tq).as_matrix()
    pos = np.stack([np.interp(tq, ts, T[:, :3, 3][:, i]) for i in range(3)], axis=-1)
    return make_T(rot, pos)


def interpolate_pose(T_a: np.ndarray, T_b: np.ndarray, f: float) -> np.ndarray:
    """`interpolate_poses` for one query at fraction f ∈ [0, 1] from T_a to T_b: quaternion SLERP (the
    same geodesic), some 30× faster than setting up scipy's Slerp for a single time."""
    qa, qb = np.array(quat_from_R(T_a[:3, :3])), np.array(quat_from_R(T_b[:3, :3]))
    dot = float(qa @ qb)
    if dot < 0.0:  # the nearer of the two quaternions of T_b's rotation
        qb, dot = -qb, -dot
    if dot > 1.0 - 1e-12:  # equal to rounding: linear, normalised below (sin θ would be ~0)
        q = qa + f * (qb - qa)
    else:
        theta = np.arccos(dot)
        q = (np.sin((1.0 - f) * theta) * qa + np.sin(f * theta) * qb) / np.sin(theta)
    T = np.eye(4)
    T[:3, :3] = R_from_quat(q / np.linalg.norm(q))
    T[:3, 3] = T_a[:3, 3] + f * (T_b[:3, 3] - T_a[:3, 3])
    return T


def rotation_angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Angle of R_aᵀ R_b, degrees (works on stacks)."""
    R = np.swapaxes(np.asarray(R_a), -1, -2) @ np.asarray(R_b)
    cos = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1) / 2, -1.0, 1.0)
    return np.degrees(np.arccos(cos))
