"""Our SLCAN bus against the twin's SLCAN adapter, on a real pseudo-terminal and on a Unix socket: frames
both ways, field by field; the adapter's acks skipped; garbage lines counted and dropped; a vanished
adapter is an error; a host that reconnects to the socket is served again."""

from __future__ import annotations

import time
import uuid

import can
import pytest

from services.robot.drivers.slcan import SlcanBus
from services.robot.twin.slcan import PtyLink, SlcanAdapter, SocketLink

FRAMES = [
    can.Message(arbitration_id=0x001, data=bytes.fromhex("7FFF800012345678"), is_extended_id=False),
    can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False),
    can.Message(arbitration_id=0x1ABCDE12, data=b"\x01\x02\x03", is_extended_id=True),
]  # fmt: skip


@pytest.fixture(params=["pty", "unix"])
def link(request, tmp_path):
    channel = f"slcan-test-{uuid.uuid4().hex}"
    carrier = SocketLink(tmp_path / "can.sock") if request.param == "unix" else PtyLink()
    adapter = SlcanAdapter(can.Bus(interface="virtual", channel=channel), carrier).start()
    far_end = can.Bus(interface="virtual", channel=channel)
    host = SlcanBus(adapter.port)
    deadline = time.monotonic() + 5
    while not adapter.is_open:  # the adapter forwards frames once it has read the host's `O`
        assert time.monotonic() < deadline, "adapter never opened"
        time.sleep(0.01)
    yield adapter, far_end, host
    host.shutdown()
    far_end.shutdown()
    if not adapter._stop.is_set():
        adapter.stop()


def same(a: can.Message, b: can.Message) -> bool:
    return (a.arbitration_id, a.is_extended_id, bytes(a.data), a.dlc) == (
        b.arbitration_id, b.is_extended_id, bytes(b.data), b.dlc
    )  # fmt: skip


def test_frames_cross_both_ways_and_acks_are_skipped(link):
    adapter, far_end, host = link
    for msg in FRAMES:
        host.send(msg)  # the adapter answers each with an ack line
        got = far_end.recv(timeout=2)
        assert got is not None and same(got, msg), (got, msg)
    for msg in FRAMES:
        far_end.send(msg)
    received = [host.recv(timeout=2) for _ in FRAMES]
    assert all(r is not None and same(r, m) for r, m in zip(received, FRAMES)), received
    assert host.recv(timeout=0.1) is None  # nothing but acks left
    assert host.bad_lines == 0


def test_garbage_lines_are_counted_and_the_stream_goes_on(link):
    adapter, far_end, host = link
    garbage = b"t12\rxyz\rt1234zz\r\a"  # short, unknown, bad hex, error bell
    adapter._write(garbage)  # as if the adapter itself sent it
    far_end.send(FRAMES[0])
    got = host.recv(timeout=2)
    assert got is not None and same(got, FRAMES[0])
    assert host.bad_lines == 3


def test_a_vanished_adapter_is_an_error_not_silence(link):
    adapter, far_end, host = link
    adapter.stop()
    with pytest.raises(can.CanOperationError):
        for _ in range(20):
            host.recv(timeout=0.1)
            host.send(FRAMES[0])


@pytest.mark.parametrize("kind", ["pty", "unix"])
def test_a_host_that_reconnects_is_served_again(tmp_path, kind):
    channel = f"slcan-test-{uuid.uuid4().hex}"
    carrier = SocketLink(tmp_path / "s") if kind == "unix" else PtyLink()
    adapter = SlcanAdapter(can.Bus(interface="virtual", channel=channel), carrier).start()
    far_end = can.Bus(interface="virtual", channel=channel)
    try:
        for _ in range(2):
            host = SlcanBus(adapter.port)
            host.send(FRAMES[2])
            got = far_end.recv(timeout=2)
            assert got is not None and same(got, FRAMES[2])
            far_end.send(FRAMES[0])  # and back, once the adapter has read this host's `O`
            back = host.recv(timeout=2)
            assert back is not None and same(back, FRAMES[0])
            host.shutdown()
    finally:
        far_end.shutdown()
        adapter.stop()
    assert not (tmp_path / "s").exists()


def test_unknown_bitrate_and_missing_port_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="bitrate"):
        SlcanBus(str(tmp_path / "x"), bitrate=123)
    with pytest.raises(can.CanInitializationError, match="cannot open"):
        SlcanBus(str(tmp_path / "no-such-port"))
