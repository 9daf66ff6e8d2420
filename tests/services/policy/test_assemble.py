"""The live observation for a recorded moment equals the training sample of the same moment."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from services.policy.core import obs
from services.policy.core.assemble import NotReadyError, ObservationAssembler, Tolerances
from services.policy.core.runner import model_inputs
from services.policy.model.config import ObsLayout
from tests.services.policy.helpers import FPS, IMAGE_HW, small_camera, tiny_dataset, tiny_episodes
from umi3d.dataset.image_transform import ImageTransform
from umi3d.geometry import so3
from umi3d.train.dataset import UmiSequenceDataset

STATE_DT_NS = 10_000_000  # the robot's 100 Hz state


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    episodes = tiny_episodes(2, seconds=2.0, seed=11)
    return episodes, tiny_dataset(tmp_path_factory.mktemp("rec") / "d.zarr.zip", episodes)


def robot_states(ep):  # type: ignore[no-untyped-def]
    """100 Hz states along the episode's motion; every 5th coincides with a 20 Hz frame."""
    stamps = np.arange(ep.stamps_ns[0], ep.stamps_ns[-1] + 1, STATE_DT_NS)
    T = so3.interpolate_poses(ep.stamps_ns, ep.T_world_tcp, stamps)
    width = np.interp(stamps, ep.stamps_ns, ep.width_m)
    return stamps, T, width


@pytest.mark.parametrize("ds", [1, 2])
def test_live_observation_equals_training_sample(recorded, ds):
    episodes, path = recorded
    layout = ObsLayout(dataset_fps=FPS, down_sample_steps=ds, action_horizon=8, image_hw=IMAGE_HW)
    data = UmiSequenceDataset(path, layout, train=False)
    transform = ImageTransform.from_intrinsics(small_camera(), IMAGE_HW)
    ep_index = 1
    ep = episodes[ep_index]
    first = int(data.episode_ends[ep_index - 1])
    sample_of = {int(t): i for i, (t, _, _) in enumerate(data.indices)}
    states = robot_states(ep)
    assembler = ObservationAssembler(layout)
    compared = 0
    for f, stamp in enumerate(ep.stamps_ns):
        raw = ep.render(f, small_camera())
        assembler.add_image(int(stamp), transform(raw))
        for s, T, w in zip(*states):
            if (assembler._states and s <= assembler._states[-1][0]) or s > stamp:
                continue
            assembler.add_state(int(s), T, float(w))
        live = assembler.assemble()
        assert live.header.stamp_ns == stamp
        np.testing.assert_array_equal(live.camera0_rgb[-1], transform(raw))
        i = sample_of.get(first + f)
        if i is None:
            continue
        expect = data[i]["obs"]
        got = model_inputs(live)
        for key in obs.lowdim_keys(True):
            np.testing.assert_allclose(
                got[key][0].numpy(), expect[key].numpy(), atol=2e-6, err_msg=f"{key} frame {f}"
            )
        # dataset images went through lossy JPEG-XL: the same frames, within the codec's error
        diff = (got[obs.IMAGE_KEY][0] - expect[obs.IMAGE_KEY]).abs()
        assert diff.mean() < 2 / 255 and diff.max() < 40 / 255, f"frame {f}"
        # the older step's pose time: ds frames back, clamped to the episode's first frame (UMI)
        np.testing.assert_array_equal(live.stamps_ns, [ep.stamps_ns[max(f - ds, 0)], stamp])
        compared += 1
    assert compared == len(ep.stamps_ns) - (layout.action_horizon - 1) * ds


def test_not_ready_reasons():
    layout = ObsLayout(dataset_fps=FPS, down_sample_steps=1, image_hw=(8, 8))
    a = ObservationAssembler(layout, tolerances=Tolerances(25_000_000, 30_000_000, 0))
    img = np.zeros((8, 8, 3), np.uint8)
    with pytest.raises(NotReadyError) as e:
        a.assemble()
    assert e.value.reason == "no_image"
    a.add_image(1_000_000_000, img)
    with pytest.raises(NotReadyError) as e:
        a.assemble()
    assert e.value.reason == "no_state"
    a.add_state(910_000_000, np.eye(4), 0.05)
    with pytest.raises(NotReadyError) as e:
        a.assemble()
    assert e.value.reason == "state_lag"
    waiting = ObservationAssembler(layout)  # a state for the image's time may still arrive: wait first
    waiting.add_image(1_000_000_000, img)
    waiting.add_state(990_000_000, np.eye(4), 0.05)
    with pytest.raises(NotReadyError) as e:
        waiting.assemble()
    assert e.value.reason == "state_pending"
    a.add_state(1_000_000_000, np.eye(4), 0.05)
    a.add_image(1_200_000_000, img)  # 150 ms gap: no image near t − 50 ms
    a.add_state(1_200_000_000, np.eye(4), 0.05)
    with pytest.raises(NotReadyError) as e:
        a.assemble()
    assert e.value.reason == "image_gap"
    with pytest.raises(ValueError, match="not newer"):
        a.add_image(1_100_000_000, img)


def test_history_is_bounded():
    layout = ObsLayout(dataset_fps=FPS, image_hw=(4, 4))
    a = ObservationAssembler(layout, history_s=0.5)
    for k in range(200):
        a.add_image(k * 50_000_000, np.zeros((4, 4, 3), np.uint8))
        a.add_state(k * 50_000_000, np.eye(4), 0.0)
    assert len(a._images) == 11 and len(a._states) == 11
    assert torch.is_tensor(model_inputs(a.assemble())[obs.IMAGE_KEY])


def test_images_are_made_only_when_an_observation_takes_them():
    """The service hands over each frame's decode-and-transform: only the frames an observation picks
    are made, each once; one that cannot be made (a corrupt JPEG) leaves the history as `bad_image`."""
    layout = ObsLayout(dataset_fps=FPS, image_hw=(4, 4))  # obs_horizon 2: t and t − one step
    a = ObservationAssembler(layout)
    dt = layout.step_dt_ns
    made: list[int] = []

    def frame(k: int):  # type: ignore[no-untyped-def]
        def make() -> np.ndarray:
            made.append(k)
            if k == 7:
                raise ValueError("corrupt JPEG data")
            return np.full((4, 4, 3), k, np.uint8)

        return make

    for k in range(5):
        a.add_image(k * dt, frame(k))
        a.add_state(k * dt, np.eye(4), 0.0)
    assert made == []  # nothing decoded on arrival
    np.testing.assert_array_equal(a.assemble().camera0_rgb[:, 0, 0, 0], [3, 4])
    np.testing.assert_array_equal(a.assemble().camera0_rgb[:, 0, 0, 0], [3, 4])
    assert made == [3, 4]  # each made once, the three older never
    for k in (5, 6, 7):
        a.add_image(k * dt, frame(k))
        a.add_state(k * dt, np.eye(4), 0.0)
    with pytest.raises(NotReadyError, match="corrupt JPEG") as e:
        a.assemble()
    assert e.value.reason == "bad_image" and a.newest_image_ns == 6 * dt
    np.testing.assert_array_equal(a.assemble().camera0_rgb[:, 0, 0, 0], [5, 6])
    assert made == [3, 4, 6, 7, 5]
