"""The recorder service: every `umi3d/<rig>/<node>/<output>` stream into the episode it belongs to.

    bus thread      sample → decode (counted, bad ones dropped) → inbox (bounded; overflow counted)
    clock input     the sync node's TimeSync → RigClock (host ↔ rig time)
    queryable       umi3d/<rig>/<node>/cmd/episode: EpisodeEvent start|stop|discard|status → reply;
                    each command gets its rig time on receipt (timing.py) before it joins the inbox
    main thread     inbox → Recorder.write / command, in arrival order; Recorder.tick when idle

An episode is the rig-time interval [start, stop); a message belongs to it if its `header.stamp_ns`
falls inside, whenever it arrives (Health and EpisodeEvent, host-stamped, by arrival instead). A start/
stop command carries its rig time in `header.stamp_ns`, or 0 to be stamped on receipt.

Replies and the `events` output are EpisodeEvents whose `note` holds the recorder status as JSON:
`start` when an episode starts, `stop` when one has closed (after its lagging streams caught up).
"""

from __future__ import annotations

import json
import time
from concurrent.futures import Future
from typing import Any

import zenoh

from schemas import EpisodeEvent, Header, TimeSync
from schemas.registry import SchemaError
from services.recorder.config import RecorderConfig
from services.recorder.core import Recorder
from services.recorder.inbox import Inbox
from services.recorder.session import SessionWriter
from services.recorder.timing import EpisodeClock
from umi3d.runtime import keys
from umi3d.runtime.bus import decode_sample
from umi3d.runtime.rigclock import RigClock
from umi3d.runtime.service import Input, Node, Ports, run_service

PORTS = Ports(
    inputs={"streams": Input(None, "*/*"), "clock": Input(TimeSync, "sync/clock", optional=True)},
    outputs={"events": EpisodeEvent},
)
COMMAND = "episode"
REPLY_TIMEOUT_S = 10.0


def command_key(rig: str, node: str = "recorder") -> str:
    return keys.command(rig, node, COMMAND)


def session_name() -> str:
    return time.strftime("%Y-%m-%d_%H-%M-%S")


def run(node: Node[RecorderConfig]) -> None:
    cfg = node.config
    info = {"operator": cfg.operator, "recorder_node": node.id}
    session = SessionWriter(
        cfg.root_dir / (cfg.session or session_name()),
        rig=cfg.load_rig(),
        info=info,
        chunk_bytes=int(cfg.chunk_mib * 2**20),
        flush_period_s=cfg.flush_period_s,
        compression=cfg.compression,
        fsync=cfg.fsync,
    )
    rig_clock = RigClock()
    clock = EpisodeClock(rig_clock, tolerance_s=cfg.command_tolerance_s)
    recorder = Recorder(
        session,
        min_free_bytes=int(cfg.min_free_mib * 2**20),
        exclude=cfg.exclude,
        linger_s=cfg.linger_s,
        wait_for=cfg.wait_for,
        clock=clock,
        hold_s=cfg.hold_ms / 1000,
    )
    inbox = Inbox(cfg.queue_messages, int(cfg.queue_mib * 2**20))
    events = node.output("events", drop=False)
    prefix = f"{keys.PREFIX}/{cfg.rig}/"

    def on_sample(sample: zenoh.Sample) -> None:
        receive_ns = time.time_ns()
        key = str(sample.key_expr)
        stream = key[len(prefix) :]
        if not recorder.wants(stream):
            return
        try:
            msg = decode_sample(sample)
        except SchemaError as e:
            node.health.reject(e.reason, f"{key}: {e}")
            return
        except Exception as e:  # a zenoh oddity must never kill the subscriber
            node.health.reject("malformed", f"{key}: {e!r}")
            return
        node.health.stream(stream).observe(msg.header.seq, msg.header.source)
        nbytes = len(sample.payload) + (len(sample.attachment) if sample.attachment is not None else 0)
        if not inbox.put_nowait((stream, msg, receive_ns), nbytes, stream):
            node.health.reject("queue_full")
            node.health.stream(stream).dropped += 1

    def on_command(event: EpisodeEvent) -> EpisodeEvent:
        # The bound is fixed here, on receipt, not when the write loop gets to it behind queued data.
        bound = clock.bound(event, time.time_ns())
        done: Future[dict[str, Any]] = Future()
        inbox.put_control((event, bound, done))
        return reply(done.result(timeout=REPLY_TIMEOUT_S))

    seqs = {"reply": 0, "event": 0}  # the events stream keeps its own count: its gaps mean losses

    def reply(status: dict[str, Any], kind: str | None = None) -> EpisodeEvent:
        counter = "reply" if kind is None else "event"
        seqs[counter] += 1
        ep = status.get("episode") or {}
        return EpisodeEvent(
            header=Header(stamp_ns=time.time_ns(), seq=seqs[counter], source=node.id),
            kind=kind or ("start" if status["recording"] else "stop"),
            episode_index=ep.get("index", -1),
            session=session.manifest.session,
            tags=ep.get("tags", []),
            note=json.dumps(status),
        )

    node.subscribe("clock", rig_clock.update)
    # Data keys are two chunks below the rig (node/output); commands and liveliness are not matched.
    node.bus.subscribe_raw(f"{prefix}*/*", on_sample)
    node.bus.queryable(command_key(cfg.rig, node.id), EpisodeEvent, on_command)
    if cfg.autostart:
        start = EpisodeEvent(header=Header(stamp_ns=0), kind="start", tags=cfg.autostart_tags)
        inbox.put_control((start, clock.bound(start), None))

    _write_loop(node, recorder, inbox, events, reply)


def _write_loop(
    node: Node[RecorderConfig], recorder: Recorder, inbox: Inbox, events: Any, reply: Any
) -> None:
    current: int | None = None
    reported: set[str] = set()
    while not node.stop.is_set():
        item = inbox.get(timeout=0.05)
        if item is not None and isinstance(item[0], EpisodeEvent):
            event, bound, done = item
            status = recorder.command(event, bound)
            if done is not None:
                done.set_result(status)
            elif status.get("error"):
                node.log.error("autostart: %s", status["error"])
        elif item is not None:
            recorder.write(*item)
        recorder.tick()
        current = _publish_events(recorder, events, reply, current)
        _report(node, recorder, inbox, reported)
    # Stopping: what is already in the inbox was received before the stop; write it, then close every
    # open episode with what it has (streams that had not caught up are marked cut short).
    while (item := inbox.get(timeout=0)) is not None:
        if not isinstance(item[0], EpisodeEvent):
            recorder.write(*item)
    recorder.shutdown("recorder stopped")
    _publish_events(recorder, events, reply, current)


def _publish_events(recorder: Recorder, events: Any, reply: Any, current: int | None) -> int | None:
    """`start` when an episode starts, `stop` when one has closed. Returns the recording episode."""
    ep = recorder.recording_episode
    index = ep.index if ep is not None else None
    if index is not None and index != current:
        events.put(reply(recorder.status(), "start"))
    for summary in recorder.finished:
        status = recorder.status()
        status["episode"] = {
            "index": summary.index,
            "tags": summary.tags,
            "status": summary.status,
            "stop_reason": summary.stop_reason,
            "messages": summary.messages,
            "stream_ends": summary.stream_ends,
        }
        events.put(reply(status, "stop"))
    recorder.finished.clear()
    return index


def _report(node: Node[RecorderConfig], recorder: Recorder, inbox: Inbox, reported: set[str]) -> None:
    h = node.health
    h.set("recording", float(recorder.recording))
    h.set("free_mib", recorder.free_bytes / 2**20)
    h.set("inbox_mib", inbox.nbytes / 2**20)
    h.set("inbox_dropped", float(sum(inbox.dropped.values())))
    h.set("episodes_open", float(len(recorder.open)))
    h.set("episodes_closing", float(sum(ep.closing for ep in recorder.open)))
    # Not drops: messages stamped outside every episode, or in one that had closed (a stream lagging
    # more than linger_s).
    h.set("outside_episode", float(sum(recorder.outside.values())))
    h.set("late_after_close", float(sum(recorder.late.values())))
    ep = recorder.recording_episode
    if ep is not None:
        h.set("episode", float(ep.index))
        h.set("episode_messages", float(ep.writer.tally.total))
    rig = recorder.clock.rig
    h.set("rig_clock_valid", float(rig is not None and rig.valid))
    for problem in (recorder.last_error, recorder.last_warning):
        if problem and problem not in reported:  # each new one once (others' errors stay visible too)
            reported.add(problem)
            h.error(problem)
    h.state = "degraded" if recorder.disk_full else "running"


def main(argv: list[str] | None = None) -> int:
    return run_service("recorder", RecorderConfig, PORTS, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
