"""The live observation: images and TCP poses resampled to the camera's capture times, as in training.

Training takes, for the sample at frame t, the frames t − ds·k (k = h−1 … 0) of one timeline where image,
pose and gripper width share each frame's capture time. Live, the newest image fixes t; each earlier
step is the image captured nearest to t − k·step_dt (step_dt = ds frames of the dataset), and the TCP
pose and gripper width are the robot's 100 Hz state interpolated (SE(3) slerp) at those images' own
capture times. Before the history holds h steps, UMI's episode-start rule applies: the image of a
missing step repeats the earliest one picked, and its pose is the one at the first image's time.
Buffers are bounded by time and count: only the last `history_s` seconds of each stream are kept.
An image may come as a function that makes it (decode and transform): it is then made only if an
observation takes it, once. Most never are: an observation takes `obs_horizon` images, a few times a
second, of the 20 that arrive each second; one that cannot be made (a corrupt JPEG) is dropped from the
history and reported as `bad_image`.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from schemas import Header, PolicyObservation
from services.policy.core import pose_repr
from services.policy.model.config import ObsLayout
from umi3d.geometry import so3


class NotReadyError(RuntimeError):
    """No observation can be built yet (the reason is a short counter name, the message says more)."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


@dataclass
class Tolerances:
    image_ns: int  # an image may be this far from the wanted time (half a step)
    state_hold_ns: int = 30_000_000  # newest robot state may be this much older than an image (held)
    state_wait_ns: int = 20_000_000  # how long (wall time) to wait for a state at/after a new image


class _Image:
    """One image of the history: given, or made the first time it is asked for."""

    __slots__ = ("_make", "_rgb")

    def __init__(self, rgb: np.ndarray | Callable[[], np.ndarray]):
        self._rgb, self._make = (None, rgb) if callable(rgb) else (rgb, None)

    def rgb(self) -> np.ndarray:
        if self._rgb is None:
            self._rgb = self._make()  # type: ignore[misc]
            self._make = None
        return self._rgb


class ObservationAssembler:
    """Fed by the bus callbacks (any thread), read by the inference loop."""

    def __init__(self, layout: ObsLayout, history_s: float = 2.0, tolerances: Tolerances | None = None):
        self.layout = layout
        self.history_ns = int(history_s * 1e9)
        self.tol = tolerances or Tolerances(image_ns=layout.step_dt_ns // 2)
        self._lock = threading.Lock()
        self._images: deque[tuple[int, _Image]] = deque(maxlen=512)
        self._newest_arrival_ns = 0  # monotonic time the newest image arrived
        self._states: deque[tuple[int, np.ndarray, float]] = deque(maxlen=4096)
        self.start_pose: np.ndarray | None = None  # [x, y, z, rotvec] of the run's first observation

    def add_image(self, stamp_ns: int, rgb: np.ndarray | Callable[[], np.ndarray]) -> None:
        """An image through the shared transform (or a function giving it: called only if an observation
        takes the image), stamped with its capture time."""
        with self._lock:
            if self._images and stamp_ns <= self._images[-1][0]:
                raise ValueError(f"image at {stamp_ns} ns is not newer than the last ({self._images[-1][0]})")
            self._images.append((stamp_ns, _Image(rgb)))
            self._newest_arrival_ns = time.monotonic_ns()
            while self._images[0][0] < stamp_ns - self.history_ns:
                self._images.popleft()

    def add_state(self, stamp_ns: int, T_base_tcp: np.ndarray, gripper_width_m: float) -> None:
        with self._lock:
            if self._states and stamp_ns <= self._states[-1][0]:
                raise ValueError(f"robot state at {stamp_ns} ns is not newer than the last")
            self._states.append((stamp_ns, T_base_tcp, gripper_width_m))
            while self._states[0][0] < stamp_ns - self.history_ns:
                self._states.popleft()

    def reset(self) -> None:
        """A new run: forget the start pose (the next observation's current pose becomes it)."""
        with self._lock:
            self.start_pose = None

    @property
    def newest_image_ns(self) -> int | None:
        with self._lock:
            return self._images[-1][0] if self._images else None

    def assemble(self, seq: int = 0, source: str = "policy") -> PolicyObservation:
        with self._lock:
            images, states = list(self._images), list(self._states)
        if not images:
            raise NotReadyError("no_image", "no camera image yet")
        if not states:
            raise NotReadyError("no_state", "no robot state yet")
        h, dt = self.layout.obs_horizon, self.layout.step_dt_ns
        image_stamps = np.array([s for s, _ in images], np.int64)
        t_now = int(image_stamps[-1])
        picked: list[int] = []
        for k in range(h - 1, -1, -1):
            want = t_now - k * dt
            j = int(np.argmin(np.abs(image_stamps - want)))
            if abs(int(image_stamps[j]) - want) <= self.tol.image_ns:
                picked.append(j)
            elif want < image_stamps[0]:
                picked.append(-1)  # before the history: padded below
            else:
                raise NotReadyError(
                    "image_gap", f"no image within {self.tol.image_ns / 1e6:.0f} ms of {want} ns"
                )
        # UMI's start-of-episode rule: a missing image repeats the earliest one picked, while the pose
        # of that step is taken at the first image's time (training clamps the frame index to the start).
        first = next(j for j in picked if j >= 0)
        stamps = np.array([image_stamps[j] if j >= 0 else image_stamps[0] for j in picked], np.int64)
        picked = [first if j < 0 else j for j in picked]
        state_stamps = np.array([s for s, _, _ in states], np.int64)
        if t_now > state_stamps[-1]:
            # The robot's state for this moment may still be on its way: wait a little, then hold the last.
            if time.monotonic_ns() - self._newest_arrival_ns < self.tol.state_wait_ns:
                raise NotReadyError("state_pending", "waiting for the robot state at the image time")
            if t_now > state_stamps[-1] + self.tol.state_hold_ns:
                lag_ms = (t_now - state_stamps[-1]) / 1e6
                raise NotReadyError(
                    "state_lag", f"newest robot state is {lag_ms:.0f} ms older than the image"
                )
        # Clamped at the ends like training at an episode start; the lag check above bounds the far end.
        poses, widths = np.stack([T for _, T, _ in states]), np.array([w for _, _, w in states])
        if len(states) == 1:
            T, width = np.repeat(poses, len(stamps), axis=0), np.repeat(widths, len(stamps))
        else:
            T = so3.interpolate_poses(state_stamps, poses, stamps)
            width = np.interp(stamps, state_stamps, widths)
        pose = pose_repr.mat_to_pose(T)
        if self.start_pose is None:
            self.start_pose = pose[-1].copy()
        rgb = self._made([images[j] for j in picked])
        return PolicyObservation(
            header=Header(stamp_ns=t_now, seq=seq, frame_id="robot_base", source=source),
            stamps_ns=stamps,
            camera0_rgb=rgb,
            eef_pos=pose[:, :3],
            eef_rot_axis_angle=pose[:, 3:],
            gripper_width=width,
            start_pose=self.start_pose,
        )

    def _made(self, picked: list[tuple[int, _Image]]) -> np.ndarray:
        """The picked images, made where they were not yet; one that cannot be made leaves the history."""
        frames = []
        for stamp, image in picked:
            try:
                frames.append(image.rgb())
            except ValueError as e:
                with self._lock:
                    kept = ((s, i) for s, i in self._images if i is not image)
                    self._images = deque(kept, maxlen=self._images.maxlen)
                raise NotReadyError("bad_image", f"image at {stamp} ns: {e}") from e
        return np.stack(frames)
