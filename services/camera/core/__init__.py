"""Pure logic of the camera service: trigger pairing and image encoding (no devices, no bus)."""

from services.camera.core.encode import EncodedFrame, encode_frame, encode_pixels, make_image, to_bgr
from services.camera.core.pairing import Paired, TriggerPairer

__all__ = [
    "EncodedFrame",
    "Paired",
    "TriggerPairer",
    "encode_frame",
    "encode_pixels",
    "make_image",
    "to_bgr",
]
