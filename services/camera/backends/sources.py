"""A test card for the camera twin that carries its trigger index (the simulated world: `world.py`)."""

from __future__ import annotations

import cv2
import numpy as np

from services.camera.backends.sensor import mosaic

BITS = 32
CELL = 32  # px: survives JPEG at any sane quality and a demosaic


class PatternSource:
    """A textured card (gradients, edges, grain: JPEG has real work) with the trigger index written as
    32 black/white cells along the top, most significant bit first. `read_index` gets it back."""

    workers = 1
    last_render_ns = None  # a render is a copy: the camera times it

    def __init__(self, width: int = 1280, height: int = 1024, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        y, x = np.mgrid[0:height, 0:width].astype(np.float32)
        card = np.stack([x / width, y / height, 0.5 + 0.5 * np.sin(x / 37.0) * np.cos(y / 53.0)], axis=2)
        card = (card * 200 + 20).astype(np.uint8)
        for _ in range(40):  # some hard edges
            c = tuple(int(v) for v in rng.integers(0, 255, 3))
            x0, y0 = int(rng.integers(0, width - 100)), int(rng.integers(2 * CELL, height - 100))
            cv2.rectangle(
                card, (x0, y0), (x0 + int(rng.integers(20, 100)), y0 + int(rng.integers(20, 100))), c, -1
            )
        grain = rng.integers(0, 12, card.shape, dtype=np.uint8)
        self.base = cv2.add(card, grain)
        self.width, self.height = width, height
        if width < BITS * CELL:
            raise ValueError(f"pattern needs a width of at least {BITS * CELL} px")

        self._sensor: dict[str, np.ndarray] = {}

    def render(self, trigger_index: int, start_ns: int, exposure_ns: int, encoding: str) -> np.ndarray:
        # The cells are uniform black or white, so writing them into the cached sensor image of the card
        # equals reading out the card with the cells drawn: a 1.3 MB copy per frame instead of a render.
        if encoding not in self._sensor:
            self._sensor[encoding] = mosaic(self.base, encoding)
        img = self._sensor[encoding].copy()
        for b in range(BITS):
            value = 255 if (trigger_index >> (BITS - 1 - b)) & 1 else 0
            img[0:CELL, b * CELL : (b + 1) * CELL] = value
        return img

    def close(self) -> None:
        """Nothing to release."""


def read_index(image: np.ndarray) -> int:
    """The trigger index a PatternSource wrote into `image` (any layout: H×W or H×W×3)."""
    gray = image if image.ndim == 2 else image.mean(axis=2)
    index = 0
    for b in range(BITS):
        cell = gray[CELL // 4 : 3 * CELL // 4, b * CELL + CELL // 4 : (b + 1) * CELL - CELL // 4]
        index = (index << 1) | int(cell.mean() > 127)
    return index
