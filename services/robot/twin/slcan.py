"""A USB-CAN adapter speaking SLCAN (Lawicel ASCII), as the twin arm's own python-can bus.

This machine has no SocketCAN (dataflow.md §5.2), so a twin in another process is reached the way a
CANable or an ARX `slcand` adapter is: the host opens `interface="slcan"` on the adapter's port.
Commands: `O`/`L` open, `C` close, `S0`–`S8` bitrate, `t`/`T` send a standard/extended frame (answered
`z\\r`/`Z\\r`), anything else acked with `\\r`. Frames the arm sends go out as `tIIILDD…\\r` while the
channel is open.

`SlcanDevice` is the adapter and the arm's bus in one: the twin's thread receives the host's frames from
it and sends its replies into it, and nothing else runs in between. The answers to a burst of commands
(the acks and the motors' replies) go out in one write once the burst is handled, as a USB adapter packs
them into one transfer: the host's reader wakes once a control tick, not once a frame. (A bridge with its
own reader and writer threads around python-can's virtual bus cost three thread hand-offs a frame, 1 400
frames a second each way: on two cores those wake-ups slowed the wrist camera's renderer to 10 Hz.)

Two links carry the bytes. `PtyLink`, a pseudo-terminal, is what a USB adapter looks like (the host
opens its slave end). `SocketLink`, a Unix stream socket (the host opens `unix:PATH`), is for busy
graphs: a pseudo-terminal hands every write to a kernel worker (`flush_to_ldisc` on `events_unbound`),
which the deploy graph on two cores starved for up to 149 ms (perf sched trace, 2026-12-15); a socket
delivers in the writer's own time.
"""

from __future__ import annotations

import collections
import os
import select
import socket
import tty
from pathlib import Path

import can

from services.robot.drivers.slcan import frame_line


class PtyLink:
    """The master end of a pseudo-terminal; the host opens the slave end, `port` (or the symlink)."""

    def __init__(self, symlink: Path | None = None) -> None:
        self.fd, self._slave_fd = os.openpty()
        tty.setraw(self.fd)
        tty.setraw(self._slave_fd)  # raw: no echo, no CR/LF translation
        self.port = os.ttyname(self._slave_fd)
        self._symlink = symlink
        if symlink is not None:
            symlink.parent.mkdir(parents=True, exist_ok=True)
            symlink.unlink(missing_ok=True)
            symlink.symlink_to(self.port)
        self.path = str(symlink) if symlink is not None else self.port

    def wait_for_host(self, timeout_s: float) -> int | None:
        return self.fd  # the slave end is there whether or not a host has opened it

    def host_gone(self) -> bool:
        """End of file: True, the adapter stops. A host closing its end causes none (the adapter holds
        the slave end open too, so a restarted host is simply served again); only a pty that is gone."""
        return True

    def close(self) -> None:
        if self._symlink is not None:
            self._symlink.unlink(missing_ok=True)
        os.close(self.fd)
        os.close(self._slave_fd)


class SocketLink:
    """A listening Unix stream socket: one host at a time; a host that reconnects is accepted again."""

    def __init__(self, socket_path: Path) -> None:
        socket_path.parent.mkdir(parents=True, exist_ok=True)
        socket_path.unlink(missing_ok=True)
        self._listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._listener.bind(str(socket_path))
        self._listener.listen(1)
        self._socket_path = socket_path
        self._conn: socket.socket | None = None
        self.fd: int | None = None  # the connected host's socket
        self.port = self.path = f"unix:{socket_path}"

    def wait_for_host(self, timeout_s: float) -> int | None:
        if self._conn is None and select.select([self._listener], [], [], timeout_s)[0]:
            self._conn, _ = self._listener.accept()
            self.fd = self._conn.fileno()
        return self.fd

    def host_gone(self) -> bool:
        conn, self._conn, self.fd = self._conn, None, None
        if conn is not None:
            conn.close()
        return False  # wait for the next host

    def close(self) -> None:
        self.host_gone()
        self._listener.close()
        self._socket_path.unlink(missing_ok=True)


class SlcanDevice(can.BusABC):
    """The adapter's end of the link as a python-can bus (one thread: the twin's)."""

    def __init__(self, link: PtyLink | SocketLink) -> None:
        self.link = link
        self.is_open = False
        self.frames_in = self.frames_out = 0
        self._buffer = b""
        self._received: collections.deque[can.Message] = collections.deque()
        self._answers: list[bytes] = []  # written when the burst they answer is handled
        self.channel_info = f"slcan device {link.path}"
        super().__init__(channel=link.path)

    @property
    def port(self) -> str:
        """What the host opens (`SlcanBus(port)`)."""
        return self.link.port

    @property
    def path(self) -> str:
        """What to tell a user: the pty's symlink if there is one, else the port."""
        return self.link.path

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.is_open and not msg.is_error_frame:
            self.frames_out += 1
            self._answers.append(frame_line(msg))

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if not self._received:
            self._flush()  # the burst is handled: its answers go out together
            self._read(timeout)
        return (self._received.popleft() if self._received else None), False

    def shutdown(self) -> None:
        self._flush()
        super().shutdown()
        self.link.close()

    def _read(self, timeout: float | None) -> None:
        fd = self.link.wait_for_host(0.05 if timeout is None else timeout)
        if fd is None or not select.select([fd], [], [], timeout)[0]:
            return
        try:
            chunk = os.read(fd, 4096)
        except OSError:
            chunk = b""
        if not chunk:
            self.is_open, self._buffer = False, b""
            if self.link.host_gone():
                raise can.CanOperationError("slcan device: the pseudo-terminal is gone")
            return
        *lines, self._buffer = (self._buffer + chunk).split(b"\r")
        for line in lines:
            if line:
                self._answers.append(self._command(line.decode("ascii", "replace")))
        if not self._received:
            self._flush()  # commands without frames (open, bitrate) are answered at once

    def _command(self, line: str) -> bytes:
        """Act on one command line; its answer."""
        kind = line[0]
        if kind in "OL":
            self.is_open = True
        elif kind == "C":
            self.is_open = False
        elif kind in "tT":
            n = 3 if kind == "t" else 8
            try:
                can_id, dlc = int(line[1 : 1 + n], 16), int(line[1 + n])
                data = bytes.fromhex(line[2 + n : 2 + n + 2 * dlc])
            except ValueError:
                return b"\a"
            self.frames_in += 1
            self._received.append(can.Message(arbitration_id=can_id, data=data, is_extended_id=kind == "T"))
            return b"z\r" if kind == "t" else b"Z\r"
        return b"\r"

    def _flush(self) -> None:
        if self._answers:
            data, self._answers = b"".join(self._answers), []
            self._write(data)

    def _write(self, data: bytes) -> None:
        # A pty takes what fits in its buffer: loop, or a frame goes out cut in half.
        view = memoryview(data)
        while view:
            fd = self.link.fd
            if fd is None:  # no host connected: the bytes go nowhere, as on an unplugged adapter
                return
            try:
                view = view[os.write(fd, view) :]
            except BlockingIOError:
                select.select([], [fd], [], 0.05)
            except OSError:
                return
