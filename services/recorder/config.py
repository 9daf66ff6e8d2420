from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field

from umi3d.runtime.service import ServiceConfig


class RecorderConfig(ServiceConfig):
    """Settings of the recorder: where episodes go, how they are chunked, and the safety limits."""

    root_dir: Path = Field(Path("recordings"), description="parent of the session directories")
    session: str = Field("", description="session directory name (default: the start time, local)")
    operator: str = Field("", description="stored in the session metadata")
    chunk_mib: float = Field(4.0, gt=0, le=256, description="MCAP chunk size before compression")
    flush_period_s: float = Field(
        0.5, gt=0, le=1.0, description="longest time data waits in memory: what a crash can lose"
    )
    compression: Literal["zstd", "lz4", "none"] = "zstd"
    fsync: bool = Field(True, description="fsync every flushed chunk (power loss, not only a crash)")
    min_free_mib: float = Field(
        512.0, ge=0, description="stop recording cleanly when the disk has less free space than this"
    )
    queue_mib: float = Field(
        256.0, gt=0, description="receive buffer; beyond it messages are dropped, counted"
    )
    queue_messages: int = Field(20_000, gt=0)
    linger_s: float = Field(
        30.0,
        ge=0,
        description="after a stop, how long an episode waits for lagging streams to deliver stamps past "
        "its stop before it closes without them",
    )
    hold_ms: float = Field(
        100.0,
        ge=0,
        le=2000,
        description="rig-stamped messages are filed this long after they arrive, so that a start or stop "
        "command decides the messages stamped past its bound that overtook it",
    )
    wait_for: list[str] = Field(
        default_factory=list,
        description="streams (e.g. lidar/imu) every episode waits for after its stop, up to linger_s, even "
        "if none of their messages has arrived yet (a stream that starts late); others are waited for "
        "once they have delivered in the episode",
    )
    command_tolerance_s: float = Field(
        60.0,
        gt=0,
        description="a start/stop stamp further than this from the rig clock is not taken as rig time "
        "(the command is stamped on receipt instead)",
    )
    autostart: bool = Field(False, description="start an episode as soon as the recorder runs")
    autostart_tags: list[str] = Field(default_factory=list)
    exclude: list[str] = Field(
        default_factory=list, description="stream patterns (fnmatch, e.g. 'viewer/*') not to record"
    )
