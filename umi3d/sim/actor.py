"""What every simulated person at the rig shares (the collection operator, the deploy referee, a replay):
the twin command line the launcher gives them, and the start-up that waits for the STM32 twin's rig clock.
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time
from pathlib import Path

from umi3d.sim.clock import RigClockModel

log = logging.getLogger("umi3d.sim.actor")


def actor_parser(prog: str, description: str) -> argparse.ArgumentParser:
    """The arguments `umi3d up --sim` passes every twin, plus the bus router and the rig name."""
    p = argparse.ArgumentParser(prog=prog, description=description)
    p.add_argument("--scenario", required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--t0-ns", type=int, default=0, help="unused: the rig clock comes from the run dir")
    p.add_argument("--run-dir", type=Path, required=True)
    p.add_argument("--router", required=True, help="bus endpoint, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--rig", default="wrist")
    return p


def wait_for_clock(run_dir: Path, stop: threading.Event, timeout_s: float = 30.0) -> RigClockModel | None:
    deadline = time.monotonic() + timeout_s
    while not stop.is_set() and time.monotonic() < deadline:
        try:
            return RigClockModel.load(run_dir)
        except (FileNotFoundError, ValueError):
            stop.wait(0.1)
    return None


def start_actor(run_dir: Path) -> tuple[threading.Event, RigClockModel | None]:
    """Log to stdout, stop on SIGINT/SIGTERM, and wait for the rig clock (None: stopped or no clock, and
    said why)."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname).1s %(name)s: %(message)s")
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    clock = wait_for_clock(run_dir, stop)
    if clock is None and not stop.is_set():
        log.error("no rig clock in %s (is the STM32 twin running?)", run_dir)
    return stop, clock
