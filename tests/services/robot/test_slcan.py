"""Our SLCAN bus against the twin's SLCAN adapter, on a real pseudo-terminal and on a Unix socket: frames
both ways, field by field; the adapter's acks skipped; a burst of commands answered in one write;
garbage lines counted and dropped; a vanished adapter is an error; a host that reconnects to the socket
is served again."""

from __future__ import annotations

import select
import time

import can
import pytest

from services.robot.drivers.slcan import SlcanBus, frame_line
from services.robot.twin.slcan import PtyLink, SlcanDevice, SocketLink

FRAMES = [
    can.Message(arbitration_id=0x001, data=bytes.fromhex("7FFF800012345678"), is_extended_id=False),
    can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False),
    can.Message(arbitration_id=0x1ABCDE12, data=b"\x01\x02\x03", is_extended_id=True),
]  # fmt: skip


def opened(device: SlcanDevice) -> None:
    """Serve the device until it has read the host's `O` (it forwards frames only then)."""
    deadline = time.monotonic() + 5
    while not device.is_open:
        assert time.monotonic() < deadline, "adapter never opened"
        assert device.recv(timeout=0.01) is None


@pytest.fixture(params=["pty", "unix"])
def link(request, tmp_path):
    carrier = SocketLink(tmp_path / "can.sock") if request.param == "unix" else PtyLink()
    device = SlcanDevice(carrier)
    host = SlcanBus(device.port)
    opened(device)
    yield device, host
    host.shutdown()
    if device._is_shutdown is False:
        device.shutdown()


def same(a: can.Message, b: can.Message) -> bool:
    return (a.arbitration_id, a.is_extended_id, bytes(a.data), a.dlc) == (
        b.arbitration_id, b.is_extended_id, bytes(b.data), b.dlc
    )  # fmt: skip


def test_frames_cross_both_ways_and_acks_are_skipped(link):
    device, host = link
    for msg in FRAMES:
        host.send(msg)  # the adapter answers each with an ack line
        got = device.recv(timeout=2)
        assert got is not None and same(got, msg), (got, msg)
    for msg in FRAMES:
        device.send(msg)
    assert device.recv(timeout=0.0) is None  # the device writes its answers when it looks for more
    received = [host.recv(timeout=2) for _ in FRAMES]
    assert all(r is not None and same(r, m) for r, m in zip(received, FRAMES)), received
    assert host.recv(timeout=0.1) is None  # nothing but acks left
    assert host.bad_lines == 0


def test_a_burst_of_commands_is_answered_in_one_write(link):
    """The host sends a control tick's frames in one write; the twin's replies to them are held until it
    has handled the burst and looks for more, then go out in one piece with any acks still held."""
    device, host = link
    host.send_burst(FRAMES)
    got = [device.recv(timeout=2) for _ in FRAMES]
    assert all(g is not None and same(g, m) for g, m in zip(got, FRAMES)), got
    port = host._port
    early = port.read(65536) if select.select([port.fileno()], [], [], 0.05)[0] else b""
    for msg in FRAMES:
        device.send(msg)  # the replies, as the arm makes them
    assert not select.select([port.fileno()], [], [], 0.05)[0]  # held...
    assert device.recv(timeout=0.0) is None  # ...until the device looks for the next command
    assert select.select([port.fileno()], [], [], 2)[0]
    time.sleep(0.05)
    late = port.read(65536)
    acks = early + late[: len(late) - sum(len(frame_line(m)) for m in FRAMES)]
    assert late.endswith(b"".join(frame_line(m) for m in FRAMES)), late  # the replies, in one write
    # (the bare `\r`s answer the host's opening `C`, `S8`, `O`)
    assert sorted(a for a in acks.split(b"\r") if a) == [b"Z", b"z", b"z"], (early, late)


def test_garbage_lines_are_counted_and_the_stream_goes_on(link):
    device, host = link
    garbage = b"t12\rxyz\rt1234zz\r\a"  # short, unknown, bad hex, error bell
    device._write(garbage)  # as if the adapter itself sent it
    device.send(FRAMES[0])
    assert device.recv(timeout=0.0) is None
    got = host.recv(timeout=2)
    assert got is not None and same(got, FRAMES[0])
    assert host.bad_lines == 3


def test_a_vanished_adapter_is_an_error_not_silence(link):
    device, host = link
    device.shutdown()
    with pytest.raises(can.CanOperationError):
        for _ in range(20):
            host.recv(timeout=0.1)
            host.send(FRAMES[0])


@pytest.mark.parametrize("kind", ["pty", "unix"])
def test_a_host_that_reconnects_is_served_again(tmp_path, kind):
    carrier = SocketLink(tmp_path / "s") if kind == "unix" else PtyLink()
    device = SlcanDevice(carrier)
    try:
        for _ in range(2):
            host = SlcanBus(device.port)
            host.send(FRAMES[2])
            got = device.recv(timeout=2)
            assert got is not None and same(got, FRAMES[2])
            assert device.is_open  # it read this host's `O` first
            device.send(FRAMES[0])  # and back
            assert device.recv(timeout=0.0) is None
            back = host.recv(timeout=2)
            assert back is not None and same(back, FRAMES[0])
            host.shutdown()
            if kind == "unix":  # the device sees the host go (end of file) and waits for the next
                deadline = time.monotonic() + 2
                while device.link.fd is not None:
                    assert time.monotonic() < deadline
                    device.recv(timeout=0.05)
    finally:
        device.shutdown()
    assert not (tmp_path / "s").exists()


def test_unknown_bitrate_and_missing_port_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="bitrate"):
        SlcanBus(str(tmp_path / "x"), bitrate=123)
    with pytest.raises(can.CanInitializationError, match="cannot open"):
        SlcanBus(str(tmp_path / "no-such-port"))
