"""The camera twin: a hardware-triggered camera on the simulated rig.

Its trigger line is the STM32 twin's: both take the edge times from the run's `RigClockModel`
(`RUN_DIR/rig_clock.json`). For trigger k it exposes over [t_k + delay, t_k + delay + exposure] on the rig
clock and delivers the frame `readout` after the exposure ends, at the host time the model gives. Its
frame counter counts exposures, its device clock runs 20 ppm fast from its own epoch, like a real
camera's.

Every frame shows its own exposure: the image source renders exactly that window (the world is known in
advance, so a render may start before the trigger fires and finish by the frame's delivery time). A
source slower than the trigger rate makes a camera slower than its trigger, and such a camera skips the
triggers that come while it is busy: after taking a trigger it takes the next one only a typical render
time later (divided by the source's `workers`, the renders it runs at once; or 1/max_fps, if that is
longer), like a real camera at its maximum frame rate. A skipped ("busy") trigger gets no frame and does
not advance the counter, so the service reports it as a trigger without a frame and pairs the later
frames by the device clock. A render that runs slow on a loaded host delivers its frame late (counted
in `late`) rather than skipping a trigger it had taken.

Faults, by the position n of a trigger since the twin started (0, 1, 2, ...):

    miss_triggers  the camera ignores trigger n: no exposure, the counter does not advance
    lose_frames    frame n is exposed but lost on the cable: the counter advances, no frame arrives

Each trigger's fate goes to `truth_path` as JSON lines (trigger_index, frame_counter, status: ok, missed,
lost or busy, exposure_start_ns, exposure_end_ns).
"""

from __future__ import annotations

import itertools
import json
import queue
import threading
import time
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from services.camera.backends.base import Frame
from umi3d.sim.clock import RigClockModel

DEVICE_EPOCH_NS = 7_000_000_000  # the camera clock's reading at the world's t = 0 (any value works)
DEVICE_DRIFT = 20e-6
# A render is started this long before its frame is due: a typical recent render (the median: one slow
# render on a loaded host makes a late frame, not a run of skipped triggers), with margin. The first
# frame gets twice that: the service locks its pairing onto the first frame's arrival time.
LEAD_FACTOR, LEAD_SLACK_NS, FIRST_LEAD_FACTOR = 1.3, 5_000_000, 2.0
BUSY_FACTOR = 1.1  # the camera is busy for this many typical renders after taking a trigger
RENDER_HISTORY = 8
START_SLACK_NS = 20_000_000
LATE_NS = 5_000_000  # a frame delivered this much after its due time counts as late


class ImageSource(Protocol):
    """What the camera twin shows: `PatternSource` (a test card) or `WorldSource` (the simulated world)."""

    workers: int  # renders it runs at once (render is called from that many threads)

    @property
    def last_render_ns(self) -> int | None:
        """The time this thread's last render took without its waits (for the arm's pose, say): the
        camera's busy time. None: the camera times the call itself."""
        ...

    def render(self, trigger_index: int, start_ns: int, exposure_ns: int, encoding: str) -> np.ndarray | None:
        """What the sensor reads out (in `encoding`) for the exposure [start_ns, start_ns + exposure_ns];
        None once the source is closed."""
        ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class _Exposure:
    """One trigger's fate, decided ahead by the scheduler and acted on at `due_host_ns`."""

    trigger_index: int
    frame_counter: int
    status: str
    start_ns: int
    end_ns: int
    due_host_ns: int
    pixels: Future[np.ndarray | None] | None = None  # rendering, or rendered


class TwinCamera:
    """The simulated hardware-triggered camera (see the module docstring)."""

    triggered = True

    def __init__(
        self,
        model: RigClockModel,
        source: ImageSource,
        pixel_format: str = "bayer_rggb8",
        exposure_ns: int = 5_000_000,
        delay_ns: int = 20_000,
        readout_ns: int = 8_000_000,
        miss_triggers: set[int] | None = None,
        lose_frames: set[int] | None = None,
        truth_path: Path | None = None,
        max_fps: float | None = None,
    ) -> None:
        self.model, self.source, self.pixel_format = model, source, pixel_format
        self.exposure_ns, self.delay_ns, self.readout_ns = exposure_ns, delay_ns, readout_ns
        self.miss_triggers, self.lose_frames = miss_triggers or set(), lose_frames or set()
        self.truth_path = truth_path
        self.min_interval_ns = round(1e9 / max_fps) if max_fps else 0
        self._frames: queue.Queue[Frame] = queue.Queue(maxsize=64)  # 3 s: like a driver's buffer pool
        # Unbounded: the scheduler runs ahead of delivery only by the render lead (it renders a frame no
        # earlier than that before the frame is due), so this holds a few entries at most.
        self._decided: queue.Queue[_Exposure] = queue.Queue()
        self._render_ns: deque[int] = deque(maxlen=RENDER_HISTORY)
        self.workers = source.workers
        self._renders = ThreadPoolExecutor(self.workers, thread_name_prefix="camera-twin-render")
        self._free_workers = threading.Semaphore(self.workers)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.overflows = self.busy = self.late = 0

    def open(self) -> None:
        m = self.model
        k0 = m.first_trigger_at_or_after(max(m.rig_from_host(time.time_ns()), m.boot_ns) + 1_000_000)
        self._timed_render(k0, *self.truth(k0))  # warm-up: how long a frame takes to render
        for target, name in ((self._schedule, "camera-twin-schedule"), (self._deliver, "camera-twin")):
            thread = threading.Thread(target=target, name=name, daemon=True)
            thread.start()
            self._threads.append(thread)

    def read(self, timeout_s: float) -> Frame | None:
        try:
            return self._frames.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def close(self) -> None:
        self._stop.set()
        self.source.close()
        for thread in self._threads:
            thread.join(timeout=5)
        self._threads = []
        self._renders.shutdown(wait=False, cancel_futures=True)

    def truth(self, trigger_index: int) -> tuple[int, int]:
        """True exposure [start, end] (rig ns) for trigger k."""
        start = self.model.trigger_ns(trigger_index) + self.delay_ns
        return start, start + self.exposure_ns

    # -- the camera's two halves: deciding and rendering ahead, delivering on time ------------------------

    def _schedule(self) -> None:
        """Decide each trigger's fate in order and render the frames of those taken."""
        m = self.model
        # Streaming starts with the first trigger whose frame can be ready in time.
        ready = m.rig_from_host(time.time_ns() + self._lead_ns(first=True) + START_SLACK_NS)
        k0 = m.first_trigger_at_or_after(max(ready - self.delay_ns - self.exposure_ns, m.boot_ns))
        counter, last_taken, delivering = -1, None, False
        for n in itertools.count():
            k = k0 + n
            start, end = self.truth(k)
            due = self.model.host_from_rig(end) + self.readout_ns
            status = "missed" if n in self.miss_triggers else "lost" if n in self.lose_frames else "ok"
            lead = self._lead_ns(first=not delivering)
            # Busy: the camera takes a trigger only when it can finish its frame, which takes as long as
            # a typical render, `workers` renders side by side (or 1/max_fps). A render that happens to
            # run slow on a loaded host makes a late frame, not a skipped trigger.
            typical_interval = BUSY_FACTOR * self._typical_render_ns() / self.workers
            interval = max(self.min_interval_ns, round(typical_interval))
            if status == "ok" and last_taken is not None and self.model.trigger_ns(k) - last_taken < interval:
                status = "busy"
            if status in ("ok", "lost"):
                counter += 1
                last_taken = self.model.trigger_ns(k)
            pixels = None
            if status == "ok":
                delivering = True
                if self._stop.wait(max(0.0, (due - lead - time.time_ns()) / 1e9)):
                    return
                while not self._free_workers.acquire(timeout=0.1):  # all renderers busy: wait for one
                    if self._stop.is_set():
                        return
                pixels = self._renders.submit(self._timed_render, k, start, end)
                pixels.add_done_callback(lambda _: self._free_workers.release())
            self._decided.put(_Exposure(k, counter, status, start, end, due, pixels))

    def _deliver(self) -> None:
        """At each trigger's due time: its truth line, and its frame if it has one."""
        m = self.model
        truth = self.truth_path.open("a") if self.truth_path else None
        try:
            while not self._stop.is_set():
                try:
                    e = self._decided.get(timeout=0.1)
                except queue.Empty:
                    continue
                if self._stop.wait(max(0.0, (e.due_host_ns - time.time_ns()) / 1e9)):
                    return
                # A render slower than its lead makes the frame late (counted below).
                pixels = None if e.pixels is None else e.pixels.result()
                if e.pixels is not None and pixels is None:
                    return  # the source was closed
                if truth is not None:
                    line = {
                        "trigger_index": e.trigger_index,
                        "frame_counter": e.frame_counter,
                        "status": e.status,
                        "exposure_start_ns": e.start_ns,
                        "exposure_end_ns": e.end_ns,
                    }
                    truth.write(json.dumps(line) + "\n")
                    truth.flush()
                self.busy += e.status == "busy"
                if pixels is None:
                    continue
                now = time.time_ns()
                self.late += now - e.due_host_ns > LATE_NS
                device_ns = DEVICE_EPOCH_NS + round((e.start_ns - m.rig_t0_ns) * (1 + DEVICE_DRIFT))
                frame = Frame(pixels, self.pixel_format, e.frame_counter, device_ns, now, self.exposure_ns)
                try:
                    self._frames.put_nowait(frame)
                except queue.Full:
                    self.overflows += 1  # the service stalled: a real camera drops frames the same way
        finally:
            if truth is not None:
                truth.close()

    def _timed_render(self, k: int, start_ns: int, end_ns: int) -> np.ndarray | None:
        began = time.perf_counter_ns()
        pixels = self.source.render(k, start_ns, end_ns - start_ns, self.pixel_format)
        # A source that waits for its scene (the arm's pose) reports its own render time: the wait is
        # latency, not time the camera is busy.
        spent = self.source.last_render_ns
        self._render_ns.append(spent if spent is not None else time.perf_counter_ns() - began)
        return pixels

    def _typical_render_ns(self) -> float:
        renders = tuple(self._render_ns)  # appended to by the render threads
        return float(np.median(renders)) if renders else 0.0

    def _lead_ns(self, first: bool) -> int:
        typical = self._typical_render_ns()
        return round(typical * (FIRST_LEAD_FACTOR if first else LEAD_FACTOR)) + LEAD_SLACK_NS
