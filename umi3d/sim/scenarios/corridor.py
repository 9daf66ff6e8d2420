"""A long featureless corridor: LiDAR odometry is degenerate along it (and the walls are bare)."""

from __future__ import annotations

import numpy as np

from umi3d.sim.motion.script import Script
from umi3d.sim.rig import Rig
from umi3d.sim.scenarios.base import ScenarioBuild, fill_session, tcp_pose
from umi3d.sim.scene.placement import facing
from umi3d.sim.scene.scene import Material, Scene, Surface
from umi3d.sim.scene.shapes import Rect
from umi3d.sim.scene.textures import Solid

DESCRIPTION = "200 m straight corridor, 2 m wide, bare walls: walk along it (degenerate for LiDAR)"
PAUSED_DESCRIPTION = "the corridor walked with a 2 s stop every two strides (~4 m), both ways"
LENGTH_M, HALF_WIDTH_M, HEIGHT_M = 200.0, 1.0, 2.5
STRIDES_PER_DEMO, PAUSE_EVERY_STRIDES, PAUSE_S = 6, 2, 2.0
STRIDE_M = (1.6, 2.2)  # a stride's length, drawn uniformly


def corridor_scene() -> Scene:
    paint = Material(Solid((0.8, 0.8, 0.78)), reflectance=0.7)
    floor = Material(Solid((0.45, 0.45, 0.47)), reflectance=0.35)
    L, w, h = LENGTH_M, HALF_WIDTH_M, HEIGHT_M
    return Scene([
        Surface("floor", Rect(L, 2 * w), floor, facing([0, 0, 0], [0, 0, 1], up=[0, 1, 0])),
        Surface("ceiling", Rect(L, 2 * w), paint, facing([0, 0, h], [0, 0, -1], up=[0, 1, 0])),
        Surface("wall_left", Rect(L, h), paint, facing([0, w, h / 2], [0, -1, 0])),
        Surface("wall_right", Rect(L, h), paint, facing([0, -w, h / 2], [0, 1, 0])),
    ])  # fmt: skip


def build(seed: int, duration_s: float, gripper_calibration: bool) -> ScenarioBuild:
    return _build(seed, duration_s, pauses=False)


def build_paused(seed: int, duration_s: float, gripper_calibration: bool) -> ScenarioBuild:
    """The same walk with a stop every few metres: along the axis only the IMU holds the pose, and each
    stop (a zero-velocity update) resets the velocity error it integrates (services/lio/README.md)."""
    return _build(seed, duration_s, pauses=True)


def _build(seed: int, duration_s: float, pauses: bool) -> ScenarioBuild:
    rng = np.random.default_rng(seed)
    rig = Rig()

    def walking(x: float) -> np.ndarray:
        # Hand at chest height, the camera looking ahead and a little down.
        return tcp_pose(rig, [x, rng.uniform(-0.25, 0.25), rng.uniform(1.1, 1.3)], rng.normal(0, 0.12),
                        rng.uniform(0.1, 0.35))  # fmt: skip

    x = [-6.0]
    script = Script(rng, rig.T_imu_camera, walking(x[0]), width0_m=0.05)

    def demo(s: Script, i: int) -> None:
        for k in range(STRIDES_PER_DEMO):  # strides that blend into a continuous walk
            if pauses and k and k % PAUSE_EVERY_STRIDES == 0:
                s.hold(PAUSE_S)
            x[0] += rng.uniform(*STRIDE_M)
            s.move(walking(x[0]), speed_mps=rng.uniform(0.75, 0.9), overlap_s=0.6, min_s=3.0)

    def reset(s: Script, i: int) -> None:
        start, target = x[0], -6.0 + rng.uniform(-1, 1)
        # Walking back, the same stops: one every PAUSE_EVERY_STRIDES mean strides.
        leg_m = PAUSE_EVERY_STRIDES * np.mean(STRIDE_M)
        legs = int(np.ceil(abs(target - start) / leg_m)) if pauses else 1
        for k in range(1, legs + 1):
            if k > 1:
                s.hold(PAUSE_S)
            x[0] = target if k == legs else start + (target - start) * k / legs
            s.move(walking(x[0]), speed_mps=0.9, min_s=4.0 / legs)

    fill_session(script, duration_s, demo, reset)
    return ScenarioBuild(corridor_scene(), script.build(), rig, {"corridor_axis": np.array([1.0, 0.0, 0.0])})
