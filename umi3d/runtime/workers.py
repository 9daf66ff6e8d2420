"""Worker processes for per-episode jobs (packaging, offline LIO): one core each, spawned."""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor


def episode_pool(jobs: int) -> ProcessPoolExecutor:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")  # one core per episode; BLAS threads would fight over them
    # Spawned, not forked: a fork copies the locks other threads of this process hold at that moment
    # (frame pools, a bus, torch) and a worker can wait on one forever.
    return ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"))
