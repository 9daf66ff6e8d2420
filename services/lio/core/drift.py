"""Offline: take back the axial drift that a zero-velocity update reveals, over the motion before it.

Along a degenerate direction (a corridor's axis) the forward filter integrates whatever acceleration
error it has into velocity and position, and nothing corrects it until the rig stops. At the stop the
ZUPT sees the velocity error `dv` (the estimated velocity is what is left: the rig is at rest) and
resets it, but the position error it has built up stays, and the poses before it are already written.

Offline we may look back. If the acceleration error was constant over the motion since the previous
rest, or since the LiDAR last observed the direction if that came later (t0 → t1; a bias error seen
through a slowly changing attitude), the velocity error grew linearly
from 0 to dv and the position error is dv · s² / (2T) at s = t − t0, T = t1 − t0, and dv · T / 2 from
t1 on (the filter carries it on). That is the linear velocity-drift removal of foot-mounted INS, here
only along the directions the LiDAR left unobservable. Poses of every frame move by the same world
translation, so the correction applies to the LiDAR, camera and TCP alike.
"""

from __future__ import annotations

import numpy as np


class DriftCorrection:
    """Collects one velocity ramp per motion that ends in a ZUPT; `apply` corrects poses at any time."""

    def __init__(self) -> None:
        self.ramps: list[tuple[int, int, np.ndarray]] = []  # (t0_ns, t1_ns, dv world m/s)
        self._last_still_ns: int | None = None
        self._last_observed_ns: int | None = None  # the last scan whose update left nothing unobservable
        self._was_still = False

    def observe(self, stamp_ns: int, still: bool, v_before: np.ndarray, weak: np.ndarray) -> None:
        """One scan: whether it got a ZUPT, the velocity just before it, and the unobservable world
        directions (3×k) of its update."""
        starts_rest = still and not self._was_still
        if starts_rest and self._last_still_ns is not None and weak.shape[1]:
            # The error grew only while the LiDAR could not see the direction: from the previous rest, or
            # from the last scan that observed it if that came later (a door panel seen edge-on for the
            # last 1.5 s of a 5 s motion: spreading its ramp over 5 s moved observed poses by 4 cm).
            t0 = max(self._last_still_ns, self._last_observed_ns or 0)
            dv = weak @ (weak.T @ np.asarray(v_before, float))
            self.ramps.append((t0, stamp_ns, dv))
        if still:
            self._last_still_ns = stamp_ns
        if weak.shape[1] == 0:
            self._last_observed_ns = stamp_ns
        self._was_still = still

    def offset(self, t_ns) -> np.ndarray:
        """The world position error (N×3) the ramps attribute to the times t_ns."""
        t = np.atleast_1d(np.asarray(t_ns, np.int64))
        out = np.zeros((len(t), 3))
        for t0, t1, dv in self.ramps:
            T = (t1 - t0) * 1e-9
            s = np.clip((t - t0) * 1e-9, 0.0, T)
            out += (s * s / (2 * T))[:, None] * dv
        return out

    def apply(self, t_ns, T_world: np.ndarray) -> np.ndarray:
        """Poses (N×4×4, world ← frame) at t_ns with the drift taken out."""
        T = np.array(T_world, float, copy=True)
        if self.ramps and len(T):
            T[:, :3, 3] -= self.offset(t_ns)
        return T
