"""The one interface every arm driver offers, on any python-can bus (socketcan, slcan, virtual).

A driver owns its bus. A reader thread decodes every received frame into the newest joint
state, stamped with the monotonic receive time of each part, so the controller can judge the arm by the
age of its feedback rather than by the bus being up (robot-can.md §2.3: `isOk()` stays True on a dead arm).
"""

from __future__ import annotations

import abc
import threading
import time

import can

from services.robot.core.arms import ArmSpec
from services.robot.core.controller import ArmFeedback, ArmOutput


class ArmDriver(abc.ABC):
    def __init__(self, bus: can.BusABC, arm: ArmSpec):
        self.bus, self.arm = bus, arm
        self.lock = threading.Lock()
        self.send_errors = 0
        self.bad_frames = 0
        self.bus_error: str | None = None  # why the reader stopped (adapter unplugged, pty closed)
        # python-can has no batch send: a serial adapter's bus (SlcanBus) offers one.
        self._send_many = getattr(bus, "send_burst", None)
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read, name=f"{arm.name}-can-rx", daemon=True)

    def start(self) -> ArmDriver:
        self._reader.start()
        self.enable()
        return self

    def close(self) -> None:
        self._stop.set()
        self._reader.join(timeout=1)
        try:
            self.bus.shutdown()
        except can.CanError as e:  # the adapter is already gone
            self.bus_error = self.bus_error or str(e)

    def apply(self, out: ArmOutput) -> None:
        """Carry out one tick of the controller's decision."""
        if out.kind == "joints":
            assert out.q is not None
            self.send_joints(out.q, out.dq, out.gripper_m)
        elif out.kind == "damp":
            self.damp()
        elif out.kind == "estop":
            self.estop()
        else:
            self.idle()

    # -- what each arm implements -------------------------------------------------------------------------

    @abc.abstractmethod
    def enable(self) -> None: ...

    @abc.abstractmethod
    def feedback(self) -> ArmFeedback | None:
        """Newest complete joint state, None before the first one."""

    @abc.abstractmethod
    def send_joints(self, q, dq, gripper_m: float) -> None: ...  # type: ignore[no-untyped-def]

    @abc.abstractmethod
    def damp(self) -> None: ...

    @abc.abstractmethod
    def estop(self) -> None: ...

    @abc.abstractmethod
    def reset(self) -> None:
        """Leave estop / clear motor errors and enable again."""

    def idle(self) -> None:  # noqa: B027 (optional hook: most arms need nothing)
        """Nothing to command this tick (no feedback yet, or the arm is lost)."""

    @abc.abstractmethod
    def on_frame(self, msg: can.Message, rx_mono_ns: int) -> None: ...

    # -- helpers ------------------------------------------------------------------------------------------

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.bus.recv(timeout=0.05)
            except (can.CanError, OSError) as e:
                # Nothing to retry on a dead device; the controller sees the feedback age grow.
                self.bus_error = str(e)
                return
            except ValueError:  # a garbled line from a serial adapter: drop it, keep reading
                self.bad_frames += 1
                continue
            if msg is not None:
                self._receive(msg)

    def _receive(self, msg: can.Message) -> None:
        if msg.is_error_frame or msg.is_remote_frame:
            return
        rx = time.monotonic_ns()
        if msg.timestamp:
            # The interface's own stamp (kernel for socketcan, sender for virtual) on our monotonic clock:
            # a frame that waited in a queue while this process was starved is still counted as fresh.
            stamped = int(msg.timestamp * 1e9) - (time.time_ns() - rx)
            if 0 <= rx - stamped < 1_000_000_000:
                rx = stamped
        with self.lock:
            self.on_frame(msg, rx)

    def _send(self, can_id: int, data: bytes) -> None:
        self._send_burst([(can_id, data)])

    def _send_burst(self, frames: list[tuple[int, bytes]]) -> None:
        """One tick's frames. A serial adapter (SlcanBus.send_burst) takes them in one write; any other
        bus, one by one. A failure (a full TX buffer, an unplugged adapter) is counted: the feedback age
        will tell."""
        msgs = [can.Message(arbitration_id=i, data=data, is_extended_id=False) for i, data in frames]
        if self._send_many is not None:
            try:
                self._send_many(msgs)
            except (can.CanError, OSError):
                self.send_errors += 1
            return
        for msg in msgs:
            try:
                self.bus.send(msg, timeout=0.01)
            except (can.CanError, OSError):
                self.send_errors += 1
