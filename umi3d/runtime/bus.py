"""Typed publish/subscribe on eclipse-zenoh, loopback-only by default.

    bus = Bus(BusConfig(connect=["tcp/127.0.0.1:7447"]), tracker)
    pub = bus.publisher("umi3d/wrist/lidar/imu", Imu)
    pub.put(Imu(...))
    bus.subscribe("umi3d/wrist/lidar/imu", Imu, on_imu)        # decoded messages; bad ones counted

The schema id travels in the zenoh encoding (`application/json;umi3d.Imu/1`); array messages put their
JSON header in the attachment and the raw arrays in the payload (see `codec`).
"""

from __future__ import annotations

import collections
import contextlib
import ipaddress
import json
import logging
import queue
import re
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any, Generic, Literal, TypeVar

import zenoh
from pydantic import BaseModel, ConfigDict, Field, model_validator

from schemas.base import Message
from schemas.registry import SchemaError
from umi3d.runtime import codec
from umi3d.runtime.health import HealthTracker

log = logging.getLogger(__name__)
M = TypeVar("M", bound=Message)
REQUEST_RETRY_S = 0.02  # between queries that found no queryable (see Bus.request)
_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|unixsock-stream)/(.+?)(?::(\d+))?$")


class BusConfig(BaseModel):
    """How a process joins the bus. Defaults never leave loopback and never use multicast."""

    model_config = ConfigDict(extra="forbid")

    mode: Literal["peer", "client", "router"] = "peer"
    connect: list[str] = Field(default_factory=list, description="e.g. the router: tcp/127.0.0.1:7447")
    listen: list[str] = Field(
        default_factory=lambda: ["tcp/127.0.0.1:0"], description="where this process accepts links"
    )
    shared_memory: bool = Field(True, description="zero-copy for large messages between local processes")
    allow_remote: bool = Field(
        False, description="permit non-loopback endpoints (multi-host rigs through a router)"
    )

    @model_validator(mode="after")
    def _loopback_only(self) -> BusConfig:
        if not self.allow_remote:
            for endpoint in self.connect + self.listen:
                if not is_loopback_endpoint(endpoint):
                    raise ValueError(
                        f"endpoint {endpoint!r} is not loopback; set bus.allow_remote=true for a "
                        "multi-host rig"
                    )
        return self


def is_loopback_endpoint(endpoint: str) -> bool:
    m = _ENDPOINT.match(endpoint.split("#")[0])
    if not m:
        return False
    if m.group(1) == "unixsock-stream":
        return True
    host = m.group(2).strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def zenoh_config(cfg: BusConfig) -> zenoh.Config:
    zc = zenoh.Config()
    zc.insert_json5("mode", json.dumps(cfg.mode))
    # Never scout by multicast: zenoh's default sends to 224.0.0.224 and listens on every interface.
    zc.insert_json5("scouting/multicast/enabled", "false")
    zc.insert_json5("scouting/gossip/enabled", "true")
    zc.insert_json5("listen/endpoints", json.dumps(cfg.listen))
    zc.insert_json5("connect/endpoints", json.dumps(cfg.connect))
    zc.insert_json5("transport/shared_memory/enabled", json.dumps(cfg.shared_memory))
    zc.insert_json5("timestamping/enabled", "true")  # every put carries its time (published_ns)
    return zc


def schema_of(sample: zenoh.Sample) -> str:
    _, sep, schema_id = str(sample.encoding).partition(";")
    if not sep:
        raise SchemaError("no_schema", f"sample on {sample.key_expr} carries no schema id")
    return schema_id


def decode_sample(sample: zenoh.Sample, expected: type[M] | None = None) -> M:
    schema_id = schema_of(sample)
    attachment = sample.attachment
    if attachment is None:
        return codec.decode(schema_id, sample.payload.to_bytes(), None, expected)  # type: ignore[return-value]
    return codec.decode(  # type: ignore[return-value]
        schema_id, attachment.to_bytes(), sample.payload.to_bytes(), expected
    )


def published_ns(sample: zenoh.Sample) -> int | None:
    """When the sender put this sample, on its host clock (ns since the Unix epoch): our sessions stamp
    every put (`timestamping/enabled`), so a receiver can tell the sender's latency from the transport's."""
    ts = sample.timestamp
    return None if ts is None else int(ts.get_time_as_ntp64().as_nanos())


def _encoding(schema: type[Message]) -> zenoh.Encoding:
    kind = "application/octet-stream" if schema.ARRAYS else "application/json"
    return zenoh.Encoding(f"{kind};{schema.schema_id()}")


class Publisher(Generic[M]):
    """Publishes one schema on one key. Sensors use DROP so a slow consumer never throttles them."""

    def __init__(self, bus: Bus, key: str, schema: type[M], name: str, drop: bool, express: bool):
        self.key, self.schema = key, schema
        self._counter = bus.tracker.stream(name) if bus.tracker else None
        self._pub = bus.session.declare_publisher(
            key,
            encoding=_encoding(schema),
            congestion_control=zenoh.CongestionControl.DROP if drop else zenoh.CongestionControl.BLOCK,
            express=express,
        )

    def put(self, msg: M) -> None:
        if type(msg) is not self.schema:
            raise TypeError(f"{self.key} publishes {self.schema.__name__}, got {type(msg).__name__}")
        enc = codec.encode(msg)
        if enc.payload is None:
            self._pub.put(enc.meta)
        else:
            self._pub.put(enc.payload, attachment=enc.meta)
        if self._counter is not None:
            self._counter.observe()

    @property
    def has_subscribers(self) -> bool:
        return bool(self._pub.matching_status.matching)  # type: ignore[attr-defined]  # stub says bool


class Latest(Generic[M]):
    """Keeps only the newest message of a stream: for consumers that must never queue (viewer, policy)."""

    def __init__(self) -> None:
        self._value: M | None = None
        self._lock = threading.Lock()
        self._fresh = threading.Condition(self._lock)

    def put(self, msg: M) -> None:
        with self._fresh:
            self._value = msg
            self._fresh.notify_all()

    def get(self) -> M | None:
        with self._lock:
            return self._value

    def wait(self, timeout: float | None = None) -> M | None:
        with self._fresh:
            self._fresh.wait(timeout)
            return self._value


class Inbox:
    """One bounded queue fed by several subscriptions, read in arrival order by the service loop.

    When full, new messages are dropped and counted (never unbounded memory, never a blocked sensor).
    """

    def __init__(self, maxsize: int, tracker: HealthTracker | None = None) -> None:
        self._q: queue.Queue[tuple[str, Message]] = queue.Queue(maxsize)
        self._tracker = tracker
        if tracker is not None:
            tracker.watch_queue("inbox", self._q.qsize)

    def feeder(self, port: str) -> Callable[[Message], None]:
        def put(msg: Message) -> None:
            try:
                self._q.put_nowait((port, msg))
            except queue.Full:
                if self._tracker is not None:
                    self._tracker.reject("queue_full")
                    self._tracker.stream(port).dropped += 1

        return put

    def get(self, timeout: float | None = None) -> tuple[str, Message] | None:
        try:
            return self._q.get(timeout=timeout)
        except queue.Empty:
            return None

    def drain(self, stop: threading.Event, poll_s: float = 0.1) -> Iterator[tuple[str, Message]]:
        while not stop.is_set():
            item = self.get(poll_s)
            if item is not None:
                yield item

    def qsize(self) -> int:
        return self._q.qsize()


class Bus:
    """One zenoh session with typed helpers. Counts every received, rejected and failed message."""

    def __init__(self, config: BusConfig | None = None, tracker: HealthTracker | None = None):
        self.config = config or BusConfig()
        self.tracker = tracker
        self.session = zenoh.open(zenoh_config(self.config))
        self._declared: list[Any] = []
        self._recent_errors: collections.deque[str] = collections.deque(maxlen=20)

    # -- publish / subscribe ------------------------------------------------------------------------------

    def publisher(
        self, key: str, schema: type[M], *, name: str | None = None, drop: bool = True, express: bool = False
    ) -> Publisher[M]:
        return Publisher(self, key, schema, name or key.rsplit("/", 1)[-1], drop, express)

    def subscribe(
        self,
        key: str,
        schema: type[M] | None,
        handler: Callable[[M], None],
        *,
        name: str | None = None,
    ) -> zenoh.Subscriber:
        """Call `handler(msg)` (in zenoh's thread) for each valid message; count and drop the rest.

        `schema=None` accepts any registered schema (the recorder, the viewer).
        """
        stream_name = name or key.rsplit("/", 1)[-1]

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                msg = decode_sample(sample, schema)
            except SchemaError as e:
                self._fail(e.reason, str(e))
                return
            except Exception as e:  # a zenoh-level oddity must never kill the subscriber
                self._fail("malformed", f"{sample.key_expr}: {e!r}")
                return
            if self.tracker is not None:
                self.tracker.stream(stream_name).observe(msg.header.seq, str(sample.key_expr))
            try:
                handler(msg)
            except Exception as e:
                log.exception("handler for %s failed", key)
                self._fail("handler_error", f"{key}: {e!r}")

        sub = self.session.declare_subscriber(key, on_sample)
        self._declared.append(sub)
        return sub

    def subscribe_raw(self, key: str, handler: Callable[[zenoh.Sample], None]) -> zenoh.Subscriber:
        """Undecoded samples (the recorder keeps the bytes as they came)."""
        sub = self.session.declare_subscriber(key, handler)
        self._declared.append(sub)
        return sub

    def latest(self, key: str, schema: type[M], *, name: str | None = None) -> Latest[M]:
        holder: Latest[M] = Latest()
        self.subscribe(key, schema, holder.put, name=name)
        return holder

    # -- request / reply ----------------------------------------------------------------------------------

    def queryable(
        self, key: str, schema: type[M], handler: Callable[[M], Message], *, name: str | None = None
    ) -> zenoh.Queryable:
        """Serve `key`: the request payload is a `schema` message, the reply is whatever handler returns.

        A malformed request gets an error reply with the reason, and the queryable stays up.
        """

        def on_query(query: zenoh.Query) -> None:
            try:
                request = _decode_query(query, schema)
            except SchemaError as e:
                self._fail(e.reason, str(e))
                query.reply_err(f"{e.reason}: {e}")
                return
            try:
                reply = handler(request)
            except Exception as e:
                log.exception("queryable %s failed", key)
                self._fail("handler_error", f"{key}: {e!r}")
                query.reply_err(f"handler_error: {e}")
                return
            enc = codec.encode(reply)
            if enc.payload is None:
                query.reply(query.key_expr, enc.meta, encoding=_encoding(type(reply)))
            else:
                query.reply(query.key_expr, enc.payload, encoding=_encoding(type(reply)), attachment=enc.meta)

        q = self.session.declare_queryable(key, on_query)
        self._declared.append(q)
        return q

    def request(self, key: str, msg: Message, reply_schema: type[M], timeout_s: float = 2.0) -> M:
        """Send one request and return the first reply; raises TimeoutError or RuntimeError.

        A session that has just opened may not know the queryable yet (its declaration comes through
        the router after the link is up), and zenoh then ends the query at once with no reply. Such a
        query reached no queryable, so it is sent again until `timeout_s`: nothing is asked twice.
        """
        enc = codec.encode(msg)
        kwargs: dict[str, Any] = {"encoding": _encoding(type(msg))}
        if enc.payload is None:
            kwargs["payload"] = enc.meta
        else:
            kwargs["payload"], kwargs["attachment"] = enc.payload, enc.meta
        deadline = time.monotonic() + timeout_s
        while True:
            for reply in self.session.get(key, timeout=max(deadline - time.monotonic(), 0.001), **kwargs):
                if reply.ok is not None:
                    return decode_sample(reply.ok, reply_schema)
                raise RuntimeError(f"{key}: {reply.err.payload.to_string()}")
            if time.monotonic() + REQUEST_RETRY_S >= deadline:
                raise TimeoutError(f"no reply from {key} within {timeout_s} s")
            time.sleep(REQUEST_RETRY_S)

    # -- liveliness ---------------------------------------------------------------------------------------

    def declare_alive(self, key: str) -> Any:
        token = self.session.liveliness().declare_token(key)
        self._declared.append(token)
        return token

    def alive(self, pattern: str, timeout_s: float = 1.0) -> set[str]:
        """Key names of the liveliness tokens matching `pattern` that exist now."""
        return {str(r.ok.key_expr) for r in self.session.liveliness().get(pattern, timeout=timeout_s) if r.ok}

    def on_alive(self, pattern: str, handler: Callable[[str, bool], None]) -> Any:
        """`handler(key, alive)` when a token appears (True) or goes (False), including existing ones."""

        def on_sample(sample: zenoh.Sample) -> None:
            handler(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

        sub = self.session.liveliness().declare_subscriber(pattern, on_sample, history=True)
        self._declared.append(sub)
        return sub

    # -- lifecycle ----------------------------------------------------------------------------------------

    def _fail(self, reason: str, text: str) -> None:
        self._recent_errors.append(text)
        if self.tracker is not None:
            self.tracker.reject(reason, text)
        else:
            log.warning("dropped message (%s): %s", reason, text)

    @property
    def recent_errors(self) -> list[str]:
        return list(self._recent_errors)

    def close(self) -> None:
        for item in reversed(self._declared):
            with contextlib.suppress(Exception):  # already gone with the session
                item.undeclare()
        self._declared.clear()
        self.session.close()

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _decode_query(query: zenoh.Query, schema: type[M]) -> M:
    payload = query.payload
    if payload is None:
        raise SchemaError("malformed", f"query on {query.key_expr} has no payload")
    encoding = query.encoding
    _, sep, schema_id = str(encoding).partition(";") if encoding is not None else ("", "", "")
    if not sep:
        raise SchemaError("no_schema", f"query on {query.key_expr} carries no schema id")
    attachment = query.attachment
    if attachment is None:
        return codec.decode(schema_id, payload.to_bytes(), None, schema)  # type: ignore[return-value]
    return codec.decode(schema_id, attachment.to_bytes(), payload.to_bytes(), schema)  # type: ignore[return-value]
