"""Open the arm's CAN bus from config: `socketcan`/`can0` on a rig, `slcan` on a USB-CAN adapter or the
twin's pseudo-terminal, `virtual` for an in-process twin. Everything else sees only `can.BusABC`."""

from __future__ import annotations

from typing import Literal

import can
from pydantic import BaseModel, ConfigDict, Field

from services.robot.core.arms import ArmSpec
from services.robot.drivers.base import ArmDriver


class CanConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    interface: Literal["socketcan", "slcan", "virtual"] = "socketcan"
    channel: str = Field("can0", description="netdev (socketcan), serial port (slcan) or a name (virtual)")
    bitrate: int = Field(
        1_000_000, description="bit/s; both arms run at 1 Mbit/s. socketcan: set by `ip link`"
    )
    slcan_settle_s: float = Field(0.0, ge=0, le=5, description="wait after opening a real slcan adapter")


def open_bus(cfg: CanConfig) -> can.BusABC:
    if cfg.interface == "slcan":
        from services.robot.drivers.slcan import SlcanBus  # python-can's reads a byte per system call

        return SlcanBus(cfg.channel, cfg.bitrate, cfg.slcan_settle_s)
    if cfg.interface == "virtual":
        return can.Bus(interface="virtual", channel=cfg.channel, receive_own_messages=False)
    # The kernel owns the bitrate of a socketcan netdev (`ip link set can0 up type can bitrate 1000000`).
    return can.Bus(interface="socketcan", channel=cfg.channel)


def make_driver(arm: ArmSpec, bus: can.BusABC) -> ArmDriver:
    if arm.name == "piper":
        from services.robot.drivers.piper import PiperDriver

        return PiperDriver(bus, arm)
    from services.robot.drivers.damiao import DamiaoArmDriver

    return DamiaoArmDriver(bus, arm)
