"""Pairing frames of a hardware-triggered camera with the trigger edges that exposed them.

The camera's frame counter runs with the STM32's trigger index at a fixed offset. The offset is learned
once, from the first frame's arrival (the trigger whose exposure had just ended); after that a frame's
index is `counter + offset`, checked against the camera's own clock: the time since the last paired
frame must be that many trigger periods. When the two disagree the clock wins, the mismatch is counted
and the offset corrected: the camera skipped a trigger (its counter did not advance) or counted a pulse
that was not ours. Trigger times come from the sync service's events; an event that has not arrived
`event_wait_ns` after its frame (lost, or late on a busy host) is recovered from the trigger grid, which
is exact (the STM32 makes edge k at phase + k periods): a slow sync path never holds an image back. An
event that comes after its frame took the grid's time is checked against it (`grid_mismatch`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

from services.camera.backends.base import Frame

WAIT = "wait"
# The pairer only reads a frame's counter and stamps, so it hands back whatever Frame it was given (the
# service gives it frames already encoded).
F = TypeVar("F", bound=Frame)


@dataclass(frozen=True)
class Paired(Generic[F]):
    frame: F
    trigger_index: int
    trigger_rig_ns: int
    interpolated: bool = False  # the trigger's event never came; its time is from the grid


@dataclass(frozen=True)
class _Last:
    index: int
    device_ns: int | None
    host_ns: int
    counter: int


class TriggerPairer(Generic[F]):
    """Feed triggers and frames in any interleaving; `poll()` returns frames paired, in order."""

    def __init__(
        self,
        frame_time_ns: int,
        period_ns: int = 50_000_000,
        max_latency_ns: int = 40_000_000,
        timeout_ns: int = 500_000_000,
        lock_slack_ns: int = 2_000_000,
        event_wait_ns: int = 2_000_000,
    ) -> None:
        self.frame_time_ns = frame_time_ns  # trigger edge -> end of exposure (delay + exposure)
        self.period_ns, self.max_latency_ns = period_ns, max_latency_ns
        self.timeout_ns, self.lock_slack_ns = timeout_ns, lock_slack_ns
        self.event_wait_ns = event_wait_ns
        self._triggers: dict[int, int] = {}
        self._from_grid: dict[int, int] = {}  # trigger index -> the grid time a frame took (event missing)
        self._frames: deque[F] = deque()
        self._offset: int | None = None
        self._last: _Last | None = None
        self._accounted: int | None = None  # highest trigger index whose fate is decided
        self.counts: dict[str, int] = {}

    # -- input ---------------------------------------------------------------------------------------------

    def add_trigger(self, index: int, rig_ns: int) -> None:
        grid_ns = self._from_grid.pop(index, None)
        if grid_ns is not None and abs(grid_ns - rig_ns) > 1_000:
            self._count("grid_mismatch")  # the grid moved (an STM32 restart): that frame is mis-stamped
        self._triggers[index] = rig_ns
        _keep_newest(self._triggers)

    def add_frame(self, frame: F) -> None:
        self._frames.append(frame)

    @property
    def waiting(self) -> bool:
        """Frames are held for their trigger event (or the lock): poll again soon."""
        return bool(self._frames)

    # -- pairing -------------------------------------------------------------------------------------------

    def poll(self, now_host_ns: int, to_rig: Callable[[int], int | None]) -> list[Paired[F]]:
        out: list[Paired[F]] = []
        while self._frames:
            f = self._frames[0]
            late = now_host_ns - f.host_ns > self.timeout_ns
            k, mismatch = self._index_of(f, to_rig)
            if k == WAIT:
                if not late:
                    break
                self._frames.popleft()
                self._count("frame_before_lock")  # no rig clock or no trigger events yet to lock onto
                continue
            if k is None:
                self._frames.popleft()
                continue
            assert isinstance(k, int)
            stamp = self._trigger_time(k, final=late or now_host_ns - f.host_ns > self.event_wait_ns)
            if stamp is None:
                if not late:
                    break  # its trigger event may still be on its way
                self._frames.popleft()
                self._count("frame_without_trigger")
                continue
            self._frames.popleft()
            if mismatch:
                self._count("counter_mismatch")
            out.append(self._commit(f, k, *stamp))
        self._expire(now_host_ns, to_rig)
        return out

    def _index_of(self, f: F, to_rig: Callable[[int], int | None]) -> tuple[int | str | None, bool]:
        """(trigger index, WAIT or None to drop; whether the counter disagreed). Changes no state except
        for a frame it drops, so a frame that waits can be looked at again."""
        last = self._last
        if last is None or self._offset is None or 0 <= f.frame_counter < last.counter:
            return self._lock(f, to_rig), False  # first frame, or the camera restarted (counter went back)
        timed = f.device_ns is not None and last.device_ns is not None
        dt = f.device_ns - last.device_ns if timed else f.host_ns - last.host_ns  # type: ignore[operator]
        periods = dt / self.period_ns
        tolerance = 0.25 if timed else 0.45  # host arrival times jitter; the camera's clock does not
        by_counter = f.frame_counter + self._offset if f.frame_counter >= 0 else None
        if (
            by_counter is not None
            and by_counter > last.index
            and abs(periods - (by_counter - last.index)) < tolerance
        ):
            return by_counter, False
        n = round(periods)
        if n >= 1 and abs(periods - n) < tolerance:
            return last.index + n, by_counter is not None
        self._count("frame_without_trigger")  # between two trigger slots: not a frame of ours
        return None, False

    def _lock(self, f: F, to_rig: Callable[[int], int | None]) -> int | str | None:
        """The trigger whose exposure ended last before the frame arrived (within max_latency)."""
        arrival = to_rig(f.host_ns)
        if arrival is None or not self._triggers:
            return WAIT
        ref = max(self._triggers)
        t_ref = self._triggers[ref]
        k = ref + (arrival + self.lock_slack_ns - self.frame_time_ns - t_ref) // self.period_ns
        if k > ref:
            return WAIT  # its trigger event has not come yet
        latency = arrival - (t_ref + (k - ref) * self.period_ns + self.frame_time_ns)
        if latency > self.max_latency_ns:
            self._count("frame_without_trigger")
            return None
        return k

    def _trigger_time(self, k: int, final: bool) -> tuple[int, bool] | None:
        if k in self._triggers:
            return self._triggers[k], False
        known = [j for j in self._triggers if abs(j - k) <= 40]  # within 2 s: the grid holds exactly
        if not known or (max(self._triggers) < k and not final):
            return None
        j = min(known, key=lambda j: abs(j - k))
        self._count("trigger_interpolated")
        grid_ns = self._triggers[j] + (k - j) * self.period_ns
        self._from_grid[k] = grid_ns
        _keep_newest(self._from_grid)  # of events that never came
        return grid_ns, True

    def _commit(self, f: F, k: int, rig_ns: int, interpolated: bool) -> Paired[F]:
        if self._last is None or 0 <= f.frame_counter < self._last.counter:
            self._accounted = k - 1  # a new lock: triggers before the camera's first frame are not misses
        if self._accounted is not None and k > self._accounted + 1:
            self._count("trigger_without_frame", k - self._accounted - 1)
        self._accounted = max(k, self._accounted or k)
        if f.frame_counter >= 0:
            self._offset = k - f.frame_counter
        else:
            self._offset = 0
        self._last = _Last(k, f.device_ns, f.host_ns, f.frame_counter)
        return Paired(f, k, rig_ns, interpolated)

    def _expire(self, now_host_ns: int, to_rig: Callable[[int], int | None]) -> None:
        """Triggers long past with no frame waiting for them: the camera missed them."""
        if self._accounted is None or self._frames:
            return
        now_rig = to_rig(now_host_ns)
        if now_rig is None:
            return
        # Generous: a frame that comes after its trigger was written off would be counted twice.
        horizon = now_rig - self.frame_time_ns - self.max_latency_ns - 4 * self.timeout_ns
        stale = [k for k, t in self._triggers.items() if k > self._accounted and t < horizon]
        if stale:
            top = max(stale)
            self._count("trigger_without_frame", top - self._accounted)
            self._accounted = top

    def _count(self, what: str, n: int = 1) -> None:
        self.counts[what] = self.counts.get(what, 0) + n


def _keep_newest(by_index: dict[int, int], limit: int = 400) -> None:
    """Past `limit` triggers (20 s at 20 Hz: far more than any frame waits), forget the older half."""
    if len(by_index) > limit:
        for k in sorted(by_index)[: limit // 2]:
            del by_index[k]
