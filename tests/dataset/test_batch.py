import hashlib
import json

import numpy as np
import pytest

from tests.dataset.session_helpers import RIG, make_session
from umi3d.dataset.batch import package_session
from umi3d.dataset.cli import main
from umi3d.dataset.config import PackageConfig
from umi3d.dataset.replay_buffer import ReplayBuffer


def tree_hashes(folder):
    files = sorted(p for p in folder.rglob("*") if p.is_file())
    return {p.name: (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns) for p in files}


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    root = tmp_path_factory.mktemp("pkg")
    return root, make_session(root)


def test_session_to_dataset(session, tmp_path):
    root, truth = session
    before = tree_hashes(root / "session")
    lio = (root / "lio",)
    result = package_session(root / "session", tmp_path / "d.zarr.zip", lio_reuse_dirs=lio, progress=False)
    assert tree_hashes(root / "session") == before  # inputs only read
    s = result.summary
    rows = {r["episode"]: r for r in s["episodes"]}
    assert rows["episode_0009.mcap"]["status"] == "failed"  # the corrupt file, the others go on
    assert rows[truth["calibration"]]["status"] == "calibration"
    assert s["gripper_range_m"] == pytest.approx(truth["calibration_range_m"], abs=1.5e-3)
    names = sorted(truth["episodes"])
    assert rows[names[0]]["segments"] == [[0, 40]] and rows[names[0]]["why"] == "all frames usable"
    # The marker gap [20, 28) is longer than 0.25 s: its frames go, splitting the episode in two.
    assert rows[names[1]]["segments"] == [[0, 20], [28, 50]]
    assert "8 in marker gaps" in rows[names[1]]["why"] and "shorter" not in rows[names[1]]["why"]
    assert rows[names[2]]["segments"] == [[5, 45]] and "5 with untrustworthy poses" in rows[names[2]]["why"]
    assert s["totals"]["dataset_episodes"] == 4 and s["totals"]["failed"] == 1

    T_camera_tcp = np.linalg.inv(RIG.T_lidar_camera.matrix()) @ RIG.T_lidar_tcp.matrix()
    with ReplayBuffer.open(result.output) as rb:
        assert rb.episode_ends.tolist() == [40, 60, 82, 122]
        runs = [(names[0], 0, 40), (names[1], 0, 20), (names[1], 28, 50), (names[2], 5, 45)]
        for i, (name, a, b) in enumerate(runs):
            ep, t = rb.episode(i), truth["episodes"][name]
            T_tcp = t["T_world_camera"][a:b] @ T_camera_tcp
            np.testing.assert_allclose(ep["robot0_eef_pos"], T_tcp[:, :3, 3], atol=1e-6)
            np.testing.assert_allclose(ep["robot0_demo_start_pose"][0, :3], T_tcp[0, :3, 3], atol=1e-8)
            np.testing.assert_allclose(
                ep["robot0_demo_end_pose"][:, :3], np.repeat(T_tcp[-1:, :3, 3], b - a, 0)
            )
            assert np.abs(ep["robot0_gripper_width"][:, 0] - t["width_m"][a:b]).max() < 1.5e-3
            assert ep["camera0_rgb"].shape == (b - a, 224, 224, 3)
        assert rb.attrs["umi3d"]["episodes"][2] == {"file": names[1], "frames": [28, 50]}
        # The frame rate (20 Hz images) travels with the dataset: training reads it from there.
        assert rb.attrs["umi3d"]["image_rate_hz"] == s["totals"]["image_rate_hz"] == pytest.approx(20.0)


def test_interrupted_then_resumed_is_identical(session, tmp_path):
    root, _ = session
    kw = {"lio_reuse_dirs": (root / "lio",), "progress": False}
    full = package_session(root / "session", tmp_path / "a" / "d.zarr.zip", jobs=2, **kw)
    # Jobs and frame threads differ between the runs: neither may change a byte.
    first = package_session(
        root / "session", tmp_path / "b" / "d.zarr.zip", jobs=1, stop_after=2, threads=1, **kw
    )
    assert first.output is None and first.summary["interrupted"]
    assert (
        len(json.loads((tmp_path / "b" / "d.zarr.zip.work" / "manifest.json").read_text())["finished"]) == 2
    )
    resumed = package_session(root / "session", tmp_path / "b" / "d.zarr.zip", jobs=2, threads=3, **kw)
    assert (
        resumed.summary["timing"]["episodes_processed_now"] == 2
    )  # the two unfinished; the corrupt fails again
    assert full.output.read_bytes() == resumed.output.read_bytes()
    again = package_session(root / "session", tmp_path / "b" / "d.zarr.zip", jobs=1, **kw)
    assert again.summary["timing"]["episodes_processed_now"] == 0
    assert again.output.read_bytes() == full.output.read_bytes()
    # Changed settings invalidate the finished work.
    stricter = PackageConfig.model_validate({"rules": {"min_length_frames": 30}})
    changed = package_session(root / "session", tmp_path / "b" / "d.zarr.zip", stricter, **kw)
    assert changed.summary["timing"]["episodes_processed_now"] == 4
    assert changed.summary["totals"]["dataset_episodes"] == 2  # the two short runs go


def test_cli_writes_dataset_and_summary(session, tmp_path, capsys):
    root, _ = session
    out = tmp_path / "cli.zarr.zip"
    code = main([str(root / "session"), "-o", str(out), "--lio-dir", str(root / "lio"), "--quiet"])
    assert code == 1  # written, but one episode failed
    summary = json.loads((tmp_path / "cli.summary.json").read_text())
    assert summary["output"] == str(out) and out.exists()
    text = capsys.readouterr().out
    assert "3 kept, 0 dropped, 1 failed of 3 task episodes" in text and "episode_0009.mcap" in text
    assert main([str(root / "session"), "-o", str(root / "session" / "x.zarr.zip"), "--quiet"]) == 2


def test_killed_run_then_rerun_is_identical(session, tmp_path):
    """SIGKILL the real command once an episode is finished, rerun it: same bytes as one clean run."""
    import os
    import signal
    import subprocess
    import sys
    import time

    root, _ = session
    cmd = [sys.executable, "-m", "umi3d", "package", str(root / "session"), "--lio-dir", str(root / "lio"),
           "--quiet", "--jobs", "1", "-o"]  # fmt: skip
    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    clean = tmp_path / "clean" / "d.zarr.zip"
    assert subprocess.run([*cmd, str(clean)], cwd=repo, capture_output=True).returncode == 1  # 1 failed
    killed = tmp_path / "killed" / "d.zarr.zip"
    manifest = killed.with_name("d.zarr.zip.work") / "manifest.json"
    proc = subprocess.Popen(
        [*cmd, str(killed)], cwd=repo, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if manifest.exists() and len(json.loads(manifest.read_text())["finished"]) >= 2:
            proc.send_signal(signal.SIGKILL)
            break
        time.sleep(0.02)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL and not killed.exists()
    assert subprocess.run([*cmd, str(killed)], cwd=repo, capture_output=True).returncode == 1
    assert killed.read_bytes() == clean.read_bytes()
