"""`umi3d train` end to end on a tiny twin dataset: checkpoints, TensorBoard log, exact resume."""

from __future__ import annotations

import json
import struct

import pytest
import yaml
from safetensors.torch import load_file

from tests.services.policy.helpers import TINY, tiny_config
from umi3d.cli import main as umi3d_main
from umi3d.train.config import TrainConfig
from umi3d.train.trainer import resolve_layout, train


def scalars(tb_dir) -> dict[str, list[tuple[int, float]]]:  # type: ignore[no-untyped-def]
    """Read TensorBoard's TFRecord event files (length, crc, Event proto, crc) with tensorboardX's protos."""
    from tensorboardX.proto.event_pb2 import Event

    out: dict[str, list[tuple[int, float]]] = {}
    for path in sorted(tb_dir.glob("events.out.tfevents.*")):
        data = path.read_bytes()
        pos = 0
        while pos < len(data):
            (n,) = struct.unpack_from("<Q", data, pos)
            event = Event.FromString(data[pos + 12 : pos + 12 + n])
            pos += 12 + n + 4
            for v in event.summary.value:
                out.setdefault(v.tag, []).append((event.step, v.simple_value))
    return out


@pytest.fixture
def config_file(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY))
    return path


def test_train_writes_checkpoints_and_tensorboard(dataset_zip, config_file, tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        umi3d_main(["train", str(dataset_zip), "--config", str(config_file), "--out", str(out), "--quiet"])
        == 0
    )
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["steps"] == 4 and [v["step"] for v in summary["val"]] == [2, 4]
    for name in ("latest", "best"):
        files = sorted(p.name for p in (out / "checkpoints" / name).iterdir())
        assert all(f.endswith((".json", ".safetensors")) for f in files), files
    tb = scalars(out / "tb")
    assert [s for s, _ in tb["train/loss"]] == [1, 2, 3, 4]
    assert {"val/loss", "val/action_pos_mm", "val/action_rot_deg", "train/lr"} <= set(tb)
    meta = json.loads((out / "checkpoints" / "latest" / "meta.json").read_text())
    assert meta["dataset_attrs"]["umi3d"]["image_rate_hz"] == 20.0
    ckpt = out / "checkpoints" / "latest"
    assert umi3d_main(["train", str(dataset_zip), "--evaluate", str(ckpt), "--samples", "3"]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["step"] == 4
    for split in ("train", "train_episode", "val"):
        assert report[split]["samples"] == 3, split
        assert {"policy", "zero_motion", "mean_chunk", "constant_velocity"} <= set(report[split])
        assert report[split]["policy"]["pos_mm_mean"] > 0
        assert report[split]["recorded_motion"]["mm_at_horizon"] > 0


def test_resume_continues_exactly(dataset_zip, config_file, tmp_path):
    straight, paused = tmp_path / "straight", tmp_path / "paused"
    base = ["train", str(dataset_zip), "--config", str(config_file), "--quiet"]
    assert umi3d_main([*base, "--out", str(straight)]) == 0
    assert umi3d_main([*base, "--out", str(paused), "--stop-after", "2"]) == 0
    assert json.loads((paused / "checkpoints/latest/meta.json").read_text())["step"] == 2
    assert umi3d_main([*base, "--out", str(paused), "--resume"]) == 0
    a = load_file(str(straight / "checkpoints/latest/model.safetensors"))
    b = load_file(str(paused / "checkpoints/latest/model.safetensors"))
    assert a.keys() == b.keys() and all((a[k] == b[k]).all() for k in a)
    ea = load_file(str(straight / "checkpoints/latest/ema.safetensors"))
    eb = load_file(str(paused / "checkpoints/latest/ema.safetensors"))
    assert all((ea[k] == eb[k]).all() for k in ea)


def test_presets_load_and_bad_config_is_reported(tmp_path, capsys):
    for name in ("small_cpu", "umi_clip_vit_b16", "dinov2_vit_b14", "resnet18"):
        TrainConfig.load(name)
    assert umi3d_main(["train", str(tmp_path / "x.zarr.zip"), "--config", "no_such_preset"]) == 2
    assert "small_cpu" in capsys.readouterr().err


def test_a_short_run_drives_the_validation_loss_down(dataset_zip, tmp_path):
    # The loss of fixed validation noise on held-out episodes, before and after 40 steps.
    diffusion = {**TINY["diffusion"], "prediction_type": "sample"}  # the small CPU preset's regression target
    cfg = tiny_config(max_steps=40, val_every_steps=5, val_action_samples=0, checkpoint_every_steps=40,
                      diffusion=diffusion)  # fmt: skip
    summary = train(dataset_zip, cfg, tmp_path / "run", progress=False)
    losses = [v["val/loss"] for v in summary["val"]]
    # EMA weights lag the model this early: measured 0.63× the first loss after 40 steps, each lower.
    assert len(losses) == 8 and all(b < a for a, b in zip(losses, losses[1:])), losses
    assert losses[-1] < 0.7 * losses[0], losses


def test_frame_rate_comes_from_the_dataset(dataset_zip):
    cfg = tiny_config()
    attrs = {"umi3d": {"image_rate_hz": 20.0}}
    assert resolve_layout(cfg, attrs, (64, 64)).step_dt_ns == 50_000_000
    fallback = cfg.model_copy(update={"layout": cfg.layout.model_copy(update={"dataset_fps": 59.94})})
    assert resolve_layout(fallback, {}, (64, 64)).step_dt_ns == round(1e9 / 59.94)
    with pytest.raises(ValueError, match="recorded at 20.0 Hz"):
        resolve_layout(fallback, attrs, (64, 64))
    with pytest.raises(ValueError, match="does not say its frame rate"):
        resolve_layout(cfg, {}, (64, 64))
    with pytest.raises(ValueError, match=r"images are \(224, 224\)"):
        resolve_layout(cfg, attrs, (224, 224))


def test_conflicting_frame_rate_is_a_clear_cli_error(dataset_zip, config_file, tmp_path, capsys):
    argv = ["train", str(dataset_zip), "--config", str(config_file), "--out", str(tmp_path / "r"), "--quiet"]
    assert umi3d_main([*argv, "--dataset-fps", "59.94"]) == 2
    assert "recorded at 20.0 Hz" in capsys.readouterr().err
