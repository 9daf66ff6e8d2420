"""The 185° fisheye camera: ray-traced frames of the textured scene, the finger markers and targets.

Every pixel's ray comes from the Kannala–Brandt model (`umi3d.geometry.camera`), so images follow the
exact lens model that calibration estimates. A frame is rendered at the middle of its exposure window,
or averaged over `blur_samples` instants across it (motion blur); `render.py` traces one instant.
Shading is Lambertian under one directional light plus ambient: a flat surface shades to one constant
value, so the white wall really is featureless. Pixels outside the lens's image circle are black; sensor
noise is Gaussian in 8-bit counts, drawn from a generator keyed by the exposure time so that every
process renders the same frame. A `scale` below 1 renders a smaller image (intrinsics scaled), a `roi`
only part of it, for speed.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import cv2
import numpy as np

from umi3d.geometry.camera import KannalaBrandt
from umi3d.sim.scene.bundles import Layout, Rays
from umi3d.sim.sensors.render import render_linear

_STREAM_PIXEL = 301
_WORD = (1 << 64) - 1
TILE_PX = 8  # pixel rays are culled in tiles of TILE_PX × TILE_PX


def scaled(model: KannalaBrandt, scale: float) -> KannalaBrandt:
    """The same lens on a sensor `scale` times as wide (pixel centres at integer coordinates)."""
    if scale == 1.0:
        return model
    return replace(
        model,
        fx=model.fx * scale,
        fy=model.fy * scale,
        cx=(model.cx + 0.5) * scale - 0.5,
        cy=(model.cy + 0.5) * scale - 0.5,
        width=round(model.width * scale),
        height=round(model.height * scale),
    )


@dataclass(eq=False)
class SimCamera:
    """A renderer for one lens at one resolution; `supersample` > 1 anti-aliases by rendering larger and
    averaging down (INTER_AREA)."""

    model: KannalaBrandt  # the lens at the output resolution
    supersample: int = 1
    noise_dn: float = 1.0  # σ of the sensor noise in 8-bit counts (0: none)
    blur_samples: int = 1  # instants averaged across the exposure window
    roi: tuple[int, int, int, int] | None = None  # (x, y, width, height): render only there, black elsewhere
    # The rig's last hits and where its surfaces stood for them (`render._rig_hits`).
    rig_hits_cache: tuple | None = field(default=None, init=False, repr=False)

    @property
    def width(self) -> int:
        return self.model.width

    @property
    def height(self) -> int:
        return self.model.height

    @cached_property
    def render_model(self) -> KannalaBrandt:
        return scaled(self.model, float(self.supersample))

    @cached_property
    def tiles(self) -> Rays:
        """The in-circle rays in tiles, camera frame, float32, with each tile's bounding cone."""
        rays, pixels = self.rays
        width = self.render_model.width
        u, v = pixels % width, pixels // width
        key = (v // TILE_PX) * (width // TILE_PX + 1) + u // TILE_PX
        layout = Layout.grouped(key, TILE_PX * TILE_PX)
        return Rays.build(layout, np.zeros((3, 1)), np.ascontiguousarray(rays.T), 0.0, dtype=np.float32)

    @cached_property
    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit rays (N,3) of the pixels inside the image circle, and their flat pixel indices."""
        m = self.render_model
        v, u = np.mgrid[0 : m.height, 0 : m.width]
        keep = np.ones(u.size, bool)
        if self.roi is not None:
            x0, y0, w, h = (c * self.supersample for c in self.roi)
            keep = ((u >= x0) & (u < x0 + w) & (v >= y0) & (v < y0 + h)).ravel()
        candidates = np.flatnonzero(keep)
        rays = m.unproject(np.stack([u.ravel()[candidates], v.ravel()[candidates]], axis=1).astype(float))
        inside = np.isfinite(rays[:, 0])
        return np.ascontiguousarray(rays[inside]), candidates[inside]


def render(world, camera: SimCamera, start_ns: int, exposure_ns: int) -> np.ndarray:
    """One frame (H×W×3 uint8 RGB) exposed over [start_ns, start_ns + exposure_ns]."""
    n = max(1, camera.blur_samples)
    times_ns = start_ns + (np.arange(n) + 0.5) * exposure_ns / n
    linear = render_linear(world, camera, float(world.seconds(np.int64(round(times_ns[0])))))
    for t in times_ns[1:]:
        linear += render_linear(world, camera, float(world.seconds(np.int64(round(t)))))
    if n > 1:
        linear /= n
    m = camera.render_model
    rays, pixels = camera.rays
    if camera.supersample > 1:
        full = np.zeros((m.height * m.width, 3), np.float32)
        full[pixels] = linear
        small = cv2.resize(full.reshape(m.height, m.width, 3), (camera.width, camera.height),
                           interpolation=cv2.INTER_AREA)  # fmt: skip
        linear = small.reshape(-1, 3)
        pixels = np.flatnonzero(linear.any(axis=1))
        linear = linear[pixels]
    # Only the lit pixels are encoded; outside the image circle (or the ROI) stays black.
    counts = np.clip(linear, 0.0, 1.0, out=linear)
    np.power(counts, np.float32(1 / 2.2), out=counts)
    counts *= np.float32(255.0)
    if camera.noise_dn > 0:
        # One generator per frame, keyed by the exposure time: the same frame in every process.
        # (SeedSequence takes non-negative words: an exposure before the world's start wraps around.)
        key = ((int(start_ns) - world.start_ns) // 1000) & _WORD
        rng = np.random.default_rng([world.seed, _STREAM_PIXEL, key])
        noise = rng.standard_normal(counts.shape, np.float32)
        noise *= np.float32(camera.noise_dn)
        counts += noise
    np.rint(counts, out=counts)
    image = np.zeros((camera.height * camera.width, 3), np.uint8)
    image[pixels] = np.clip(counts, 0, 255, out=counts).astype(np.uint8)
    return image.reshape(camera.height, camera.width, 3)
