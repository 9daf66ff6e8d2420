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

`workers` children render side by side, each frame in whichever is free: a renderer that needs longer
than a trigger period on a loaded host then still serves every trigger if another core has room.
`last_render_ns` is the time a child spent rendering the last frame this thread asked for, waiting
excluded: the camera's busy time for that frame.
"""

from __future__ import annotations

import logging
import os
import queue
import threading
import time
from collections.abc import Callable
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
    """`render(...)` blocks until a child has rendered that exposure; None once closed. Thread-safe: up to
    `workers` renders run at once."""

    def __init__(self, scenario: str, seed: int, rig_t0_ns: int, width: int, height: int, scale: float = 0.25,
                 blur_samples: int = 1, arm: ArmPoseSource | None = None,
                 workers: int = 1) -> None:  # fmt: skip
        if workers < 1:
            raise ValueError(f"workers must be at least 1, not {workers}")
        self.workers = workers
        self._closed = False
        self._local = threading.local()
        args = (scenario, seed, rig_t0_ns, width, height, scale, blur_samples, arm, os.getpid())
        self._children = [_Renderer(args, f"camera-twin-world-{i}") for i in range(workers)]
        self._idle: queue.Queue[_Renderer] = queue.Queue()
        for child in self._children:  # all start at once; each builds its world in its own process
            if child.receive(_START_TIMEOUT_S, lambda: self._closed) != "ready":
                self.close()
                raise RuntimeError(f"the camera twin's world renderer did not start: {child.why()}")
            self._idle.put(child)

    @property
    def last_render_ns(self) -> int | None:
        return getattr(self._local, "render_ns", None)

    def render(self, trigger_index: int, start_ns: int, exposure_ns: int, encoding: str) -> np.ndarray | None:
        child = self._idle.get()
        try:
            answer = child.ask((start_ns, exposure_ns, encoding), lambda: self._closed)
        finally:
            self._idle.put(child)
        if answer is None:
            return None
        pixels, self._local.render_ns = answer
        return pixels

    def close(self) -> None:
        self._closed = True
        for child in self._children:
            child.close()


class _Renderer:
    """One render child and the pipe to it; one request at a time."""

    def __init__(self, args: tuple, name: str) -> None:
        import multiprocessing as mp

        self.conn, child_end = mp.get_context("spawn").Pipe()
        self.busy = threading.Lock()  # held while a request is out: close() waits for it to end
        self.process = spawn(_serve, (child_end, *args), name)
        child_end.close()

    def ask(self, request: tuple, closed: Callable[[], bool]):  # type: ignore[no-untyped-def]
        with self.busy:
            if closed():
                return None
            self.conn.send(request)
            return self.receive(None, closed)

    def close(self) -> None:
        if self.process.is_alive():
            self.process.terminate()  # it holds nothing worth flushing
        self.process.join(5)
        with self.busy:  # a render in flight returns None within one poll
            self.conn.close()

    def receive(self, timeout_s: float | None, closed: Callable[[], bool]):  # type: ignore[no-untyped-def]
        waited = 0.0
        while not closed():
            if self.conn.poll(_POLL_S):
                try:
                    return self.conn.recv()
                except (EOFError, OSError):  # the child is gone (a close() racing this render resets it)
                    break
            if not self.process.is_alive():
                break
            waited += _POLL_S
            if timeout_s is not None and waited > timeout_s:
                break
        if closed():
            return None
        raise RuntimeError(f"the camera twin's world renderer stopped: {self.why()}")

    def why(self) -> str:
        code = self.process.exitcode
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
