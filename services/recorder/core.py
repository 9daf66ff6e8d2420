"""The recorder's logic without the bus: episode control, routing by rig time, the disk-space guard.

One thread owns a `Recorder` (the service's writer thread): it feeds it messages in arrival order,
start/stop commands in their place among them (each with its rig-time `Bound`), and calls `tick()` when
idle so that open chunks are flushed on time, lingering episodes time out and the disk is watched.

Routing (see timing.py and episode.py): a rig-stamped message goes to the open episode whose interval
[start_ns, stop_ns) holds its stamp, whatever its arrival order; one stamped before the start or between
episodes is not recorded (counted as outside an episode, or as late if its episode has already closed).
Health and EpisodeEvent messages go, by arrival, to the episode that is recording. A stopped episode
stays open until its streams have caught up or `linger_s` has passed, so while one closes the next can
already record: several episodes may be open at once, for disjoint stamp ranges.

Rig-stamped messages are filed `hold_s` after they arrive (0.1 s in the service), not on arrival: a
start or stop command comes after the messages stamped just past its bound that overtook it on the way
(seen: one IMU sample stamped 2 ms past a stop, written into the episode), and the hold lets the command
decide them. A killed recorder loses what it held, at most `hold_s` more than it would have.

The disk guard stops every open episode cleanly (footer, index, counts) as soon as the free space falls
below `min_free_bytes`, which must leave room for one more chunk and the summaries; if the disk fills
anyway (another process wrote to it), the failing episode is abandoned without a footer and stays
readable up to its last flushed chunk. Either way, what was written is kept, and no new episode starts
until there is room.
"""

from __future__ import annotations

import errno
import fnmatch
import logging
import shutil
import time
from collections import Counter, deque
from collections.abc import Callable
from typing import Any

from schemas import EpisodeEvent
from schemas.base import Message
from services.recorder.episode import CUT_SHORT, TIMEOUT, OpenEpisode
from services.recorder.session import SessionWriter
from services.recorder.timing import Bound, EpisodeClock, by_arrival
from services.recorder.writer import EpisodeSummary

log = logging.getLogger(__name__)


class Recorder:
    """Writes the streams it is given into the open episodes of a session, each message by its stamp."""

    def __init__(
        self,
        session: SessionWriter,
        *,
        min_free_bytes: int = 512 << 20,
        exclude: list[str] | None = None,
        linger_s: float = 30.0,
        wait_for: list[str] | None = None,
        clock: EpisodeClock | None = None,
        monotonic: Callable[[], float] = time.monotonic,
        hold_s: float = 0.0,
    ):
        self.session = session
        self.min_free_bytes = min_free_bytes
        self.exclude = list(exclude or [])
        self.linger_s = linger_s
        self.wait_for = list(wait_for or [])
        self.clock = clock or EpisodeClock()
        self._monotonic = monotonic
        self.hold_s = hold_s
        self._held: deque[tuple[float, str, Message, int]] = deque()  # (arrival, stream, msg, receive_ns)
        self.open: list[OpenEpisode] = []  # oldest first; only the newest can be recording
        self.latest: dict[str, int] = {}  # newest rig stamp received per stream
        self.outside: Counter[str] = Counter()  # not recorded: stamped outside every episode
        self.late: Counter[str] = Counter()  # not recorded: stamped in an episode that had already closed
        self._closed: deque[tuple[int, int]] = deque(maxlen=64)  # intervals of recently closed episodes
        self._last_stop_ns: int | None = None
        self.finished: list[EpisodeSummary] = []  # closed since the owner last looked (for its events)
        self.last: EpisodeSummary | None = None
        self.last_error: str | None = None
        self.last_warning: str | None = None
        self.rejected = 0  # messages the writer refused (e.g. negative stamps)
        self.disk_full = False  # the guard stopped an episode; cleared by the next start
        self.free_bytes = self._free()

    @property
    def recording_episode(self) -> OpenEpisode | None:
        if self.open and not self.open[-1].closing:
            return self.open[-1]
        return None

    @property
    def recording(self) -> bool:
        return self.recording_episode is not None

    # -- control ----------------------------------------------------------------------------------------

    def command(self, event: EpisodeEvent, bound: Bound | None = None) -> dict[str, Any]:
        """Apply a start/stop/discard/status command; `bound` is its rig time (default: stamped now)."""
        if event.kind == "start":
            return self.start(event.tags, event.note, bound or self.clock.bound(event))
        if event.kind == "stop":
            return self.stop(bound or self.clock.bound(event))
        if event.kind == "discard":
            return self.discard(bound or self.clock.bound(event))
        return self.status()

    def start(
        self, tags: list[str] | tuple[str, ...] = (), note: str = "", bound: Bound | None = None
    ) -> dict[str, Any]:
        current = self.recording_episode
        if current is not None:
            return self.status(error=f"already recording episode {current.index}")
        bound = bound or self.clock.now()
        self.free_bytes = self._free()
        if self.free_bytes < self.min_free_bytes:
            self.disk_full = True
            return self.status(
                error=f"not starting: {self.free_bytes >> 20} MiB free, "
                f"the guard needs {self.min_free_bytes >> 20} MiB"
            )
        warning = bound.warning
        if self._last_stop_ns is not None and bound.ns < self._last_stop_ns:
            # Intervals never overlap, so that a message belongs to one episode at most.
            warning = (
                f"start {(self._last_stop_ns - bound.ns) / 1e9:.3f} s before the previous stop: "
                "moved to the previous stop"
            )
            bound = Bound(self._last_stop_ns, bound.clock, warning)
        try:
            writer = self.session.episode(
                tags=list(tags), note=note, start_ns=bound.ns, start_clock=bound.clock
            )
        except OSError as e:
            return self.status(error=f"cannot create the episode file: {e}")
        self.open.append(OpenEpisode(writer, bound, self.wait_for))
        self.disk_full = False
        self._warn(warning)
        log.info(
            "episode %d started at rig %d (%s) in %s",
            writer.summary.index,
            bound.ns,
            bound.clock,
            writer.path,
        )
        return self.status(warning=warning)

    def stop(self, bound: Bound | None = None, reason: str = "stopped") -> dict[str, Any]:
        ep = self.recording_episode
        if ep is None:
            return self.status(error="not recording")
        bound = bound or self.clock.now()
        ep.stop(bound, self.latest, self._monotonic(), reason)
        self._last_stop_ns = ep.stop_ns
        self._warn(bound.warning)
        log.info(
            "episode %d stopped at rig %d (%s); waiting for %s",
            ep.index,
            ep.stop_ns,
            bound.clock,
            ", ".join(ep.pending) or "nothing",
        )
        self.session.update(ep.status())
        self._close_caught_up()
        return self.status(warning=bound.warning)

    def discard(self, bound: Bound | None = None) -> dict[str, Any]:
        """Stop the recording episode (or the newest closing one) and close it now, marked discarded."""
        if not self.open:
            return self.status(error="not recording")
        ep = self.open[-1]
        if not ep.closing:
            ep.stop(bound or self.clock.now(), self.latest, self._monotonic(), "discarded")
            self._last_stop_ns = ep.stop_ns
        self._finish(ep, CUT_SHORT, "discarded")
        return self.status()

    def shutdown(self, reason: str = "recorder stopped") -> None:
        """Close every open episode now; streams that had not caught up are marked cut short."""
        self._release(float("inf"))
        if self.recording_episode is not None:
            self.stop(self.clock.now(), reason)
        for ep in list(self.open):
            self._finish(ep, CUT_SHORT)

    # -- data -------------------------------------------------------------------------------------------

    def wants(self, stream: str) -> bool:
        return not any(fnmatch.fnmatchcase(stream, pattern) for pattern in self.exclude)

    def write(self, stream: str, msg: Message, receive_ns: int) -> None:
        stamp = msg.header.stamp_ns
        if stamp < 0:
            self.rejected += 1
            self.last_error = f"{stream}: negative stamp_ns {stamp}"
            return
        if by_arrival(msg):
            self._file(stream, msg, receive_ns)
        else:
            self._held.append((self._monotonic(), stream, msg, receive_ns))
        self._release(self._monotonic() - self.hold_s)

    def _release(self, arrived_before: float) -> None:
        """File the held messages that arrived before this time, in arrival order."""
        while self._held and self._held[0][0] <= arrived_before:
            _, stream, msg, receive_ns = self._held.popleft()
            self._file(stream, msg, receive_ns)

    def _file(self, stream: str, msg: Message, receive_ns: int) -> None:
        stamp = msg.header.stamp_ns
        arrival = by_arrival(msg)
        if arrival:
            target = self.recording_episode
        else:
            self.latest[stream] = max(stamp, self.latest.get(stream, stamp))
            target = None
            for ep in self.open:
                ep.saw(stream, stamp)
                if target is None and ep.contains(stamp):
                    target = ep
        if target is None:
            late = not arrival and any(a <= stamp < b for a, b in self._closed)
            (self.late if late else self.outside)[stream] += 1
        else:
            try:
                target.writer.write(stream, msg, receive_ns)
            except OSError as e:
                self._disk_error(target, e)
            except ValueError as e:
                self.rejected += 1
                self.last_error = str(e)
        self._close_caught_up()

    def tick(self) -> None:
        """File held messages that are due, flush chunks that are due, close episodes that lingered too
        long, watch the free space."""
        self._release(self._monotonic() - self.hold_s)
        if not self.open:
            return
        for ep in list(self.open):
            try:
                ep.writer.flush_if_due()
            except OSError as e:
                self._disk_error(ep, e)
        now = self._monotonic()
        for ep in list(self.open):
            if ep.closing and ep.stopped_at_s is not None and now - ep.stopped_at_s >= self.linger_s:
                log.warning(
                    "episode %d: %s did not catch up within %.0f s of the stop; closing it without them",
                    ep.index,
                    ", ".join(ep.pending),
                    self.linger_s,
                )
                self._finish(ep, TIMEOUT)
        if not self.open:
            return
        self.free_bytes = self._free()
        if self.free_bytes < self.min_free_bytes:
            self.last_error = (
                f"disk space guard: {self.free_bytes >> 20} MiB free < "
                f"{self.min_free_bytes >> 20} MiB; episode stopped"
            )
            log.warning(self.last_error)
            self.disk_full = True
            self._stop_all("disk_full")

    # -- closing ------------------------------------------------------------------------------------------

    def _close_caught_up(self) -> None:
        for ep in list(self.open):
            if ep.closing and not ep.pending:
                self._finish(ep, CUT_SHORT)

    def _finish(self, ep: OpenEpisode, pending_end: str, reason: str | None = None) -> None:
        self.open.remove(ep)
        self.last = ep.finish(pending_end, reason)
        self._closed.append((ep.start_ns, ep.stop_ns if ep.stop_ns is not None else ep.start_ns))
        self.finished.append(self.last)
        if self.last.status == "truncated":
            self.last_error = f"closing {ep.writer.path.name} failed; it is readable up to its last chunk"
        ends = Counter(self.last.stream_ends.values())
        log.info(
            "episode %d closed (%s): %d messages; streams %s",
            self.last.index,
            self.last.stop_reason,
            self.last.messages,
            dict(ends) or "none",
        )

    def _stop_all(self, reason: str) -> None:
        if self.recording_episode is not None:
            self.stop(self.clock.now(), reason)
        for ep in list(self.open):
            self._finish(ep, CUT_SHORT, reason)

    def _disk_error(self, ep: OpenEpisode, e: OSError) -> None:
        full = e.errno in (errno.ENOSPC, errno.EDQUOT)
        self.disk_full = self.disk_full or full
        reason = "disk_full" if full else f"write error: {e.strerror}"
        kind = "disk full" if full else "write error"
        self.last_error = f"{kind}: {ep.writer.path.name}: {e}; kept up to its last flushed chunk"
        log.error(self.last_error)
        if ep in self.open:
            self.open.remove(ep)
        if ep.stop_ns is None:  # what was written must not become part of the next episode
            self._last_stop_ns = max([ep.start_ns, *self.latest.values()]) + 1
        self._closed.append((ep.start_ns, ep.stop_ns if ep.stop_ns is not None else self._last_stop_ns or 0))
        self.last = ep.abort(reason)
        self.finished.append(self.last)
        if full:  # the other open episodes cannot be written either: close them while they still can
            self._stop_all(reason)

    def _warn(self, warning: str | None) -> None:
        if warning:
            self.last_warning = warning
            log.warning(warning)

    def _free(self) -> int:
        return shutil.disk_usage(self.session.dir).free

    # -- reporting --------------------------------------------------------------------------------------

    def status(self, error: str | None = None, warning: str | None = None) -> dict[str, Any]:
        shown = self.open[-1] if self.open else None
        summary = shown.status() if shown is not None else self.last
        now = self._monotonic()
        out: dict[str, Any] = {
            "recording": self.recording,
            "session": str(self.session.dir),
            "free_mib": round(self.free_bytes / 2**20, 1),
            "error": error,
            "warning": warning,
            "last_error": self.last_error,
            "closing": [
                {
                    "index": ep.index,
                    "stop_ns": ep.stop_ns,
                    "pending": ep.pending,
                    "waiting_s": round(now - (ep.stopped_at_s or now), 1),
                }
                for ep in self.open
                if ep.closing
            ],
            "outside_episode": sum(self.outside.values()),
            "late": sum(self.late.values()),
        }
        if summary is not None:
            out["episode"] = {
                "index": summary.index,
                "file": str(self.session.dir / summary.file),
                "tags": summary.tags,
                "status": summary.status,
                "stop_reason": summary.stop_reason,
                "start_ns": summary.start_ns,
                "stop_ns": summary.stop_ns,
                "start_clock": summary.start_clock,
                "stop_clock": summary.stop_clock,
                "messages": summary.messages,
                "duration_s": summary.duration_s,
                "streams": {k: {"count": v.count, "gaps": v.gaps} for k, v in summary.streams.items()},
                "stream_ends": summary.stream_ends,
                "pending": shown.pending if shown is not None and shown.closing else [],
            }
        return out
