"""`umi3d train DATASET.zarr.zip --config PRESET|FILE.yaml --out RUN_DIR [--resume]`.

Several GPUs: `torchrun --nproc_per_node N -m umi3d train ...` (each process trains its share of
every batch; rank 0 logs and checkpoints). Prints the run summary as JSON at the end.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="umi3d train", description=__doc__.splitlines()[0])
    p.add_argument("dataset", type=Path, help="a UMI .zarr.zip (from umi3d package, or UMI's own)")
    p.add_argument("--config", default="small_cpu", help="a preset name or a YAML file (default small_cpu)")
    p.add_argument("--out", type=Path, default=Path("runs/policy"), help="run folder: checkpoints/, tb/")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoints/latest")
    p.add_argument("--max-steps", type=int, help="override max_steps")
    p.add_argument("--max-minutes", type=float, help="override max_minutes")
    p.add_argument("--stop-after", type=int, help="checkpoint and stop at this step (resume continues it)")
    p.add_argument("--dataset-fps", type=float, help="the frame rate of a dataset that does not record it "
                   "(UMI's GoPro data: 59.94); `umi3d package` datasets do")  # fmt: skip
    p.add_argument("--device", choices=["auto", "cpu", "cuda"], help="override device")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--threads", type=int, help="torch CPU threads (override threads; --evaluate: default "
                   "1: OpenMP threads waiting on busy cores make the small model ~100x slower)")  # fmt: skip
    p.add_argument("--evaluate", type=Path, metavar="CHECKPOINT", help="no training: the action error of a "
                   "checkpoint on the dataset's training and validation episodes (JSON)")  # fmt: skip
    p.add_argument("--samples", type=int, default=64, help="chunks denoised per split with --evaluate")
    args = p.parse_args(argv)
    if args.evaluate is not None:
        import torch

        from umi3d.train.evaluate import evaluate_checkpoint

        torch.set_num_threads(args.threads or 1)
        print(json.dumps(evaluate_checkpoint(args.dataset, args.evaluate, args.samples)))
        return 0

    from umi3d.train.config import TrainConfig
    from umi3d.train.trainer import train

    try:
        cfg = TrainConfig.load(args.config)
    except (FileNotFoundError, ValueError) as e:
        print(f"umi3d train: {e}", file=sys.stderr)
        return 2
    given = {"max_steps": args.max_steps, "max_minutes": args.max_minutes, "device": args.device,
             "threads": args.threads}  # fmt: skip
    update = {k: v for k, v in given.items() if v is not None}
    if args.dataset_fps:
        update["layout"] = cfg.layout.model_copy(update={"dataset_fps": args.dataset_fps})
    cfg = cfg.model_copy(update=update)
    if not args.dataset.exists():
        print(f"umi3d train: {args.dataset} does not exist", file=sys.stderr)
        return 2
    try:
        summary = train(args.dataset, cfg, args.out, args.resume, not args.quiet, args.stop_after)
    except ValueError as e:  # the dataset and the settings disagree (frame rate, image size, too small)
        print(f"umi3d train: {e}", file=sys.stderr)
        return 2
    print(json.dumps(summary))
    return 0
