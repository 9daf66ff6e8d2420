"""The scenario registry: name → one-line description and builder (`umi3d sim list`)."""

from __future__ import annotations

from umi3d.sim.scenarios import (
    cabinet_door,
    corridor,
    cup_saucer,
    curtain,
    targets,
    white_wall,
    wrist_aggressive,
)
from umi3d.sim.scenarios.base import ScenarioBuild, ScenarioInfo

SCENARIOS: dict[str, ScenarioInfo] = {
    info.name: info
    for info in (
        ScenarioInfo("cup_saucer", cup_saucer.DESCRIPTION, cup_saucer.build),
        ScenarioInfo("white_wall", white_wall.DESCRIPTION, white_wall.build),
        ScenarioInfo("curtain", curtain.DESCRIPTION, curtain.build),
        ScenarioInfo("cabinet_door", cabinet_door.DESCRIPTION, cabinet_door.build),
        ScenarioInfo("checkerboard", targets.CHECKERBOARD_DESCRIPTION, targets.build_checkerboard, False),
        ScenarioInfo("lidar_camera_board", targets.BOARD_DESCRIPTION, targets.build_board, False),
        ScenarioInfo("corridor", corridor.DESCRIPTION, corridor.build, False),
        ScenarioInfo("corridor_paused", corridor.PAUSED_DESCRIPTION, corridor.build_paused, False),
        ScenarioInfo("wrist_aggressive", wrist_aggressive.DESCRIPTION, wrist_aggressive.build, False),
    )
}

__all__ = ["SCENARIOS", "ScenarioBuild", "ScenarioInfo"]
