"""`umi3d up deploy --sim` closes the loop: camera frames rendered from the arm twin's true wrist pose reach
the policy server, its chunks reach the robot service, the arm twin moves over SLCAN, and the referee
writes its report. The policy is a tiny one trained here for a few steps (its actions are no skill; the
loop is what is tested)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.services.policy.helpers import tiny_config, tiny_dataset
from umi3d.train.trainer import train


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("policy")
    train(tiny_dataset(root / "twin.zarr.zip"), tiny_config(max_steps=2), root / "run", progress=False)
    best = root / "run" / "checkpoints" / "best"
    return best if best.exists() else root / "run" / "checkpoints" / "latest"


@pytest.mark.realtime
def test_deploy_graph_runs_the_policy_on_the_arm_twin(checkpoint, tmp_path):
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "umi3d", "up", "deploy", "--sim", "cup_saucer", "--duration", "40"]
    cmd += ["--out", str(run), "--set", f"policy.checkpoint={checkpoint}"]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]
    report = json.loads((run / "sim" / "deploy_report.json").read_text())
    assert report["policy_started"], report
    # Frames from the arm's own pose reached the policy, and its chunks were executed on the arm.
    assert report["camera"]["images"] > 100, report["camera"]
    assert report["policy"]["chunks"] >= 5, report["policy"]
    robot = report["robot"]
    assert robot["values"]["chunks"] >= 3 and robot["modes"].get("tracking", 0) > 0, robot
    assert report["arm"]["path_m"] > 0.0, report["arm"]
    assert set(report["stages"]) == {"reach", "grasp", "place"}
