"""One instant of the fisheye camera: ray-trace the rig and the world, shade what each pixel sees.

The camera's pixel rays are fixed in its own frame, so they are laid out once in 8×8-pixel tiles with a
bounding cone each (`SimCamera.tiles`, `scene.bundles`); at each instant the tiles are turned into the
world and every surface is intersected only with the tiles that can see it. The rig (gripper, fingers,
hand; camera frame) is cast first: the world then only needs to beat the rig's hits, and surfaces
hidden behind the fingers cost nothing; while the fingers stand still, the rig's hits are the last
frame's. Everything runs in float32: a ray's hit is good to well under a micrometre, which no 8-bit pixel
can show.

Shading is Lambertian under one directional light plus ambient, evaluated in each surface's own frame
(the light turned into it, so flat surfaces need no per-pixel normal rotation).
"""

from __future__ import annotations

import numpy as np

from umi3d.sim.scene.bundles import Rays, cols
from umi3d.sim.scene.cast import Hits, pose_at
from umi3d.sim.scene.shapes import Disc, Rect

LIGHT_DIR_WORLD = np.array([0.35, -0.25, 1.0]) / np.linalg.norm([0.35, -0.25, 1.0])
AMBIENT, DIFFUSE = 0.45, 0.6
BACKGROUND_RGB = (0.55, 0.7, 0.9)  # what rays that hit nothing see (outdoors through a window)


def render_linear(world, camera, t_s: float) -> np.ndarray:
    """Linear RGB (N,3 float32) of the camera's in-circle rays (`camera.rays` order) at time t_s."""
    T_world_camera = world.camera_pose(t_s)
    R_wc, p_wc = T_world_camera[:3, :3], T_world_camera[:3, 3]
    tiles = camera.tiles
    rig_rays = Rays.placed(tiles, np.eye(3), np.zeros(3), t_s)
    world_rays = Rays.placed(tiles, R_wc, p_wc, t_s)
    rig_hits = _rig_hits(world.rig_scene, camera, rig_rays, t_s)
    world_hits = world.scene.cast_rays(world_rays, exact=False, best=rig_hits.distance)
    rgb = np.empty((tiles.n_rays, 3), np.float32)  # in the order of the rays, not of their slots
    rgb[:] = BACKGROUND_RGB
    rig_seen = rig_hits.hit & ~world_hits.hit  # the world's hits are all nearer than the rig's
    _shade(world.scene, world_rays, world_hits, world_hits.hit, LIGHT_DIR_WORLD, t_s, rgb)
    _shade(world.rig_scene, rig_rays, rig_hits, rig_seen, R_wc.T @ LIGHT_DIR_WORLD, t_s, rgb)
    return rgb


def _rig_hits(rig_scene, camera, rays: Rays, t_s: float) -> Hits:
    """The rig's hits. The rig stands still in the camera frame but for its moving parts (the fingers):
    while every one of its surfaces is where it was for the camera's last frame, so are the hits. (The
    rig's shapes are rigid; a shape that changes with time, like the curtain, belongs to the world.)"""
    poses = [pose_at(s, t_s) for s in rig_scene.surfaces]
    key = b"".join(R.tobytes() + p.tobytes() for R, p in poses)
    cached = camera.rig_hits_cache
    if cached is not None and cached[0] is rig_scene and cached[1] == key:
        return cached[2]
    hits = rig_scene.cast_rays(rays, exact=False)
    for a in (hits.distance, hits.surface, hits.part):
        a.flags.writeable = False  # shared by the frames that reuse them
    camera.rig_hits_cache = (rig_scene, key, hits)
    return hits


def _shade(scene, rays: Rays, hits: Hits, seen: np.ndarray, light: np.ndarray, t_s: float,
           rgb: np.ndarray) -> None:  # fmt: skip
    """Write the shaded albedo of the `seen` hits into rgb (per ray), one surface at a time."""
    slots = np.flatnonzero(seen)
    if not len(slots):
        return
    surface_of = hits.surface[slots]
    order = np.argsort(surface_of.astype(np.int16), kind="stable")  # a radix sort
    slots, surface_of = slots[order], surface_of[order]
    starts = np.flatnonzero(np.r_[True, surface_of[1:] != surface_of[:-1]])
    o = rays.org[:, 0].astype(float)
    for a, b in zip(starts, np.r_[starts[1:], len(slots)]):
        surface = scene.surfaces[surface_of[a]]
        sel = slots[a:b]
        R, p = pose_at(surface, t_s)
        Rt = (R.T @ rays.frame).astype(np.float32)
        d = cols(rays.dirs, sel)
        dist = hits.distance[sel]
        o_l = (R.T @ (o - p)).astype(np.float32)
        l_local = R.T @ light
        # A flat surface (its face is z = 0 of its frame) has one normal: uv is the hit's x, y there.
        flat = isinstance(surface.shape, (Rect, Disc))
        x = np.stack([o_l[j] + dist * (Rt[j, 0] * d[0] + Rt[j, 1] * d[1] + Rt[j, 2] * d[2])
                      for j in range(2 if flat else 3)])  # fmt: skip
        if flat:
            uv, shade = x, np.float32(AMBIENT + DIFFUSE * abs(l_local[2]))
        else:
            normal, uv = surface.shape.surface(x, hits.part[sel], t_s)
            l_local = l_local.astype(np.float32)
            lambert = np.abs(l_local[0] * normal[0] + l_local[1] * normal[1] + l_local[2] * normal[2])
            shade = (AMBIENT + DIFFUSE * lambert).astype(np.float32)[:, None]
        albedo = surface.material.texture(uv)
        if albedo.dtype != np.float32 or not albedo.flags.writeable:
            albedo = albedo.astype(np.float32)  # scaled in place below
        albedo *= shade
        rgb[rays.layout.slot_ray[sel]] = albedo
