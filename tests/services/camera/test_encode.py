"""Image encoding: Bayer layouts demosaic to the right colours, JPEG keeps the test card readable."""

from __future__ import annotations

import numpy as np
import pytest

from schemas import Image
from services.camera.backends.base import Frame
from services.camera.backends.sensor import mosaic
from services.camera.backends.sources import PatternSource, read_index
from services.camera.core import encode_frame, make_image, to_bgr


@pytest.mark.parametrize("layout", ["bayer_rggb8", "bayer_bggr8", "bayer_gbrg8", "bayer_grbg8"])
def test_each_bayer_layout_demosaics_to_the_colour_it_saw(layout: str) -> None:
    rgb = np.zeros((16, 16, 3), np.uint8)
    rgb[..., 0], rgb[..., 1], rgb[..., 2] = 200, 90, 30
    bgr = to_bgr(mosaic(rgb, layout), layout)
    assert np.abs(bgr[8, 8].astype(int) - [30, 90, 200]).max() <= 2


@pytest.mark.parametrize(("quality", "layout"), [(90, "bayer_rggb8"), (50, "bgr8"), (None, "bayer_rggb8")])
def test_pattern_index_survives_the_pipeline_and_stamps_are_the_exposure(quality, layout) -> None:  # type: ignore[no-untyped-def]
    card = PatternSource(1280, 1024, seed=1)
    pixels = card.render(0x5A3C_0F01, 0, 0, layout)
    frame = encode_frame(Frame(pixels, layout, 7, None, 0), quality)
    img = make_image(frame, 1_000_000_000, 5_000_000, 0x5A3C_0F01, "camera")
    assert img.exposure_start_ns == 1_000_000_000 and img.exposure_end_ns == 1_005_000_000
    assert img.header.stamp_ns == 1_002_500_000 and img.header.seq == img.trigger_index == 0x5A3C_0F01
    assert (img.width, img.height, img.frame_counter) == (1280, 1024, 7)
    if quality is None:
        assert img.encoding == layout and img.data.shape == (1024, 1280)
    else:
        assert img.encoding == "jpeg" and img.data.ndim == 1 and img.data.nbytes < pixels.nbytes / 2
    decoded = img.pixels()
    assert read_index(decoded) == 0x5A3C_0F01
    assert isinstance(img, Image)
