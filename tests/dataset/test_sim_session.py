"""The whole path on the simulated rig: `umi3d sim export` → `umi3d package` (real LIO, real markers)."""

import json
import subprocess

import pytest

from tests.dataset.conformance_env import conformance_python
from tests.dataset.test_conformance import CHECK
from umi3d.cli import main as umi3d
from umi3d.dataset.evaluate import TARGETS, score_session
from umi3d.dataset.replay_buffer import ReplayBuffer


@pytest.mark.slow
# Rendering 20 s of the rig (~390 images), LIO and the first build of the zarr<3 venv: ~2 min alone on 2
# cores, over 300 s (the suite's hang guard) beside the other parallel tests on a loaded machine.
@pytest.mark.timeout(900)
def test_simulated_session_meets_the_acceptance_bounds(tmp_path):
    session, out = tmp_path / "session", tmp_path / "d.zarr.zip"
    # 20 s: the gripper-calibration episode (open/close cycles) and the start of the first demo.
    assert umi3d(["sim", "export", "cup_saucer", "--duration", "20", "--out", str(session)]) == 0
    assert umi3d(["package", str(session), "-o", str(out), "--jobs", "2", "--quiet"]) == 0
    summary = json.loads((tmp_path / "d.summary.json").read_text())
    assert summary["totals"]["kept"] == 1 and summary["gripper_note"].startswith("from 1 gripper-calibration")
    task = [r for r in summary["episodes"] if r["kind"] == "task"]
    assert task[0]["lio_longest_unobserved_walk_s"] == 0.0  # from the LIO run: a room, nothing unobserved
    errors = score_session(session, out, tmp_path / "d.zarr.zip.work")
    assert errors["frames"] >= 30
    assert errors["pos_cm_max"] < TARGETS["pos_cm"] and errors["rot_deg_max"] < TARGETS["rot_deg"]
    assert errors["width_mm_max"] < TARGETS["width_mm"] and errors["stamp_ms_max"] < TARGETS["stamp_ms"]
    assert errors["peer_over_ours_pos_p95"] > 1  # image-time poses beat nearest-scan poses
    with ReplayBuffer.open(out) as rb:
        assert rb.n_steps == errors["frames"]
    check = subprocess.run([str(conformance_python()), str(CHECK), str(out)], capture_output=True, text=True)
    assert json.loads(check.stdout)["problems"] == []
