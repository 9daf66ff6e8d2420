"""The 200 Hz control thread: drain inputs, tick the controller, drive the arm, report.

Inputs arrive on zenoh threads and are queued; the loop takes *all* of them at the start of a tick, so a
chunk is ingested as one message in one tick (UMI's controllers take one waypoint per tick, which hides
65–85 ms of latency behind a 16-step chunk at 200 Hz; robot-can.md §4.2). Ticks run on absolute
monotonic deadlines, so a late tick does not shift the ones after it. Every tick ends with a sleep, at
least `MIN_YIELD_S` even when late: a thread that only drops the GIL for short calls (numpy's linalg,
each CAN write) keeps it from the CAN reader indefinitely, because a waiting thread asks for a switch
only after 5 ms without one (CPython's GIL; bpo-7946). Seen as 60 ms `arm_lost` spans with the arm
answering on time.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable

import numpy as np

from schemas import ActionChunk, RobotCommand
from services.robot.clock import RigClock
from services.robot.core.controller import ArmOutput, Controller
from services.robot.drivers.base import ArmDriver

log = logging.getLogger(__name__)
MIN_YIELD_S = 0.0002


class PeriodStats:
    """Tick-to-tick periods; reports jitter as |period − nominal| percentiles in µs."""

    def __init__(self, nominal_ns: int, size: int = 4000):
        self.nominal_ns, self._buf = nominal_ns, np.zeros(size, dtype=np.int64)
        self._n = 0
        self._last: int | None = None

    def add(self, t_ns: int) -> None:
        if self._last is not None:
            self._buf[self._n % len(self._buf)] = t_ns - self._last
            self._n += 1
        self._last = t_ns

    def summary(self) -> dict[str, float]:
        p = self._buf[: min(self._n, len(self._buf))]
        if len(p) == 0:
            return {}
        dev = np.abs(p - self.nominal_ns) / 1e3
        return {
            "period_mean_us": float(p.mean() / 1e3),
            "jitter_p50_us": float(np.percentile(dev, 50)),
            "jitter_p99_us": float(np.percentile(dev, 99)),
            "jitter_max_us": float(dev.max()),
        }


class ControlLoop:
    def __init__(
        self,
        controller: Controller,
        driver: ArmDriver,
        clock: RigClock,
        rate_hz: float = 200.0,
        on_tick: Callable[[int, ArmOutput], None] | None = None,
        min_yield_s: float = MIN_YIELD_S,
    ):
        self.controller, self.driver, self.clock = controller, driver, clock
        self.min_yield_s = min_yield_s
        self.period_ns = int(1e9 / rate_hz)
        self.on_tick = on_tick
        self.periods = PeriodStats(self.period_ns)
        self.late_ticks = 0
        self.errors = 0  # ticks that raised: logged, counted, and the loop goes on
        self.chunk_to_command_ns: int | None = None  # last chunk: queued → its first command on the bus
        self._inputs: queue.SimpleQueue[tuple[object, int]] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="robot-control", daemon=True)

    def submit(self, msg: ActionChunk | RobotCommand) -> None:
        """Thread-safe: hand a chunk or a command to the next tick."""
        self._inputs.put((msg, time.monotonic_ns()))

    def start(self) -> ControlLoop:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)

    def _run(self) -> None:
        deadline = time.monotonic_ns()
        while not self._stop.is_set():
            try:
                self._tick()
            except Exception:
                self.errors += 1
                log.exception("control tick failed (%d so far)", self.errors)
            deadline += self.period_ns
            sleep_ns = deadline - time.monotonic_ns()
            if sleep_ns < -self.period_ns:  # more than a tick behind: skip ahead, don't burst
                self.late_ticks += 1
                deadline = time.monotonic_ns()
            time.sleep(max(sleep_ns / 1e9, self.min_yield_s))

    def _tick(self) -> None:
        now_mono = time.monotonic_ns()
        self.periods.add(now_mono)
        now = self.clock.from_mono(now_mono)
        chunk_queued: int | None = None
        while True:
            try:
                msg, queued = self._inputs.get_nowait()
            except queue.Empty:
                break
            if isinstance(msg, ActionChunk):
                if self.controller.on_chunk(msg, now):
                    chunk_queued = queued
            elif (
                isinstance(msg, RobotCommand) and self.controller.on_command(msg, now) and msg.kind == "reset"
            ):
                self.driver.reset()
        out = self.controller.tick(now, now_mono, self.driver.feedback())
        self.driver.apply(out)
        if chunk_queued is not None and out.kind == "joints":
            self.chunk_to_command_ns = time.monotonic_ns() - chunk_queued
        if self.on_tick is not None:
            self.on_tick(now, out)
