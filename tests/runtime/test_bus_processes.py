"""Two real processes on loopback zenoh exchange every schema type; bad payloads are counted, not fatal."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh

from schemas import Health
from schemas.base import Message
from tests.fixtures.collector import Collector
from tests.fixtures.messages import examples
from umi3d.runtime import codec, keys
from umi3d.runtime.bus import Bus, BusConfig
from umi3d.runtime.launcher import free_port

RIG = "test"
ECHO = Path(__file__).with_name("echo_peer.py")


@pytest.fixture
def echo():  # type: ignore[no-untyped-def]
    port = free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            str(ECHO),
            "--rig",
            RIG,
            "--node",
            "echo",
            "--health-period-s",
            "0.2",
            "--bus.listen",
            json.dumps([f"tcp/127.0.0.1:{port}"]),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    bus = Bus(BusConfig(connect=[f"tcp/127.0.0.1:{port}"], listen=[]))
    deadline = time.monotonic() + 20
    while keys.alive(RIG, "echo") not in bus.alive(keys.all_alive(RIG)):
        assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
        assert time.monotonic() < deadline, "echo peer never came up"
        time.sleep(0.1)
    probe = bus.publisher(keys.stream(RIG, "src", "probe"), Health)
    while not probe.has_subscribers:  # its subscription to src/* has reached us: nothing we send is lost
        assert time.monotonic() < deadline, "echo peer never subscribed"
        time.sleep(0.05)
    yield bus, proc
    bus.close()
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        proc.wait(10)


def _with_stream(msg: Message, stream: str) -> Message:
    return msg.model_copy(update={"header": msg.header.model_copy(update={"frame_id": stream})})


def test_every_schema_round_trips_between_processes(echo) -> None:  # type: ignore[no-untyped-def]
    bus, proc = echo
    got = Collector()
    bus.subscribe(f"umi3d/{RIG}/echo/*", None, got)
    sent = [_with_stream(m, f"m{i}") for i, m in enumerate(examples(seed=3))]
    for i, msg in enumerate(sent):
        bus.publisher(keys.stream(RIG, "src", f"m{i}"), type(msg), drop=False).put(msg)
    for msg in sent:
        echoed = got.wait_for(lambda m, s=msg: m.header.frame_id == s.header.frame_id)
        assert echoed, f"no echo of {type(msg).__name__}"
        assert echoed[0].same_as(msg), type(msg).__name__
    proc.send_signal(signal.SIGINT)
    assert proc.wait(10) == 0


def test_bad_payloads_are_counted_and_the_peer_stays_up(echo) -> None:  # type: ignore[no-untyped-def]
    bus, proc = echo
    health = Collector()
    bus.subscribe(keys.health(RIG, "echo"), Health, health)
    image = next(m for m in examples() if type(m).__name__ == "Image")
    enc = codec.encode(image)
    raw = bus.session
    octet = "application/octet-stream"
    raw.put(
        keys.stream(RIG, "src", "a"),
        enc.payload[:-3],
        attachment=enc.meta,
        encoding=zenoh.Encoding(f"{octet};umi3d.Image/1"),
    )
    raw.put(
        keys.stream(RIG, "src", "b"),
        enc.payload,
        attachment=enc.meta,
        encoding=zenoh.Encoding(f"{octet};umi3d.Image/9"),
    )
    raw.put(
        keys.stream(RIG, "src", "c"), b"{garbage", encoding=zenoh.Encoding("application/json;umi3d.Imu/1")
    )
    raw.put(keys.stream(RIG, "src", "d"), b"no schema at all")
    raw.put(keys.stream(RIG, "src", "e"), b"{}", encoding=zenoh.Encoding("application/json;acme.Nope/1"))
    expected = {"truncated": 1, "wrong_version": 1, "malformed": 1, "no_schema": 1, "unknown_schema": 1}
    reports = health.wait_for(lambda h: all(h.rejected.get(k, 0) >= v for k, v in expected.items()))
    assert reports, f"health never counted the rejects: {health.items[-1].rejected if health.items else None}"
    assert reports[0].state == "running"
    errors = " ".join(bus.recent_errors) + (reports[0].last_error or "")
    assert "unknown schema acme.Nope/1" in errors or "unknown_schema" in (reports[0].last_error or "")
    # Still serving: a good message after the bad ones comes back.
    got = Collector()
    bus.subscribe(f"umi3d/{RIG}/echo/*", None, got)
    good = _with_stream(image, "after")
    bus.publisher(keys.stream(RIG, "src", "after"), type(good), drop=False).put(good)
    echoed = got.wait_for(lambda m: m.header.frame_id == "after")
    assert echoed and echoed[0].same_as(good)
    assert proc.poll() is None
