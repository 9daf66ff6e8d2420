from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from umi3d.runtime.service import ServiceConfig


class TwinSettings(BaseModel):
    """The simulated camera (backend "twin"); its trigger times come from SIM_RUN_DIR/rig_clock.json."""

    model_config = ConfigDict(extra="forbid")

    source: Literal["pattern", "world"] = Field(
        "pattern", description="pattern: a test card carrying its trigger index; world: the sim renderer"
    )
    pose: Literal["script", "arm"] = Field(
        "script", description="world: the scenario's hand-held rig, or on the arm twin's wrist (deploy)"
    )
    arm_node: str = Field("robot_twin", description="pose arm: the node name the arm twin's truth comes on")
    arm_wait_s: float = Field(1.0, gt=0, le=30, description="pose arm: longest wait for the arm's pose")
    render_scale: float = Field(0.25, gt=0, le=1, description="world renders at this fraction of the size")
    render_workers: int = Field(
        1, ge=1, le=8, description="world: renderer processes, rendering frames side by side"
    )
    blur_samples: int = Field(
        1, ge=1, le=16, description="world: instants averaged over the exposure (1: its middle, no blur)"
    )
    max_fps: float = Field(
        0.0, ge=0, description="the camera's maximum frame rate (0: as fast as the twin renders)"
    )
    delay_us: float = Field(20.0, ge=0, description="true trigger -> exposure start of the twin")
    readout_ms: float = Field(8.0, ge=0, le=45, description="end of exposure -> frame at the host")
    miss_triggers: list[int] = Field(default_factory=list, description="trigger n (from 0 at start) ignored")
    lose_frames: list[int] = Field(default_factory=list, description="frame n exposed but lost in transport")


class GenicamSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    cti_path: Path = Field(Path("/opt/MVS/lib/64/MvProducerU3V.cti"), description="vendor GenTL producer")
    serial: str = Field("", description="camera serial number; empty: the first camera found")
    pixel_format: str = Field("BayerRG8", description="GenICam PixelFormat (MV-CB013: BayerRG8)")
    trigger_line: str = Field("Line0", description="input wired to the STM32's trigger (PA1)")


class OpenCvSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    device: str = Field("0", description="V4L2 index, /dev/videoN, or a video file")
    fps: float = Field(0.0, ge=0, description="requested rate; 0: the camera's default")
    latency_ms: float = Field(30.0, ge=0, description="end of exposure -> frame at the host (for stamping)")


class CameraConfig(ServiceConfig):
    """Fisheye camera frames, each paired with its STM32 trigger and stamped with its exposure."""

    backend: Literal["twin", "genicam", "opencv"] = Field("genicam", description="where frames come from")
    width: int = Field(1280, gt=0, description="sensor width, px")
    height: int = Field(1024, gt=0, description="sensor height, px")
    pixel_format: str = Field("bayer_rggb8", description="twin: what its sensor reads out")
    exposure_us: float = Field(5000.0, gt=0, le=45_000, description="exposure time (fixed, no auto)")
    exposure_delay_us: float = Field(
        20.0, ge=0, le=10_000, description="trigger edge -> exposure start of the camera (datasheet)"
    )
    encoding: Literal["jpeg", "raw"] = Field("jpeg", description="jpeg at the source, or the sensor's pixels")
    jpeg_quality: int = Field(90, ge=1, le=100)
    max_frame_latency_ms: float = Field(
        40.0, gt=0, le=48, description="end of exposure -> frame at the host, at most (first-frame lock)"
    )
    pair_timeout_ms: float = Field(500.0, gt=0, le=5000, description="how long a frame waits for its trigger")
    event_wait_ms: float = Field(
        2.0,
        ge=0,
        le=500,
        description="once locked, how long a frame waits for its trigger's event before taking the time "
        "from the STM32's exact trigger grid (counted as trigger_interpolated; a late event is checked)",
    )
    twin: TwinSettings = Field(default_factory=TwinSettings)
    genicam: GenicamSettings = Field(default_factory=GenicamSettings)
    opencv: OpenCvSettings = Field(default_factory=OpenCvSettings)
