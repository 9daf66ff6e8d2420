"""Frames of the simulated world for the camera twin, ray-traced in a child process.

Each frame is rendered for its own exposure window: the world at the exposure's middle, or averaged over
`blur_samples` instants across it (motion blur). The child (`umi3d.sim.worker`) builds the run's world
once and answers one request at a time, so the camera service's own process stays free to pair, encode
and publish. How fast it renders bounds the twin's frame rate: `TwinCamera` drops the triggers it cannot
serve in time, like a real camera at its maximum frame rate.

Where the camera is comes from one of two places:

- the scenario's script (collection: the person's hand), known for all time, so frames render ahead;
- the twin arm (deployment, `ArmPoseSource`): the camera rides on the arm's TCP, and the child follows the
  arm twin's true state on the bus (`umi3d/<rig>/robot_twin/truth`, rig clock) into an `ArmTrack`. The
  arm's future is not known, so a frame renders once the track covers its exposure: it comes about one
  render time after the exposure ends, which the service sees as camera latency. If the arm's truth
  stops (its twin is gone), a frame waits `wait_s` and then shows the arm where it was last seen.

`last_render_ns` is the time the child spent rendering the last frame, waiting excluded: the camera's
busy time.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection

import cv2
import numpy as np

from services.camera.backends.sensor import mosaic
from umi3d.sim.worker import TWIN_SESSION_S, parent_alive, spawn

_START_TIMEOUT_S = 60.0  # a child imports numpy and OpenCV and builds its world: seconds on a busy machine
_POLL_S = 0.2
_NICE = 5  # the child's scheduling niceness, above the services' (see _serve)
_FIRST_TRUTH_S = 30.0  # the arm twin publishes once it has the run's rig clock, as the camera does
log = logging.getLogger("services.camera.world")


@dataclass(frozen=True)
class ArmPoseSource:
    """The camera on the twin arm's wrist: where the arm's truth is published."""

    connect: tuple[str, ...]  # the bus router
    rig: str = "wrist"
    node: str = "robot_twin"
    wait_s: float = 1.0  # longest wait for the arm's truth to cover an exposure


class WorldSource:
    """`render(...)` blocks until the child has rendered that exposure; None once closed."""

    def __init__(self, scenario: str, seed: int, rig_t0_ns: int, width: int, height: int, scale: float = 0.25,
                 blur_samples: int = 1, arm: ArmPoseSource | None = None) -> None:  # fmt: skip
        import multiprocessing as mp

        self._conn, child_end = mp.get_context("spawn").Pipe()
        self._closed = False
        self._busy = threading.Lock()  # held while a request is out: close() waits for it to end
        self.last_render_ns: int | None = None
        args = (child_end, scenario, seed, rig_t0_ns, width, height, scale, blur_samples, arm, os.getpid())
        self._child = spawn(_serve, args, "camera-twin-world")
        child_end.close()
        if self._receive(_START_TIMEOUT_S) != "ready":
            raise RuntimeError(f"the camera twin's world renderer did not start: {self._why()}")

    def render(self, trigger_index: int, start_ns: int, exposure_ns: int, encoding: str) -> np.ndarray | None:
        with self._busy:
            if self._closed:
                return None
            self._conn.send((start_ns, exposure_ns, encoding))
            answer = self._receive(None)
            if answer is None:
                return None
            pixels, self.last_render_ns = answer
            return pixels

    def close(self) -> None:
        self._closed = True
        if self._child.is_alive():
            self._child.terminate()  # it holds nothing worth flushing
        self._child.join(5)
        with self._busy:  # a render in flight returns None within one poll
            self._conn.close()

    def _receive(self, timeout_s: float | None):  # type: ignore[no-untyped-def]
        waited = 0.0
        while not self._closed:
            if self._conn.poll(_POLL_S):
                try:
                    return self._conn.recv()
                except (EOFError, OSError):  # the child is gone (a close() racing this render resets it)
                    break
            if not self._child.is_alive():
                break
            waited += _POLL_S
            if timeout_s is not None and waited > timeout_s:
                break
        if self._closed:
            return None
        raise RuntimeError(f"the camera twin's world renderer stopped: {self._why()}")

    def _why(self) -> str:
        code = self._child.exitcode
        return "still starting" if code is None else f"exit code {code} (see its traceback above)"


def _serve(conn: Connection, scenario: str, seed: int, rig_t0_ns: int, width: int, height: int,
           scale: float, blur_samples: int, arm: ArmPoseSource | None, parent_pid: int) -> None:  # fmt: skip
    from umi3d.sim import load_scenario

    feed = None
    # The renderer stands in for the camera's own hardware: on a busy host it yields to the services.
    os.nice(_NICE)
    if arm is None:
        world = load_scenario(scenario, seed, duration_s=TWIN_SESSION_S, start_ns=rig_t0_ns)
    else:
        from umi3d.sim.deploy.feed import ArmFeed
        from umi3d.sim.deploy.world import DeployWorld

        feed = ArmFeed(arm.connect, arm.rig, arm.node)
        world = DeployWorld(scenario, seed, feed.track, start_ns=rig_t0_ns)
    camera = world.camera(scale=scale, blur_samples=blur_samples)
    _ = camera.rays  # the per-pixel rays, once
    conn.send("ready")
    stale = 0
    while parent_alive(parent_pid):
        if not conn.poll(1.0):
            continue
        try:
            start_ns, exposure_ns, encoding = conn.recv()
        except EOFError:
            break
        if feed is not None:
            timeout_s = arm.wait_s if len(feed.track) else _FIRST_TRUTH_S  # type: ignore[union-attr]
            if not feed.track.wait_covers(start_ns + exposure_ns, timeout_s):
                if len(feed.track) == 0:
                    raise RuntimeError(f"no arm truth on {feed.key} in {timeout_s:.0f} s: is the arm twin "
                                       "running with --truth-connect?")  # fmt: skip
                stale += 1
                if stale in (1, 10, 100) or stale % 1000 == 0:
                    log.warning(
                        "the arm's truth does not reach the exposure (%d frames): its last pose", stale
                    )
        began = time.perf_counter_ns()
        rgb = world.render(camera, start_ns, exposure_ns)
        if rgb.shape[:2] != (height, width):
            rgb = cv2.resize(rgb, (width, height), interpolation=cv2.INTER_LINEAR)
        conn.send((mosaic(rgb, encoding), time.perf_counter_ns() - began))
    if feed is not None:
        feed.close()
