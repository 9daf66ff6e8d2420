"""Zero-velocity updates: a still rig measures its own velocity, when both sensors agree that it is still.

Along a degenerate direction (a corridor's axis) only the IMU holds the pose, and whatever acceleration
error is left (an accelerometer bias a static start could not tell from tilt) integrates into velocity
and position. At rest v = 0 is a measurement (the foot-mounted INS's ZUPT, Skog et al. 2010); applied at
every pause, it resets the velocity error (and through P's correlations the position and attitude), and
the velocity error it removes is what the offline drift removal (drift.py) takes back.

Stillness itself is the hard part. The IMU cannot tell rest from a glide at constant velocity, and the
tail of a long, smooth move comes close: its acceleration fades faster than its velocity. So two tests
must pass over the last `zupt_window_s`:
  IMU    the world-frame acceleration R(f − b_a) + g and the body rate, each averaged over 50 ms (white
         noise out), stay below their limits all through the window, and the acceleration does not
         change across the window: a hand that starts to move slowly stays under the 50 ms limit for
         a second or more (sim corridor seed 0: a ZUPT held through such a start zeroed 4 cm/s and bent
         the acc bias; the walk that followed drifted 1.9 m);
  LiDAR  the scan-end poses in the window have not moved, in rotation and along every direction the
         LiDAR observes (in a corridor: across and up, not along).
A false detection in a glide's tail costs at most the rest of that glide (centimetres), and the rest that
follows a smooth stop is then detected truly.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from services.lio.core.imu_buffer import ImuSamples
from services.lio.core.params import LioParams
from services.lio.core.state import BA, DIM, GRAV, VEL, State
from umi3d.geometry import so3

SMOOTH_SAMPLES = 10  # 50 ms at 200 Hz


def _moving_average(x: np.ndarray, k: int) -> np.ndarray:
    c = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), x]), axis=0)
    return (c[k:] - c[:-k]) / k


def imu_still(imu: ImuSamples, x: State, params: LioParams) -> bool:
    """True if over `imu` (the window, ending at x.stamp_ns) the rig neither turned nor accelerated."""
    if len(imu) < 2 * SMOOTH_SAMPLES:
        return False
    omega = imu.gyro - x.bg
    w = _moving_average(omega, SMOOTH_SAMPLES)
    if np.max(np.linalg.norm(w, axis=1)) > params.zupt_max_gyro_rad_s:
        return False
    # Attitude at each sample from the gyro, backwards from x (small: the rig barely turns in the window).
    dt = np.diff(imu.t_ns) * 1e-9
    phi = np.zeros((len(imu), 3))
    phi[:-1] = -np.cumsum((0.5 * (omega[1:] + omega[:-1]) * dt[:, None])[::-1], axis=0)[::-1]
    R_k = x.R @ so3.exp(phi)
    a_world = np.einsum("nij,nj->ni", R_k, imu.acc - x.ba) + x.g
    a = _moving_average(a_world, SMOOTH_SAMPLES)
    if np.max(np.linalg.norm(a, axis=1)) > params.zupt_max_acc_m_s2:
        return False
    # A hand that starts to move slowly stays under the 50 ms limit for a second or more; its acceleration
    # grows across the window, so the second half's mean differs from the first's (each 10× less noisy
    # than a 50 ms mean). A constant offset is what an attitude error looks like at rest, so the window's
    # mean itself only has a loose limit.
    if np.linalg.norm(a_world.mean(0)) > params.zupt_max_mean_acc_m_s2:
        return False
    half = len(a_world) // 2
    change = a_world[half:].mean(0) - a_world[:half].mean(0)
    return bool(np.linalg.norm(change) <= params.zupt_max_acc_change_m_s2)


class PoseHistory:
    """The last scan-end poses, to ask whether the LiDAR saw the rig move."""

    def __init__(self, maxlen: int = 64) -> None:
        self._poses: deque[tuple[int, np.ndarray, np.ndarray]] = deque(maxlen=maxlen)

    def add(self, x: State) -> None:
        self._poses.append((x.stamp_ns, x.R.copy(), x.p.copy()))

    def still(self, x: State, weak: np.ndarray, params: LioParams) -> bool:
        """True if every pose of the last `zupt_window_s` is within the limits of x, in rotation and
        in position projected off the unobservable directions `weak` (3×k, world)."""
        t0 = x.stamp_ns - int(params.zupt_window_s * 1e9)
        window = [(t, R, p) for t, R, p in self._poses if t >= t0]
        if not window or window[0][0] > t0 + 150_000_000:  # the window is not covered yet
            return False
        Pi = np.eye(3) - weak @ weak.T
        for _, R, p in window:
            if np.linalg.norm(Pi @ (x.p - p)) > params.zupt_max_motion_m:
                return False
            if np.degrees(np.linalg.norm(so3.log(R.T @ x.R))) > params.zupt_max_rot_deg:
                return False
        return True


def zero_velocity_update(
    x: State, P: np.ndarray, std_m_s: float, unobserved_vel_cov: np.ndarray | None = None
) -> tuple[State, np.ndarray]:
    """The Kalman update with the measurement v = 0 (σ = std_m_s per axis); Joseph form.

    `unobserved_vel_cov` (3×3 world) is added to P's velocity block first: the variance dead reckoning
    has built along directions the LiDAR cannot see, which P does not hold (unobserved.py). Sim corridor
    with a 2 s pause every ~4 m, eight seeds, worst 10 s mean: live 0.38 -> 0.27 m, offline 0.13 ->
    0.08 m; without the pauses (rests 21-28 s apart) 0.79 / 0.29 -> 0.78 / 0.29 m.

    The accelerometer bias and gravity are left as they are (their gain rows are zero; the Joseph form
    keeps P consistent for any gain). At rest, the LiDAR map's pitch error (0.5-2 mrad in the sim
    corridor, 5-15× what P claims) reads as a 0.005-0.02 m/s² world acceleration; a full update takes it
    for a bias error and carries that into the next walk. Sim corridor, seeds 0-7, worst 10 s drift:
    live 7.7 -> 2.6 m, offline 7.7 -> 1.7 m, together with the loose mean test above.
    """
    dim = P.shape[0]
    if unobserved_vel_cov is not None:
        P = P.copy()
        P[VEL, VEL] += unobserved_vel_cov
    H = np.zeros((3, dim))
    H[:, VEL] = np.eye(3)
    S = P[VEL, VEL] + np.eye(3) * std_m_s**2
    K = np.linalg.solve(S, P[VEL, :]).T  # P Hᵀ S⁻¹, S symmetric
    if dim >= DIM:
        K[BA, :], K[GRAV, :] = 0.0, 0.0
    dx = K @ (-x.v)
    IKH = np.eye(dim) - K @ H
    P = IKH @ P @ IKH.T + (K * std_m_s**2) @ K.T
    return x.boxplus(dx if dim >= DIM else dx[:6]), 0.5 * (P + P.T)
