"""Frame -> schemas.Image: JPEG at the source if asked, exposure stamps on the rig clock."""

from __future__ import annotations

from dataclasses import dataclass, fields

import cv2
import numpy as np

from schemas import Header, Image
from services.camera.backends.base import Frame

# OpenCV names Bayer layouts by the second row: its "BG" is the sensor layout RGGB.
_DEMOSAIC = {
    "bayer_rggb8": cv2.COLOR_BayerBG2BGR,
    "bayer_bggr8": cv2.COLOR_BayerRG2BGR,
    "bayer_gbrg8": cv2.COLOR_BayerGR2BGR,
    "bayer_grbg8": cv2.COLOR_BayerGB2BGR,
}


def to_bgr(pixels: np.ndarray, encoding: str) -> np.ndarray:
    """What a JPEG encoder wants: BGR (or mono kept as one channel)."""
    if encoding in _DEMOSAIC:
        return cv2.cvtColor(pixels, _DEMOSAIC[encoding])
    if encoding == "rgb8":
        return cv2.cvtColor(pixels, cv2.COLOR_RGB2BGR)
    return pixels  # bgr8, mono8


def encode_pixels(pixels: np.ndarray, encoding: str, jpeg_quality: int | None) -> tuple[np.ndarray, str]:
    """(data, encoding) for an Image: the camera's own pixels (raw Bayer stays Bayer), or a JPEG."""
    if jpeg_quality is None:
        return np.ascontiguousarray(pixels), encoding
    ok, jpeg = cv2.imencode(".jpg", to_bgr(pixels, encoding), [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
    if not ok:
        raise ValueError(f"JPEG encoding failed for a {pixels.shape} {encoding} frame")
    return jpeg.reshape(-1), "jpeg"


@dataclass(frozen=True)
class EncodedFrame(Frame):
    """A frame whose `pixels` are already what gets published (`encoding` may be "jpeg"), with the
    sensor's size. The service encodes each frame as it arrives, so the encoder runs while the frame
    waits for its trigger event instead of after it."""

    width: int = 0
    height: int = 0


def encode_frame(frame: Frame, jpeg_quality: int | None) -> EncodedFrame:
    data, enc = encode_pixels(frame.pixels, frame.encoding, jpeg_quality)
    height, width = frame.pixels.shape[:2]
    kept = {f.name: getattr(frame, f.name) for f in fields(Frame)}  # by name: survives a new Frame field
    return EncodedFrame(**{**kept, "pixels": data, "encoding": enc}, width=width, height=height)


def make_image(
    frame: EncodedFrame, exposure_start_ns: int, exposure_ns: int, trigger_index: int, source: str
) -> Image:
    """An Image stamped at the middle of its exposure; `seq` is the trigger index (gaps = lost frames)."""
    end = exposure_start_ns + exposure_ns
    header = Header(
        stamp_ns=(exposure_start_ns + end) // 2, seq=max(trigger_index, 0), frame_id="camera", source=source
    )
    return Image(
        header=header,
        encoding=frame.encoding,  # type: ignore[arg-type]
        width=frame.width,
        height=frame.height,
        exposure_start_ns=exposure_start_ns,
        exposure_end_ns=end,
        trigger_index=trigger_index,
        frame_counter=frame.frame_counter,
        data=frame.pixels,
    )
