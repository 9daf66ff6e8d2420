"""A python-can bus on an SLCAN (Lawicel ASCII) serial adapter that reads what the port holds at once.

python-can's own `slcan` interface reads one byte per system call: at 200 Hz with seven Damiao motors
(1 400 commands and 1 400 replies a second, ~25 bytes each, plus the adapter's acks) that is ~70 000
calls a second and a fifth of a core in the robot process. This one waits on the port with `select`,
reads everything waiting, and parses whole lines. Same protocol, same adapters (CANable, the twin's
pseudo-terminal); frames only (`t`/`T`, `r`/`R`), no timestamps. A channel `unix:PATH` speaks the same
lines over a Unix stream socket (the twin's adapter in another process, without a pseudo-terminal's
kernel-worker hop).
"""

from __future__ import annotations

import collections
import contextlib
import select
import socket
import time

import can
import serial

# Lawicel bitrate commands.
BITRATES = {10_000: "S0", 20_000: "S1", 50_000: "S2", 100_000: "S3", 125_000: "S4", 250_000: "S5",
            500_000: "S6", 750_000: "S7", 1_000_000: "S8"}  # fmt: skip
_ACKS = (b"", b"z", b"Z")


class SlcanBus(can.BusABC):
    def __init__(self, channel: str, bitrate: int = 1_000_000, settle_s: float = 0.0, **kwargs: object):
        if bitrate not in BITRATES:
            raise ValueError(f"slcan: bitrate {bitrate} is not one of {sorted(BITRATES)}")
        try:
            if channel.startswith("unix:"):
                self._port: serial.Serial | _UnixPort = _UnixPort(channel.removeprefix("unix:"))
            else:
                self._port = serial.serial_for_url(channel, baudrate=115_200, timeout=0, write_timeout=0.05)
        except (serial.SerialException, OSError) as e:
            raise can.CanInitializationError(f"slcan: cannot open {channel}: {e}") from e
        self.channel_info = f"slcan {channel}"
        self.bad_lines = 0  # lines that are neither a frame nor an ack: counted, dropped
        self._buffer = b""
        self._frames: collections.deque[can.Message] = collections.deque()
        self._write(b"C\r" + BITRATES[bitrate].encode() + b"\rO\r")
        if settle_s:
            time.sleep(settle_s)
        super().__init__(channel=channel, **kwargs)  # type: ignore[arg-type]

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._write(frame_line(msg))

    def send_burst(self, msgs: list[can.Message]) -> None:
        """Several frames in one write: one system call, and the adapter wakes once for all of them."""
        self._write(b"".join(frame_line(m) for m in msgs))

    def _write(self, line: bytes) -> None:
        try:
            self._port.write(line)
        except (serial.SerialException, OSError) as e:  # a full adapter or an unplugged one
            raise can.CanOperationError(f"slcan: write failed: {e}") from e

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._frames:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                ready, _, _ = select.select([self._port.fileno()], [], [], wait)
                chunk = self._port.read(self._port.in_waiting or 1) if ready else b""
            except (serial.SerialException, OSError, ValueError) as e:
                raise can.CanOperationError(f"slcan: read failed: {e}") from e
            if ready and not chunk:  # readable but empty: the other end is gone
                raise can.CanOperationError("slcan: port closed")
            self._parse(chunk)
            if not self._frames and deadline is not None and time.monotonic() >= deadline:
                return None, False
        return self._frames.popleft(), False

    def _parse(self, chunk: bytes) -> None:
        self._buffer += chunk
        *lines, self._buffer = self._buffer.replace(b"\a", b"\r").split(b"\r")
        now = time.time()
        for line in lines:
            if line in _ACKS:
                continue
            try:
                self._frames.append(_frame(line, now))
            except (ValueError, IndexError):
                self.bad_lines += 1

    def shutdown(self) -> None:
        super().shutdown()
        with contextlib.suppress(serial.SerialException, OSError):  # already gone
            self._port.write(b"C\r")
        self._port.close()


class _UnixPort:
    """The calls SlcanBus makes on a pyserial port, on a Unix stream socket."""

    in_waiting = 65_536  # read whatever the socket holds

    def __init__(self, path: str, wait_s: float = 10.0):
        deadline = time.monotonic() + wait_s  # the twin may still be creating its socket
        while True:
            self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                self._sock.connect(path)
                break
            except (FileNotFoundError, ConnectionRefusedError):
                self._sock.close()
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        self._sock.settimeout(0.05)  # like the serial write timeout; reads follow a select

    def fileno(self) -> int:
        return self._sock.fileno()

    def read(self, n: int) -> bytes:
        return self._sock.recv(n)

    def write(self, data: bytes) -> None:
        self._sock.sendall(data)

    def close(self) -> None:
        self._sock.close()


def frame_line(msg: can.Message) -> bytes:
    """One frame as the SLCAN line that carries it (either way: host to adapter, adapter to host)."""
    if msg.is_extended_id:
        head = f"{'R' if msg.is_remote_frame else 'T'}{msg.arbitration_id:08X}{msg.dlc}"
    else:
        head = f"{'r' if msg.is_remote_frame else 't'}{msg.arbitration_id:03X}{msg.dlc}"
    data = "" if msg.is_remote_frame else bytes(msg.data).hex().upper()
    return (head + data + "\r").encode()


def _frame(line: bytes, stamp: float) -> can.Message:
    kind = chr(line[0])
    if kind not in "tTrR":
        raise ValueError(f"not a frame: {line!r}")
    n = 3 if kind in "tr" else 8
    can_id, dlc = int(line[1 : 1 + n], 16), int(line[1 + n : 2 + n])
    remote = kind in "rR"
    data = b"" if remote else bytes.fromhex(line[2 + n : 2 + n + 2 * dlc].decode())
    if dlc > 8 or (not remote and len(data) != dlc):
        raise ValueError(f"bad length: {line!r}")
    return can.Message(
        timestamp=stamp, arbitration_id=can_id, is_extended_id=n == 8, is_remote_frame=remote, dlc=dlc,
        data=data,
    )  # fmt: skip
