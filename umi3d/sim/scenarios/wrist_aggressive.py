"""Aggressive wrist motion: fast flicks and twists over the table of a furnished room.

The hand holds the rig over the table and turns it quickly between random views (heading, pitch and
roll about the optical axis all change by up to 80°), as when pouring, wiping or shaking something off:
peak body rates near a wrist's 3 rad/s and hand speeds near 1 m/s, the limits of `motion.script`.
Each demo opens with the usual static start; a few short holds break up the flicks.
"""

from __future__ import annotations

import numpy as np

from umi3d.sim.motion.script import MAX_RATE_RADPS, MAX_SPEED_MPS, Script
from umi3d.sim.rig import Rig
from umi3d.sim.scenarios.base import ScenarioBuild, fill_session, gripper_calibration_episode, tcp_pose
from umi3d.sim.scene.room import TABLE_TOP_M, furnished_room

DESCRIPTION = "fast wrist flicks and twists over a table (peaks near 3 rad/s and 1 m/s; LIO stress case)"
FLICKS_PER_DEMO = (8, 13)
# Peak rate and speed asked of each flick: sway adds up to ~0.1 rad/s and ~2 cm/s on top.
RATE_RADPS = (0.75 * MAX_RATE_RADPS, 0.93 * MAX_RATE_RADPS)
SPEED_MPS = (0.6 * MAX_SPEED_MPS, 0.95 * MAX_SPEED_MPS)


def build(seed: int, duration_s: float, gripper_calibration: bool) -> ScenarioBuild:
    rng = np.random.default_rng(seed)
    rig = Rig()
    scene, layout = furnished_room(seed)
    table = layout.table_top_centre
    toward_table = 0.0  # the table stands at +x of the hand's working area

    def over_table(spread: float = 1.0) -> np.ndarray:
        # A TCP position in a 0.6 × 0.8 × 0.4 m box in front of and above the table's near edge.
        p = [
            table[0] - 0.55 + spread * rng.uniform(-0.3, 0.3),
            table[1] + spread * rng.uniform(-0.4, 0.4),
            TABLE_TOP_M + 0.35 + spread * rng.uniform(-0.2, 0.2),
        ]
        return np.array(p)

    def view(spread: float = 1.0) -> np.ndarray:
        heading = toward_table + spread * rng.uniform(-1.0, 1.0)
        pitch = 0.45 + spread * rng.uniform(-0.35, 0.5)
        roll = spread * rng.uniform(-1.4, 1.4)
        return tcp_pose(rig, over_table(spread), heading, pitch, roll)

    script = Script(rng, rig.T_imu_camera, view(0.2), width0_m=0.06)

    def demo(s: Script, i: int) -> None:
        s.grip(0.085, 0.5, wait=False)
        for k in range(int(rng.integers(*FLICKS_PER_DEMO))):
            s.move(view(), speed_mps=rng.uniform(*SPEED_MPS), rate_radps=rng.uniform(*RATE_RADPS), min_s=0.35)
            if k % 4 == 3:
                s.grip(rng.uniform(0.01, 0.085), 0.4, wait=False)
                s.hold(rng.uniform(0.1, 0.4))

    def reset(s: Script, i: int) -> None:
        s.move(view(0.2), speed_mps=0.5, rate_radps=1.5)

    if gripper_calibration:
        gripper_calibration_episode(script, rig.max_width_m)
    fill_session(script, duration_s, demo, reset)
    return ScenarioBuild(scene, script.build(), rig)
