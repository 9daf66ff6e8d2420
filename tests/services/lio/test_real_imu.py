"""Forward propagation fed a real IMU (referenced in ../shared/data, never copied: BY-NC-SA).

gtsam_points' `continuous` test data: 237 s of a real 100 Hz IMU (m/s², rad/s) carried by hand along a
44 m path, and a 10 Hz trajectory of that IMU estimated from it (world z up). The trajectory is not
independent ground truth, but it was made by a different estimator (continuous-time, gtsam_points), so
agreement checks our conventions against reality: units, gravity's sign, the body-frame rate, the
mid-interval attitude and real 100 Hz timing jitter. Each window starts at the trajectory's pose and
velocity and runs the IMU through `propagate` alone (no LiDAR, no bias estimation).
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from services.lio.core.imu_buffer import ImuSamples
from services.lio.core.params import LioParams
from services.lio.core.propagation import propagate
from services.lio.core.state import DIM, State
from tests.fixtures.shared_data import SHARED_DATA

LOG = SHARED_DATA / "gtsam_points-testdata" / "continuous"
GRAVITY = np.array([0.0, 0.0, -9.80665])


def stamps_ns(text: np.ndarray) -> np.ndarray:
    """Decimal seconds as written ("1647090478.710633039") → int64 ns, without a float's rounding."""
    sec, _, frac = np.char.partition(text, ".").T
    return sec.astype(np.int64) * 10**9 + np.char.ljust(frac, 9, "0").astype(np.int64)


class Reference:
    """The trajectory at any stamp: slerp / linear position, velocity from its central differences."""

    def __init__(self, rows: np.ndarray) -> None:
        self.t0 = stamps_ns(rows[:1, 0])[0]
        self.s = (stamps_ns(rows[:, 0]) - self.t0) * 1e-9
        self.p = rows[:, 1:4].astype(float)
        self.v = np.gradient(self.p, self.s, axis=0)
        self.slerp = Slerp(self.s, Rotation.from_quat(rows[:, 4:8].astype(float)))

    def at(self, t_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = (t_ns - self.t0) * 1e-9
        interp = [np.interp(s, self.s, col) for col in (*self.p.T, *self.v.T)]
        return self.slerp(s).as_matrix(), np.array(interp[:3]), np.array(interp[3:])


@pytest.fixture(scope="module")
def log() -> tuple[np.ndarray, np.ndarray, np.ndarray, Reference]:
    assert LOG.exists(), f"{LOG} is missing: the real-data checks read ../shared/data beside the repo"
    imu = np.loadtxt(LOG / "imu.txt", dtype=str)
    return (
        stamps_ns(imu[:, 0]),
        imu[:, 4:7].astype(float),
        imu[:, 1:4].astype(float),
        Reference(np.loadtxt(LOG / "traj.txt", dtype=str)),
    )


def window_errors(log, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """(rotation °, position m) after `seconds` of propagation, one window starting every second."""
    t, gyro, acc, ref = log
    rot, pos = [], []
    starts = np.arange(t[0] + 10**9, t[-1] - int((seconds + 1) * 1e9), 10**9)
    for k0 in np.searchsorted(t, starts):
        k1 = np.searchsorted(t, t[k0] + int(seconds * 1e9))
        R0, p0, v0 = ref.at(int(t[k0]))
        x = State(int(t[k0]), R0, p0, v0, np.zeros(3), np.zeros(3), GRAVITY, np.eye(3), np.zeros(3))
        samples = ImuSamples(t[k0 : k1 + 1], gyro[k0 : k1 + 1], acc[k0 : k1 + 1])
        x1, _, _ = propagate(x, np.zeros((DIM, DIM)), samples, LioParams())
        R1, p1, _ = ref.at(x1.stamp_ns)
        rot.append(np.degrees(Rotation.from_matrix(R1.T @ x1.R).magnitude()))
        pos.append(np.linalg.norm(x1.p - p1))
    return np.array(rot), np.array(pos)


def test_real_imu_propagation_follows_the_reference_trajectory(log):
    # Measured: 1 s windows rotation median 0.021° (p95 0.038°), position median 1.5 cm (p95 2.6 cm):
    # an uncorrected acc bias of ~0.03 m/s² (the log's mean world acceleration is 9.846 m/s² at the start)
    # plus the reference's own velocity error. Acc in g, a flipped gravity or a world-frame rate would
    # miss by metres or degrees.
    rot, pos = window_errors(log, 1.0)
    assert len(rot) > 200
    assert np.median(rot) < 0.05 and np.percentile(rot, 95) < 0.1, (np.median(rot), np.percentile(rot, 95))
    assert np.median(pos) < 0.03 and np.percentile(pos, 95) < 0.05, (np.median(pos), np.percentile(pos, 95))
    # Position error grows like an acceleration error (t²), not like a velocity or timing error (t):
    # half-second windows err about a quarter as much (measured 0.37 cm against 1.46).
    _, pos_half = window_errors(log, 0.5)
    assert np.median(pos_half) < 0.4 * np.median(pos)
