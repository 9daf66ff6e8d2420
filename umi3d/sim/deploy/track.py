"""The twin arm's true motion as it arrives: T_base_tcp and gripper width on the rig clock.

The arm twin publishes every other feedback period (100 Hz). A track holds the samples in time order and
answers the pose at any covered instant by SE(3) interpolation between the two samples around it (linear
translation, SLERP rotation), the width linearly. It grows while it is read: the camera's world waits
until the track covers an exposure (`wait_covers`) before it renders that exposure.
"""

from __future__ import annotations

import threading

import numpy as np

from umi3d.geometry import so3

_GROW = 4096


class ArmTrack:
    """Thread-safe: `add` from a bus callback, everything else from anywhere."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._stamps = np.zeros(_GROW, np.int64)
        self._T = np.zeros((_GROW, 4, 4))
        self._width = np.zeros(_GROW)
        self._n = 0
        self.out_of_order = 0  # samples older than the newest: dropped (a reordered or repeated message)

    def add(self, stamp_ns: int, T_base_tcp: np.ndarray, width_m: float) -> None:
        with self._cond:
            if self._n and stamp_ns <= self._stamps[self._n - 1]:
                self.out_of_order += 1
                return
            if self._n == len(self._stamps):
                self._stamps = np.concatenate([self._stamps, np.zeros_like(self._stamps)])
                self._T = np.concatenate([self._T, np.zeros_like(self._T)])
                self._width = np.concatenate([self._width, np.zeros_like(self._width)])
            self._stamps[self._n], self._T[self._n], self._width[self._n] = stamp_ns, T_base_tcp, width_m
            self._n += 1
            self._cond.notify_all()

    def __len__(self) -> int:
        return self._n

    @property
    def newest_ns(self) -> int | None:
        with self._cond:
            return int(self._stamps[self._n - 1]) if self._n else None

    def covers(self, t_ns: int) -> bool:
        stamps, _, _, n = self._snapshot()
        return n > 0 and stamps[0] <= t_ns <= stamps[n - 1]

    def wait_covers(self, t_ns: int, timeout_s: float) -> bool:
        """Block until a sample at or after t_ns has arrived (False after `timeout_s`)."""
        with self._cond:
            return self._cond.wait_for(lambda: self._n > 0 and self._stamps[self._n - 1] >= t_ns, timeout_s)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copies of (stamps_ns (N,), T_base_tcp (N,4,4), width_m (N,))."""
        with self._cond:
            n = self._n
            return self._stamps[:n].copy(), self._T[:n].copy(), self._width[:n].copy()

    def samples_since(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Samples index, index+1, ... (views: they never change once written)."""
        stamps, T, width, n = self._snapshot()
        return stamps[index:n], T[index:n], width[index:n]

    def pose(self, t_ns) -> np.ndarray:
        """T_base_tcp (M,4,4) at times t_ns (M,); held at the ends outside the covered span."""
        t = np.atleast_1d(np.asarray(t_ns, dtype=np.int64))
        stamps, T, _, n = self._snapshot()
        if n == 0:
            raise LookupError("the arm track is empty")
        if n == 1:
            return np.repeat(T[:1], len(t), axis=0)
        if len(t) == 1:  # a camera frame's pose: one query, without setting up SLERP
            i = min(max(int(np.searchsorted(stamps[:n], t[0], side="right")) - 1, 0), n - 2)
            f = float(np.clip((t[0] - stamps[i]) / (stamps[i + 1] - stamps[i]), 0.0, 1.0))
            return so3.interpolate_pose(T[i], T[i + 1], f)[None]
        lo, hi = self._window(stamps[:n], t)
        return so3.interpolate_poses(stamps[lo:hi], T[lo:hi], t)

    def width(self, t_ns) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t_ns, dtype=np.int64))
        stamps, _, width, n = self._snapshot()
        if n == 0:
            raise LookupError("the arm track is empty")
        lo, hi = self._window(stamps[:n], t) if n > 1 else (0, 1)
        s = stamps[lo:hi]
        return np.interp((t - s[0]).astype(float), (s - s[0]).astype(float), width[lo:hi])

    @staticmethod
    def _window(stamps: np.ndarray, t: np.ndarray) -> tuple[int, int]:
        """The samples around the queries (at least two): interpolating over the whole track would cost
        O(N) a query, and the track grows for as long as the arm runs."""
        n = len(stamps)
        lo = max(int(np.searchsorted(stamps, t.min(), side="right")) - 1, 0)
        hi = min(int(np.searchsorted(stamps, t.max(), side="left")) + 1, n)
        lo = min(lo, n - 2)
        return lo, max(hi, lo + 2)  # (lo clamped first: past the newest sample lo + 2 would overrun)

    def _snapshot(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        # The buffers are replaced when they grow: take all four under the lock. Rows below n never change.
        with self._cond:
            return self._stamps, self._T, self._width, self._n
