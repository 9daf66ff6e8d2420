"""What the reported covariance says along directions the LiDAR cannot see (a corridor's axis).

The filter's own P is no guide there: the solution remapping (eskf.py) keeps the IMU's prediction along
such a direction, but the posterior still holds the plane-fit noise's spurious information about it, so
P claims millimetres while the position is dead-reckoned (sim corridor: σ ≈ 4 mm along the axis against
errors of 0.1–2.6 m after 10 s). The covariance a pose is published with therefore adds, along each
unobservable world direction, the position variance of dead reckoning with an acceleration error of
σ_a: (½ σ_a τ²)² over each stretch of motion τ since the direction was last observed. A rest (ZUPT) ends
a stretch: it stops the velocity error, not the position error already made, so finished stretches add
up. When the LiDAR observes the direction again the count starts over. σ_a defaults to 0.01 m/s², the
gravity that 1 mrad of pitch error leaks into the axis (the corridor's map pitch wanders 0.5–2 mrad).
The filter itself keeps its P: this changes what is reported, not the estimate, except at a rest. There
the zero-velocity update is given the velocity variance of the same dead reckoning, (σ_a τ)², along the
unobserved directions (`velocity_covariance`): with the filter's own (a few mm/s) it took back a 30–50
mm/s axial velocity error only a fraction per scan, and a short rest left most of it in place.
"""

from __future__ import annotations

import numpy as np

from services.lio.core.state import POS


class UnobservedDirections:
    def __init__(self, acc_std_m_s2: float) -> None:
        self.acc_std = acc_std_m_s2
        self._weak = np.zeros((3, 0))  # world directions (3×k) unobserved since `_since_ns`
        self._since_ns: int | None = None  # start of the current stretch of motion
        self._done_var = 0.0  # m², from the stretches that ended at a rest

    def update(self, stamp_ns: int, weak: np.ndarray, still: bool) -> None:
        """One scan's update: the directions it left unobservable, and whether it got a ZUPT."""
        if weak.shape[1] == 0:
            self._weak, self._since_ns, self._done_var = weak, None, 0.0
            return
        self._weak = weak
        if self._since_ns is None:
            self._since_ns = stamp_ns
        if still:  # the stretch ends here; the next starts from rest
            self._done_var += self._stretch_var(stamp_ns)
            self._since_ns = stamp_ns

    def variance(self, stamp_ns: int) -> float:
        """The dead-reckoning position variance (m²) along the unobserved directions at stamp_ns."""
        if self._since_ns is None:
            return 0.0
        return self._done_var + self._stretch_var(stamp_ns)

    def walked_s(self, stamp_ns: int) -> float:
        """τ: how long the current stretch of motion has gone on at stamp_ns, since the LiDAR last saw
        the direction or the rig last rested (0 while every direction is observed). The live service
        reports it: the operator's cue to stop for a moment."""
        if self._since_ns is None:
            return 0.0
        return max(stamp_ns - self._since_ns, 0) * 1e-9

    def velocity_covariance(self, stamp_ns: int) -> np.ndarray:
        """The dead-reckoning velocity covariance (3×3 world, m²/s²) the current stretch of motion has
        built along the unobserved directions by stamp_ns: (σ_a τ)² along each."""
        return (self.acc_std * self.walked_s(stamp_ns)) ** 2 * (self._weak @ self._weak.T)

    def reported(self, P: np.ndarray, stamp_ns: int) -> np.ndarray:
        """P with the dead-reckoning variance added along the unobserved directions (a copy)."""
        var = self.variance(stamp_ns)
        if var == 0.0:
            return P
        out = P.copy()
        out[POS, POS] += var * (self._weak @ self._weak.T)
        return out

    def _stretch_var(self, stamp_ns: int) -> float:
        tau = self.walked_s(stamp_ns)
        return (0.5 * self.acc_std * tau * tau) ** 2
