"""A recorded-demonstration stand-in: a pick-and-place TCP trajectory and the action chunks a UMI policy
would emit along it, for replay tests, the benchmark and the deploy checks until twin datasets exist.

Chunks are what the policy server must send: K absolute TCP targets stamped on the rig clock at
`obs_stamp + i·dt`, dt being the *dataset's* action step (UMI-3D: 20 Hz, 16 steps), and published
`obs_to_chunk` after the observation was captured (camera latency + inference).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from schemas import ActionChunk, Header
from services.robot.core.arms import ArmSpec
from umi3d.geometry.so3 import interpolate_poses, make_T


@dataclass(frozen=True)
class Demo:
    """A TCP trajectory in the robot's base frame: stamps (ns), T_base_tcp (N×4×4), gripper width (N, m)."""

    stamps_ns: np.ndarray
    T: np.ndarray
    width_m: np.ndarray

    def at(self, t_ns) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
        t = np.clip(np.atleast_1d(np.asarray(t_ns, dtype=np.int64)), self.stamps_ns[0], self.stamps_ns[-1])
        T = interpolate_poses(self.stamps_ns, self.T, t)
        width = np.interp(
            (t - self.stamps_ns[0]).astype(float),
            (self.stamps_ns - self.stamps_ns[0]).astype(float),
            self.width_m,
        )
        return T, width

    def window(self, t0_ns: int, t1_ns: int) -> Demo:
        keep = (self.stamps_ns >= t0_ns) & (self.stamps_ns <= t1_ns)
        return Demo(self.stamps_ns[keep], self.T[keep], self.width_m[keep])

    @property
    def duration_ns(self) -> int:
        return int(self.stamps_ns[-1] - self.stamps_ns[0])


def demo_chunk(
    demo: Demo, obs_ns: int, seq: int, stamps_ns: np.ndarray, demo_t_ns: np.ndarray
) -> ActionChunk:
    """The chunk a perfect policy sends for an observation at obs_ns: the demo's poses at demo times
    `demo_t_ns`, to be reached at `stamps_ns` (rig time)."""
    T, width = demo.at(demo_t_ns)
    return ActionChunk(
        header=Header(stamp_ns=obs_ns, seq=seq, frame_id="robot_base", source="replay"),
        obs_stamp_ns=obs_ns,
        stamps_ns=stamps_ns,
        eef_pos=np.ascontiguousarray(T[:, :3, 3]),
        eef_rot_axis_angle=Rotation.from_matrix(T[:, :3, :3]).as_rotvec(),
        gripper_width=width,
    )


def pick_and_place(arm: ArmSpec, rate_hz: float = 100.0) -> Demo:
    """Home → above the object → down, close → lift → across → down, open → home, with wrist yaw.

    Minimum-jerk segments (peak TCP speed ≈ 0.2 m/s), the home tool orientation turned about the vertical.
    """
    T_home = arm.fk(arm.q_home)
    p0 = T_home[:3, 3]
    R0 = Rotation.from_matrix(T_home[:3, :3])
    # (offset from home in m, yaw in deg, gripper width in m, segment duration in s)
    keys = [
        ((0.0, 0.0, 0.0), 0, 0.06, 0.0),
        ((0.02, 0.12, -0.06), 25, 0.06, 1.4),
        ((0.02, 0.12, -0.12), 25, 0.06, 1.0),
        ((0.02, 0.12, -0.12), 25, 0.02, 0.6),
        ((0.02, 0.12, -0.02), 25, 0.02, 1.0),
        ((-0.04, -0.12, -0.02), -20, 0.02, 1.6),
        ((-0.04, -0.12, -0.11), -20, 0.02, 1.0),
        ((-0.04, -0.12, -0.11), -20, 0.06, 0.6),
        ((0.0, 0.0, 0.0), 0, 0.06, 1.4),
    ]
    stamps, Ts, grips = [], [], []
    t0 = 0.0
    for a, b in zip(keys[:-1], keys[1:]):
        dur = b[3]
        n = max(int(round(dur * rate_hz)), 1)
        s = np.arange(n) / n
        blend = 10 * s**3 - 15 * s**4 + 6 * s**5  # minimum jerk
        pa, pb = p0 + np.array(a[0]), p0 + np.array(b[0])
        Ra = Rotation.from_euler("z", a[1], degrees=True) * R0
        Rb = Rotation.from_euler("z", b[1], degrees=True) * R0
        rel = (Ra.inv() * Rb).as_rotvec()
        for k in range(n):
            R = Ra * Rotation.from_rotvec(blend[k] * rel)
            Ts.append(make_T(R.as_matrix(), pa + blend[k] * (pb - pa)))
            grips.append(a[2] + blend[k] * (b[2] - a[2]))
            stamps.append(t0 + s[k] * dur)
        t0 += dur
    Ts.append(make_T((Rotation.from_euler("z", keys[-1][1], degrees=True) * R0).as_matrix(), p0))
    grips.append(keys[-1][2])
    stamps.append(t0)
    return Demo((np.array(stamps) * 1e9).astype(np.int64), np.array(Ts), np.array(grips))


def policy_chunks(
    demo: Demo,
    t0_ns: int,
    policy_hz: float = 10.0,
    horizon: int = 16,
    action_dt_ns: int = 50_000_000,
    obs_to_chunk_ns: int = 80_000_000,
) -> list[tuple[int, ActionChunk]]:
    """(publish time, chunk) for a policy that reproduces the demo exactly; demo time 0 = rig t0_ns."""
    out = []
    period_ns = int(1e9 / policy_hz)
    for seq, obs_ns in enumerate(range(t0_ns, t0_ns + demo.duration_ns, period_ns)):
        stamps = obs_ns + np.arange(horizon, dtype=np.int64) * action_dt_ns
        chunk = demo_chunk(demo, obs_ns, seq, stamps, stamps - t0_ns)
        out.append((obs_ns + obs_to_chunk_ns, chunk))
    return out
