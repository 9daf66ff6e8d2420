"""A USB-CAN adapter speaking SLCAN (Lawicel ASCII), bridged to a python-can bus.

This machine has no SocketCAN (dataflow.md §5.2), so a twin in another process is reached the way a
CANable or an ARX `slcand` adapter is: the host opens `interface="slcan"` on the adapter's port.
Commands: `O`/`L` open, `C` close, `S0`–`S8` bitrate, `t`/`T` send a standard/extended frame (answered
`z\\r`/`Z\\r`), anything else acked with `\\r`. Received frames go out as `tIIILDD…\\r` while the channel
is open.

Two links carry the bytes. `PtyLink`, a pseudo-terminal, is what a USB adapter looks like (the host
opens its slave end). `SocketLink`, a Unix stream socket (the host opens `unix:PATH`), is for busy
graphs: a pseudo-terminal hands every write to a kernel worker (`flush_to_ldisc` on `events_unbound`),
which the deploy graph on two cores starved for up to 149 ms (perf sched trace, 2026-12-15); a socket
delivers in the writer's own time.
"""

from __future__ import annotations

import os
import select
import socket
import threading
import tty
from pathlib import Path

import can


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


class SlcanAdapter:
    def __init__(self, bus: can.BusABC, link: PtyLink | SocketLink) -> None:
        self.bus, self.link = bus, link
        self.is_open = False
        self.frames_in = self.frames_out = 0
        self._write_lock = threading.Lock()
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._from_host, daemon=True, name="slcan-rx"),
            threading.Thread(target=self._to_host, daemon=True, name="slcan-tx"),
        ]

    @property
    def port(self) -> str:
        """What the host opens (`SlcanBus(port)`)."""
        return self.link.port

    @property
    def path(self) -> str:
        """What to tell a user: the pty's symlink if there is one, else the port."""
        return self.link.path

    def start(self) -> SlcanAdapter:
        for t in self._threads:
            t.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=1)
        self.bus.shutdown()
        self.link.close()

    def _write(self, data: bytes) -> None:
        # A pty takes what fits in its buffer: loop, or a frame goes out cut in half.
        with self._write_lock:
            view = memoryview(data)
            while view:
                fd = self.link.fd
                if fd is None:  # no host connected: the frame goes nowhere, as on an unplugged adapter
                    return
                try:
                    view = view[os.write(fd, view) :]
                except BlockingIOError:
                    select.select([], [fd], [], 0.05)
                except OSError:
                    return

    def _from_host(self) -> None:
        buf = b""
        while not self._stop.is_set():
            fd = self.link.wait_for_host(0.05)
            if fd is None:
                buf = b""
                continue
            if not select.select([fd], [], [], 0.05)[0]:
                continue
            try:
                chunk = os.read(fd, 4096)
            except OSError:
                chunk = b""
            if not chunk:
                self.is_open = False
                if self.link.host_gone():
                    return
                continue
            buf += chunk
            while b"\r" in buf:
                line, buf = buf.split(b"\r", 1)
                self._command(line.decode("ascii", "replace"))

    def _command(self, line: str) -> None:
        if not line:
            return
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
                self._write(b"\a")
                return
            self.frames_in += 1
            self.bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=kind == "T"))
            self._write(b"z\r" if kind == "t" else b"Z\r")
            return
        self._write(b"\r")

    def _to_host(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.bus.recv(timeout=0.05)
            except can.CanError:
                return
            if msg is None or not self.is_open or msg.is_error_frame:
                continue
            if msg.is_extended_id:
                line = f"T{msg.arbitration_id:08X}{msg.dlc}{bytes(msg.data).hex().upper()}\r"
            else:
                line = f"t{msg.arbitration_id:03X}{msg.dlc}{bytes(msg.data).hex().upper()}\r"
            self.frames_out += 1
            self._write(line.encode())
