"""A USB-CAN adapter speaking SLCAN (Lawicel ASCII) on a pseudo-terminal, bridged to a python-can bus.

This machine has no SocketCAN (dataflow.md §5.2), so a twin in another process is reached the way a
CANable or an ARX `slcand` adapter is: the host opens `interface="slcan"` on the pty's slave end, this
adapter holds the master end. Commands: `O`/`L` open, `C` close, `S0`–`S8` bitrate, `t`/`T` send a
standard/extended frame (answered `z\\r`/`Z\\r`), anything else acked with `\\r`. Received frames go out as
`tIIILDD…\\r` while the channel is open.

With `socket_path` the adapter listens on a Unix stream socket instead (the host opens `unix:PATH`): a
pseudo-terminal hands every write to a kernel worker (`flush_to_ldisc` on `events_unbound`), which the
busy deploy graph on two cores starved for up to 149 ms (perf sched trace, 2026-12-15); a socket
delivers in the writer's own time. One host at a time; a host that reconnects is accepted again.
"""

from __future__ import annotations

import os
import select
import socket
import threading
import tty
from pathlib import Path

import can


class SlcanAdapter:
    def __init__(self, bus: can.BusABC, link: Path | None = None, socket_path: Path | None = None):
        self.bus = bus
        self.socket_path = socket_path
        self._listener: socket.socket | None = None
        self._conn: socket.socket | None = None
        self.link = link
        if socket_path is not None:
            socket_path.parent.mkdir(parents=True, exist_ok=True)
            socket_path.unlink(missing_ok=True)
            self._listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            self._listener.bind(str(socket_path))
            self._listener.listen(1)
            self.port = f"unix:{socket_path}"
            self.master_fd: int | None = None  # the connected host's socket
            self._slave_fd: int | None = None
        else:
            self.master_fd, self._slave_fd = os.openpty()
            tty.setraw(self.master_fd)
            tty.setraw(self._slave_fd)  # raw: no echo, no CR/LF translation
            self.port = os.ttyname(self._slave_fd)
        if link is not None and socket_path is None:
            link.parent.mkdir(parents=True, exist_ok=True)
            link.unlink(missing_ok=True)
            link.symlink_to(self.port)
        self.is_open = False
        self.frames_in = self.frames_out = 0
        self._write_lock = threading.Lock()
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._from_host, daemon=True, name="slcan-rx"),
            threading.Thread(target=self._to_host, daemon=True, name="slcan-tx"),
        ]

    @property
    def path(self) -> str:
        return str(self.link) if self.link is not None and self.socket_path is None else self.port

    def start(self) -> SlcanAdapter:
        for t in self._threads:
            t.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=1)
        self.bus.shutdown()
        if self._listener is not None:
            self._hang_up()
            self._listener.close()
            assert self.socket_path is not None
            self.socket_path.unlink(missing_ok=True)
            return
        if self.link is not None:
            self.link.unlink(missing_ok=True)
        assert self.master_fd is not None and self._slave_fd is not None
        os.close(self.master_fd)
        os.close(self._slave_fd)

    def _hang_up(self) -> None:
        conn, self._conn, self.master_fd, self.is_open = self._conn, None, None, False
        if conn is not None:
            conn.close()

    def _write(self, data: bytes) -> None:
        # A pty takes what fits in its buffer: loop, or a frame goes out cut in half.
        with self._write_lock:
            view = memoryview(data)
            while view:
                fd = self.master_fd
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
            if self.master_fd is None:  # socket mode, no host yet
                assert self._listener is not None
                if select.select([self._listener], [], [], 0.05)[0]:
                    self._conn, _ = self._listener.accept()
                    self.master_fd, buf = self._conn.fileno(), b""
                continue
            ready, _, _ = select.select([self.master_fd], [], [], 0.05)
            if not ready:
                continue
            try:
                chunk = os.read(self.master_fd, 4096)
            except OSError:
                chunk = b""
            if not chunk:
                if self._listener is None:
                    return  # the pty is gone
                self._hang_up()  # the host went away: wait for the next one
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
