"""The policy server as a real process on loopback zenoh, fed a recorded episode (camera frames and the
robot's 100 Hz state): its observations equal the training samples of the same moments, it publishes
timestamped chunks for the robot, answers `cmd/infer`, refuses a malformed request with the reason, and
reports inference latency in its health."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from schemas import ActionChunk, EpisodeEvent, Header, Health, Image, PolicyObservation, RobotState
from services.policy.core import obs
from services.policy.core.normalizer import Normalizer
from services.policy.core.runner import model_inputs
from services.policy.model.checkpoint import save_policy
from services.policy.model.config import ModelConfig
from services.policy.model.policy import DiffusionPolicy
from tests.fixtures.processes import interrupt
from tests.services.policy.helpers import FPS, TINY, rig_yaml, small_camera, tiny_dataset, tiny_episodes
from tests.services.policy.test_assemble import robot_states
from umi3d.runtime import keys
from umi3d.runtime.bus import Bus, BusConfig
from umi3d.runtime.launcher import free_port
from umi3d.train.dataset import UmiSequenceDataset

RIG = "policytest"


def wait_for(predicate, timeout_s: float, what: str) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, what
        time.sleep(0.01)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("server")
    episodes = tiny_episodes(2, seconds=1.6, seed=5)
    path = tiny_dataset(root / "d.zarr.zip", episodes)
    cfg = ModelConfig.model_validate(
        {k: TINY[k] for k in ("encoder", "unet", "diffusion")}
        | {"layout": TINY["layout"] | {"dataset_fps": FPS}}
    )
    data = UmiSequenceDataset(path, cfg.layout, train=False)
    policy = DiffusionPolicy(cfg, Normalizer.fit(data.lowdim_samples()))
    ckpt = save_policy(root / "ckpt", policy, meta={"dataset_attrs": data.attrs})
    return episodes, data, ckpt, rig_yaml(root / "rig.yaml")


@pytest.fixture
def server(recorded):  # type: ignore[no-untyped-def]
    _, _, ckpt, rig = recorded
    port = free_port()
    bus = Bus(BusConfig(listen=[f"tcp/127.0.0.1:{port}"]))
    proc = subprocess.Popen([
        sys.executable, "-m", "services.policy", "--rig", RIG, "--checkpoint", str(ckpt),
        "--rig-calibration", str(rig), "--device", "cpu", "--replan-steps", "1", "--health-period-s", "0.2",
        # Parity needs the state at each image's own time, which this test always sends: wait for it
        # however busy the host (the 20 ms default then holds a 10 ms older state: a real, smaller error).
        "--state-wait-ms", "5000",
        "--bus.connect", json.dumps([f"tcp/127.0.0.1:{port}"]),
    ], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)  # fmt: skip
    try:
        alive = keys.alive(RIG, "policy")
        wait_for(
            lambda: alive in bus.alive(keys.all_alive(RIG)) or proc.poll() is not None, 60, "never came up"
        )
        assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
        yield bus, proc
    finally:
        log = interrupt(proc)
        bus.close()
        print(log[-3000:])
    assert proc.returncode == 0, log[-3000:]


@pytest.mark.slow
def test_server_observations_equal_training_samples(server, recorded):
    bus, _ = server
    episodes, data, _, _ = recorded
    ep_index = 1
    ep, first = episodes[ep_index], int(data.episode_ends[ep_index - 1])
    seen: dict[int, PolicyObservation] = {}
    chunks: dict[int, ActionChunk] = {}
    healths: list[Health] = []
    bus.subscribe(
        keys.stream(RIG, "policy", "observation"),
        PolicyObservation,
        lambda m: seen.setdefault(m.header.stamp_ns, m),
    )
    bus.subscribe(
        keys.stream(RIG, "policy", "actions"), ActionChunk, lambda m: chunks.setdefault(m.obs_stamp_ns, m)
    )
    bus.subscribe(keys.health(RIG, "policy"), Health, healths.append)
    images = bus.publisher(keys.stream(RIG, "camera", "image"), Image, drop=False)
    states = bus.publisher(keys.stream(RIG, "robot", "state"), RobotState, drop=False)
    wait_for(
        lambda: images.has_subscribers and states.has_subscribers, 90, "server not subscribed"
    )  # torch loads

    # A malformed request is answered with the reason, and the server stays up.
    bad = PolicyObservation(
        header=Header(stamp_ns=1), stamps_ns=np.array([1], np.int64),
        camera0_rgb=np.zeros((1, 64, 64, 3), np.uint8), eef_pos=np.zeros((1, 3)),
        eef_rot_axis_angle=np.zeros((1, 3)), gripper_width=np.zeros(1),
    )  # fmt: skip
    with pytest.raises(RuntimeError, match="wrong_horizon"):
        bus.request(keys.command(RIG, "policy", "infer"), bad, ActionChunk, timeout_s=10)
    reply = bus.request(
        keys.command(RIG, "policy", "control"),
        EpisodeEvent(header=Header(stamp_ns=0), kind="start"),
        EpisodeEvent,
    )
    assert reply.note == "running"

    from scipy.spatial.transform import Rotation

    state_stamps, T, width = robot_states(ep)
    sent = 0
    for f, stamp in enumerate(ep.stamps_ns):
        while sent < len(state_stamps) and state_stamps[sent] <= stamp:
            states.put(RobotState(
                header=Header(stamp_ns=int(state_stamps[sent]), seq=sent), joint_pos=np.zeros(6),
                joint_vel=np.zeros(6), joint_effort=np.zeros(6), tcp_position=tuple(T[sent, :3, 3]),
                tcp_orientation_xyzw=tuple(Rotation.from_matrix(T[sent, :3, :3]).as_quat()),
                gripper_width_m=float(width[sent]),
            ))  # fmt: skip
            sent += 1
        raw = ep.render(f, small_camera())
        images.put(Image(
            header=Header(stamp_ns=int(stamp), seq=f, frame_id="camera"), encoding="rgb8", width=raw.shape[1],
            height=raw.shape[0], exposure_start_ns=int(stamp) - 500_000, exposure_end_ns=int(stamp) + 500_000,
            trigger_index=f, data=raw,
        ))  # fmt: skip
        wait_for(lambda s=int(stamp): s in seen and s in chunks, 20, f"no observation/chunk for frame {f}")

    sample_of = {int(t): i for i, (t, _, _) in enumerate(data.indices)}
    compared = 0
    for f, stamp in enumerate(ep.stamps_ns):
        live = seen[int(stamp)]
        chunk = chunks[int(stamp)]
        np.testing.assert_array_equal(chunk.stamps_ns, stamp + data.layout.step_dt_ns * np.arange(16))
        i = sample_of.get(first + f)
        if i is None:
            continue
        expect, got = data[i]["obs"], model_inputs(live)
        for key in obs.lowdim_keys(True):
            np.testing.assert_allclose(
                got[key][0].numpy(), expect[key].numpy(), atol=2e-6, err_msg=f"{key} @ {f}"
            )
        diff = (got[obs.IMAGE_KEY][0] - expect[obs.IMAGE_KEY]).abs()
        assert diff.mean() < 2 / 255 and diff.max() < 40 / 255
        compared += 1
    assert compared == len(ep.stamps_ns) - 15

    # The same observation through the queryable gives a chunk stamped the same way.
    last = seen[int(ep.stamps_ns[-1])]
    answer = bus.request(keys.command(RIG, "policy", "infer"), last, ActionChunk, timeout_s=10)
    assert answer.obs_stamp_ns == last.header.stamp_ns and len(answer.eef_pos) == 16
    wait_for(lambda: any("inference_ms_p50" in h.values for h in healths), 5, "no latency in health")
    h = [h for h in healths if "inference_ms_p50" in h.values][-1]
    assert h.values["inference_ms_p50"] > 0 and h.rejected.get("wrong_horizon") == 1
